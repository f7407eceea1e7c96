"""``differentiate.method: auto`` against its docstring, with the grid replaced by a recorder: what the stage hands
the cross-validated grid for each candidate (the gust cases not excluded, differentiated with that candidate, their
library features in ``auto.formulation`` without the negligible columns, the folds built from the case table's signs
and k with the section's settings and the run's seed, the coupled-ROM simulator at the data's time step, the grid
axes and the criterion), how the grid's best point becomes the candidate's score, a failing candidate's warning word
for word, the noise signals of each formulation, and the record and notes (issue 33: the glue's mutmut survivors;
the grid itself is scored for real in test_differentiate_auto.py)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

import svgpipe.ident.sindy.folds as folds_module
import svgpipe.ident.sindy.library as library_module
import svgpipe.ident.sindy.selection as selection
import svgpipe.ident.sindy.simulator as simulator_module
from svgpipe.errors import InputError
from svgpipe.ident.signals.differentiation_choice import default_candidates
from svgpipe.pipeline.testing import FakeContext
from svgpipe.stages import differentiate as module
from svgpipe.stages.differentiate import DifferentiateParams, MethodParams
from svgpipe.stages.settings import StructureSettings

DT = 2e-3
N = 120
GLOBALS = {"structure": "prescribed", "seed": 7, "reference": {"u_inf": 50.0}}


def _case(cid: str, c: int) -> pd.DataFrame:
    """Smooth signals that differ from case to case; theta identically zero (its library columns are negligible)."""
    t = 1.0 + DT * np.arange(N)
    w = 20.0 + 5 * c
    return pd.DataFrame({"case_id": cid, "t": t, "dCL": 0.1 * np.sin(w * t), "dCM": 0.02 * np.cos(w * t),
                         "h": 0.01 * np.sin(0.5 * w * t), "theta": 0.0, "theta_svg": 0.0,
                         "u_g": 2.0 * np.sin(w * t) ** 2, "u_g_dot": 4.0 * w * np.sin(w * t) * np.cos(w * t)})


def _inputs() -> dict:
    ids = ["g3", "g1", "g2", "g4", "s1"]
    deltas = pd.concat([_case(cid, c) for c, cid in enumerate(ids)], ignore_index=True)
    cases = pd.DataFrame({"case_id": ["g1", "g2", "g3", "g4", "s1", "g9"],
                          "kind": ["gust", "gust", "gust", "gust", "svg", "gust"],  # g9: no rows
                          "sign": [1, -1, 1, -1, 0, 1], "k": [0.1, 0.2, 0.3, 0.4, np.nan, 0.5]})
    return {"deltas": deltas, "cases": cases}


class _Summary:
    """What the fake grid returns: the best point's row is read from ``summary`` by ``best_point``."""

    def __init__(self, score: float) -> None:
        self.summary = {"normalize": np.True_, "alpha_CL": np.float64(1e-5), "alpha_CM": 2e-5,
                        "threshold_CL": np.float32(0.25), "threshold_CM": 0.5, "mean_aic_hat": score,
                        "mean_d": np.int64(3)}


@pytest.fixture
def grid(monkeypatch: pytest.MonkeyPatch) -> dict:
    """Recorders in place of the folds, the simulator and the grid; finite differences diverge everywhere."""
    seen: dict = {"grid": [], "folds": [], "simulators": [], "choose": []}
    real_folds = folds_module.stratified_case_folds

    def folds(ids, signs, ks, **kw):  # noqa: ANN001, ANN003, ANN202
        seen["folds"].append((list(ids), list(signs), list(ks), kw))
        return real_folds(ids, signs, ks, **kw)

    class Simulator:
        def __init__(self, terms, structure, ref, kwargs):  # noqa: ANN001
            seen["simulators"].append((terms, structure, ref, kwargs))

    def sindy_grid(feats, folds, evals, used, thresholds, alphas, sim, *, criterion):  # noqa: ANN001, ANN202
        method = seen["current"]
        seen["grid"].append({"method": method, "feats": feats, "folds": folds, "evals": evals, "used": used,
                             "thresholds": thresholds, "alphas": alphas, "sim": sim, "criterion": criterion})
        if method == "finite-difference":
            raise selection.AllDivergedError("every grid point diverged")
        return _Summary(-10.0 + len(seen["grid"]))  # the first scored candidate is the best

    real_case = module.differentiate_case

    def case(frame, method):  # noqa: ANN001, ANN202
        seen["current"] = method.name
        return real_case(frame, method)

    real_choose = module.choose_derivative_method

    def choose(candidates, score, noise, dt, *, prune_by_noise):  # noqa: ANN001, ANN202
        seen["choose"].append({"candidates": list(candidates), "noise": noise, "dt": dt, "prune": prune_by_noise})
        return real_choose(candidates, score, noise, dt, prune_by_noise=prune_by_noise)

    monkeypatch.setattr(folds_module, "stratified_case_folds", folds)
    monkeypatch.setattr(simulator_module, "CoupledRomSimulator", Simulator)
    monkeypatch.setattr(selection, "sindy_grid", sindy_grid)
    monkeypatch.setattr(selection, "best_point", lambda summary: summary)
    monkeypatch.setattr(module, "differentiate_case", case)
    monkeypatch.setattr(module, "choose_derivative_method", choose)
    return seen


