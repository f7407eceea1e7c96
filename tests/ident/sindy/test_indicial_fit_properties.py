"""After ``indicial: fit`` the reselection works with the FITTED functions (issue 33): a model simulated through
the grid's simulator of the reselection equals the same model written into a model file with the fitted functions
and simulated by ``load_model``; the reselection's library is the one of the fitted functions; and both differ
from what the textbook functions give (so the comparison can tell them apart).

Data: clamped-wing gust loads dC' = xi z_K'(u_g/u_inf) with the 3-term Kuessner function (as in
test_indicial_fit.py), two short gusts, integral form; the grid is replaced by a recorder."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from svgpipe.ident.sindy import indicial_fit
from svgpipe.ident.sindy.indicial_fit import reselect_with_fitted_indicial
from svgpipe.ident.sindy.library import features_of_cases
from svgpipe.ident.sindy.simulator import CoupledRomSimulator, EvalCase
from svgpipe.models.gust_file import GustModelFile, save_gust_model
from svgpipe.models.loaded import load_model
from svgpipe.models.simulate import time_grid
from svgpipe.physics.gust import OneMinusCosGust, gust_1cos, gust_H_from_k
from svgpipe.physics.indicial import KUESSNER_3TERM, KUESSNER_SEARS_SPARKS, WAGNER_JONES
from svgpipe.physics.reference import Reference
from svgpipe.physics.rom_types import CaseForcing, GustModel
from svgpipe.physics.structure import paper_structure

REF = Reference()
TERMS = ("zK_dot_ug_uinf",)
TRUTH = np.array([[0.9 * 2 * np.pi], [0.9 * np.pi / 2]])
ROM = {"mode": "clamped"}


def _data():
    dt = 2e-3
    signals, cases = {}, []
    for k, sign in ((0.3, 1), (1.2, -1)):
        t = np.arange(0.0, 0.05 + 2 * gust_H_from_k(k, REF) / REF.u_inf + 0.2, dt)
        ug, ugd = gust_1cos(t, amplitude=sign * 7.62, H=gust_H_from_k(k, REF), t0=0.05, ref=REF)
        forcing = CaseForcing(t=t, u_g=np.asarray(ug), u_g_dot=np.asarray(ugd))
        sim = CoupledRomSimulator(TERMS, paper_structure(), REF, ROM | {"kuessner": KUESSNER_3TERM})
        x = sim(TRUTH[None], [EvalCase("c", t, np.zeros((t.size, 2)), forcing)])[0][0][0]
        z = np.zeros_like(t)
        signals[f"k{k}"] = {"t": t, "dCL": x[:, 0], "dCM": x[:, 1], "u_g": np.asarray(ug),
                            "u_g_dot": np.asarray(ugd), "h_dot": z, "theta": z, "theta_dot": z}
        cases.append(EvalCase(f"k{k}", t, x, forcing))
    return signals, cases


NEW_OUTCOME = SimpleNamespace(name="the grid's new outcome", min_aic=SimpleNamespace(support=np.ones((2, 1), bool)))


@pytest.fixture(scope="module")
def reselected():
    signals, cases = _data()
    seen = {}

    def run_grid(features, simulator):
        seen["features"], seen["simulator"] = features, simulator
        return NEW_OUTCOME  # selects the support the functions were fitted around: the fit settles in one round

    library = {"formulation": "integral", "indicial": {"kuessner_terms": 3, "kuessner_psi0": None}}
    with pytest.MonkeyPatch.context() as mp:  # the recorder's outcome has no scored grid to rank rounds by
        mp.setattr(indicial_fit, "selected_score", lambda outcome: 0.0)
        res = reselect_with_fitted_indicial(None, library, signals, cases, TERMS, REF, paper_structure(), ROM,
                                            run_grid)
    return res, seen, signals


def _gust_case(k, dt=1e-3):
    H = float(gust_H_from_k(k, REF))
    gust = OneMinusCosGust(7.62, H, 0.0, REF.u_inf)
    t = time_grid(2 * H / REF.u_inf + 0.3, dt)
    ug, ugd = gust.velocity(t)
    return EvalCase("k", t, np.zeros((t.size, 2)), CaseForcing(t, ug, ugd, gust=gust))


def test_the_reselection_simulates_with_the_fitted_functions(reselected, tmp_path):
    res, seen, _ = reselected
    assert res.outcome is NEW_OUTCOME and res.fit.fitted == ("kuessner",)
    fitted = res.fit.kuessner
    s = np.linspace(0.0, 20.0, 201)
    assert np.abs(fitted(s) - KUESSNER_SEARS_SPARKS(s)).max() > 1e-2  # the fit moved away from the textbook
    xi = res.fit.coefficients
    case = _gust_case(0.5)
    grid_sim = seen["simulator"](xi[None], [case])[0][0][0]
    # the same model written into a model file with the fitted functions, simulated by load_model
    path = tmp_path / "gust_fitted.json"
    save_gust_model(GustModelFile(GustModel(TERMS, xi), reference=REF, structure=paper_structure(),
                                  wagner=res.fit.wagner, kuessner=fitted, mode="clamped"), path)
    loaded = load_model(path).simulate(k=0.5, dt=1e-3, duration=float(case.t[-1]))
    assert len(loaded) == case.t.size
    peak = np.abs(grid_sim).max()
    np.testing.assert_allclose(loaded[["dCL", "dCM"]].to_numpy(), grid_sim, rtol=0, atol=1e-9 * peak)
    # the textbook functions would give another history: the comparison above can tell them apart
    textbook = CoupledRomSimulator(TERMS, paper_structure(), REF, ROM)(xi[None], [case])[0][0][0]
    assert np.abs(textbook - grid_sim).max() > 1e-3 * peak
    # the note reports the fitted functions, not the textbook ones
    assert res.note["kuessner"]["amplitudes"] == list(fitted.amplitudes)
    assert res.note["wagner"]["rates"] == list(WAGNER_JONES.rates)  # not fitted: no Wagner term


def test_the_reselection_library_is_that_of_the_fitted_functions(reselected):
    res, seen, signals = reselected
    want = features_of_cases(signals, REF, TERMS, formulation="integral", wagner=res.fit.wagner,
                             kuessner=res.fit.kuessner)
    textbook = features_of_cases(signals, REF, TERMS, formulation="integral")
    assert list(seen["features"]) == list(want)
    for cid in want:
        for got, w in zip(seen["features"][cid], want[cid], strict=True):
            np.testing.assert_allclose(got, w, rtol=1e-12, atol=1e-15)
        assert np.abs(seen["features"][cid][0] - textbook[cid][0]).max() > 1e-4
    # and the fitted model reproduces the data better than the textbook start
    assert res.fit.error_end < 0.1 * res.fit.error_start


def test_the_screening_round_is_kept_only_when_alone():
    """The first fit, around the filtered support, is a screening fit (SCREENING_NFEV evaluations): its grid is
    scored like the others but never chosen when a later round exists, even when it scores best; the later fit
    starts from the exact functions' approximation, not from the screening shape."""
    signals, cases = _data()
    terms = ("ug_dot_uinf", "zK_dot_ug_uinf")
    both = SimpleNamespace(name="both terms", min_aic=SimpleNamespace(support=np.ones((2, 2), bool)))
    first = SimpleNamespace(name="screening grid", min_aic=SimpleNamespace(support=np.ones((2, 2), bool)))
    grids, starts = [], []
    real_refine = indicial_fit.refine_indicial

    def refine(*args, **kwargs):
        starts.append(kwargs.get("start"))
        return real_refine(*args, **kwargs)

    def run_grid(features, simulator):
        grids.append(first if not grids else both)
        return grids[-1]

    library = {"formulation": "integral", "indicial": {"kuessner_terms": 3}}
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(indicial_fit, "selected_score", lambda outcome: -100.0 if outcome is first else -50.0)
        mp.setattr(indicial_fit, "refine_indicial", refine)
        res = reselect_with_fitted_indicial(None, library, signals, cases, terms, REF, paper_structure(), ROM,
                                            run_grid)
    rounds = res.note["rounds"]
    assert [r["nfev"] <= indicial_fit.SCREENING_NFEV for r in rounds[:1]] == [True]
    assert rounds[0]["support_terms"] == 2 and rounds[1]["support_terms"] == 4  # filtered support, then the grid's
    assert res.note["chosen_round"] == 2 and res.outcome is both
    assert starts == [None, None]  # both fits from the exact approximation