CANDIDATES = [{"method": "finite-difference"}, {"method": "savitzky-golay", "window": 9, "order": 3},
              {"method": "savitzky-golay", "window": 21, "order": 2}]


def _run(**auto) -> tuple[dict, FakeContext]:
    ctx = FakeContext(GLOBALS)
    params = DifferentiateParams(method="auto", auto={"candidates": CANDIDATES, "prune_by_noise": False,
                                                      "exclude": ["g4"], **auto})
    return module.differentiate(_inputs(), params, ctx), ctx


def test_each_candidate_s_grid_gets_the_gust_cases_features_folds_simulator_axes_and_criterion(grid):
    _run(threshold=[0.01, 0.1], alpha=[1e-4, 0.0], folds=1, eval_fraction=0.3, k_split=0.25, criterion="aic-eff",
         formulation="derivative")
    assert [g["method"] for g in grid["grid"]] == ["finite-difference", "savitzky-golay", "savitzky-golay"]
    ids = ["g1", "g2", "g3"]  # gust, not excluded, with rows, sorted
    assert grid["folds"] == [(ids, [1, -1, 1], [0.1, 0.2, 0.3], {"folds": 1, "eval_fraction": 0.3, "seed": 7,
                                                                  "k_split": 0.25})] * 1
    terms = list(library_module.library_terms())
    for g, method in zip(grid["grid"], CANDIDATES, strict=True):
        assert list(g["feats"]) == ids and list(g["evals"]) == ids
        assert g["thresholds"] == [0.01, 0.1] and g["alphas"] == [1e-4, 0.0] and g["criterion"] == "aic-eff"
        m = MethodParams(**method).derivative_method()
        stacked = []
        for cid in ids:
            frame = _inputs()["deltas"].query("case_id == @cid")
            d = module.differentiate_case(frame, m)
            t = d["t"].to_numpy()
            sig = {k: d[k].to_numpy() for k in d.columns if k != "case_id"}
            theta, y = library_module.case_features(t - t[0], sig, module.reference_of(GLOBALS), terms,
                                                    formulation="derivative")
            stacked.append(theta)
            np.testing.assert_array_equal(g["feats"][cid][1], y)
            case = g["evals"][cid]
            np.testing.assert_allclose(case.t, t - t[0], atol=1e-15)
            np.testing.assert_array_equal(case.x, d[["dCL", "dCM"]].to_numpy())
            assert case.forcing.motion is not None  # prescribed: the measured motion drives the ROM
        dropped = set(library_module.negligible_columns(np.vstack(stacked), terms))
        assert dropped and all("theta" in name for name in dropped)  # theta = 0 here
        keep = [j for j, n in enumerate(terms) if n not in dropped]
        assert g["used"] == tuple(terms[j] for j in keep)
        for cid, th in zip(ids, stacked, strict=True):
            np.testing.assert_array_equal(g["feats"][cid][0], th[:, keep])
    for _terms, structure, ref, kwargs in grid["simulators"]:
        assert kwargs == {"mode": "prescribed", "outputs": ("dCL", "dCM"), "admissibility_dt": pytest.approx(DT)}
        assert structure == StructureSettings(mode="prescribed").structure and ref.u_inf == 50.0
    assert [s[0] for s in grid["simulators"]] == [g["used"] for g in grid["grid"]]


def test_the_grid_s_best_point_is_the_candidate_s_score_and_a_diverged_one_is_passed_over_with_a_warning(grid):
    out, ctx = _run()
    auto = out["differentiate.json"]["auto"]
    fd, sg9, sg21 = auto["candidates"]
    assert (fd["score"], fd["d"], fd["hyperparameters"], fd["error"]) == (None, None, {}, "every grid point diverged")
    assert (sg9["score"], sg9["d"], sg9["error"]) == (-8.0, 3.0, None)
    assert sg9["hyperparameters"] == {"normalize": True, "alpha_CL": 1e-5, "alpha_CM": 2e-5, "threshold_CL": 0.25,
                                      "threshold_CM": 0.5}
    assert type(sg9["hyperparameters"]["normalize"]) is bool and type(sg9["d"]) is float
    assert all(type(v) is float for k, v in sg9["hyperparameters"].items() if k != "normalize")
    assert sg21["score"] == -7.0
    assert auto["chosen"] == "savitzky-golay(order=3, window=9)" == out["differentiate.json"]["first_derivative"]
    assert (auto["formulation"], auto["criterion"]) == ("integral", "bic-eff")
    assert ctx.warnings == ["differentiate.method auto: finite-difference() passed over: every grid point diverged"]
    assert ctx.notes["derivative_choice"] == {"finite-difference()": None, "savitzky-golay(order=3, window=9)": -8.0,
                                              "savitzky-golay(order=2, window=21)": -7.0}
    assert "derivative_pruned" not in ctx.notes


def test_a_candidate_that_cannot_differentiate_the_cases_is_passed_over_with_its_reason(grid):
    out, ctx = _run(candidates=[{"method": "savitzky-golay", "window": 9, "order": 3},
                                {"method": "savitzky-golay", "window": 2 * N + 1, "order": 3}])
    bad = out["differentiate.json"]["auto"]["candidates"][1]
    assert bad["score"] is None and "shorter than the Savitzky-Golay window" in bad["error"]
    assert len(ctx.warnings) == 1 and ctx.warnings[0] == (
        f"differentiate.method auto: savitzky-golay(order=3, window={2 * N + 1}) passed over: {bad['error']}")


def test_no_usable_candidate_is_refused_naming_them(grid):
    with pytest.raises(InputError) as err:
        _run(candidates=[{"method": "finite-difference"}, {"method": "savitzky-golay", "window": 2 * N + 1}])
    assert err.value.key == "differentiate.auto"
    assert err.value.message.startswith("method auto: ") and err.value.message.endswith(
        f" (candidates: finite-difference(), savitzky-golay(order=3, window={2 * N + 1}))")


def test_a_candidate_without_a_finite_score_and_no_error_is_passed_over_as_having_no_usable_model(grid, monkeypatch):
    monkeypatch.setattr(selection, "sindy_grid", lambda *a, **k: _Summary(np.inf))
    with pytest.raises(InputError):
        _run(candidates=[{"method": "finite-difference"}])
    ctx = FakeContext(GLOBALS)
    calls = []

    def grid_or_inf(*a, **k):  # noqa: ANN002, ANN003, ANN202
        calls.append(1)
        return _Summary(np.inf if len(calls) == 1 else -1.0)

    monkeypatch.setattr(selection, "sindy_grid", grid_or_inf)
    params = DifferentiateParams(method="auto", auto={"candidates": CANDIDATES, "prune_by_noise": False})
    module.differentiate(_inputs(), params, ctx)
    assert ctx.warnings == ["differentiate.method auto: finite-difference() passed over: no usable model"]


@pytest.mark.parametrize(("formulation", "signals"), [("integral", ["h", "theta"]),
                                                      ("derivative", ["dCL", "dCM", "h", "theta"])])
def test_the_noise_is_estimated_on_the_signals_the_library_differentiates(grid, formulation, signals):
    _run(formulation=formulation, prune_by_noise=True)
    call = grid["choose"][0]
    assert list(call["noise"]) == signals and call["prune"] is True and call["dt"] == pytest.approx(DT)
    deltas = _inputs()["deltas"]
    for name in signals:
        assert len(call["noise"][name]) == 3
        for cid, values in zip(["g1", "g2", "g3"], call["noise"][name], strict=True):
            np.testing.assert_array_equal(values, deltas.loc[deltas["case_id"] == cid, name].to_numpy())


def test_without_candidates_the_default_set_at_the_data_s_step(grid):
    ctx = FakeContext(GLOBALS)
    params = DifferentiateParams(method="auto", auto={"prune_by_noise": False})
    module.differentiate(_inputs(), params, ctx)
    assert grid["choose"][0]["candidates"] == default_candidates(DT)
    assert grid["choose"][0]["prune"] is False


def test_the_pruned_candidates_are_noted(grid, monkeypatch):
    from svgpipe.ident.signals.differentiation_choice import CandidateScore, DerivativeChoice

    sg = MethodParams().derivative_method()
    choice = DerivativeChoice(sg, (CandidateScore(sg, -1.0),), {"finite-difference()": "noisy"}, {})
    monkeypatch.setattr(module, "choose_derivative_method", lambda *a, **k: choice)
    out, ctx = _run()
    assert ctx.notes["derivative_pruned"] == {"finite-difference()": "noisy"}
    assert out["differentiate.json"]["auto"]["pruned"] == {"finite-difference()": "noisy"}


def test_without_a_seed_the_folds_are_drawn_with_seed_zero(grid):
    ctx = FakeContext({k: v for k, v in GLOBALS.items() if k != "seed"})
    params = DifferentiateParams(method="auto", auto={"candidates": CANDIDATES[1:2], "prune_by_noise": False})
    module.differentiate(_inputs(), params, ctx)
    assert grid["folds"][0][3]["seed"] == 0
