"""Admissibility in the grid (issue 26, section 2): a candidate whose linear ROM has a right-half-plane pole
beyond the structure's own, or a pole faster than the data resolve, is scored as a diverged one."""

from __future__ import annotations

import numpy as np
import pytest

from svgpipe.ident.sindy.admissibility import REASONS, pole_bounds, pole_summary, reasons
from svgpipe.ident.sindy.folds import stratified_case_folds
from svgpipe.ident.sindy.library import case_features, library_terms
from svgpipe.ident.sindy.selection import sindy_grid
from svgpipe.ident.sindy.simulator import CoupledRomSimulator, EvalCase
from svgpipe.models.gust_file import coefficients_over
from svgpipe.physics.gust import gust_1cos, gust_H_from_k
from svgpipe.physics.reference import Reference
from svgpipe.physics.rom import coupled_rom
from svgpipe.physics.rom_types import CaseForcing
from svgpipe.physics.structure import PAPER_STRUCTURE
from svgpipe.synth.paper_models import paper_eq14_model

REF = Reference()
TERMS = library_terms()


def _eq14() -> np.ndarray:
    return coefficients_over(paper_eq14_model(), TERMS)


@pytest.mark.parametrize("mode", ["free", "prescribed", "clamped"])
def test_eq14_is_admissible_and_load_feedback_beyond_the_bounds_is_not(mode: str) -> None:
    dt = 1e-3
    bounds = pole_bounds(TERMS, {"mode": mode}, PAPER_STRUCTURE, REF, dt)
    assert bounds.nyquist == pytest.approx(np.pi / dt)
    assert bounds.rate <= bounds.nyquist
    assert 0.0 <= bounds.growth < 1e-2  # the damped structure: nothing above 0 (+ the marginal tolerance)
    xi = _eq14()
    growing, fast, slow_stable = xi.copy(), xi.copy(), xi.copy()
    growing[0, TERMS.index("dCL")] = 0.06  # the vortex-lattice case of the issue: +0.06 1/s
    fast[0, TERMS.index("dCL")] = -1.83e4  # the potential-flow preset's note: -18,300 1/s
    slow_stable[0, TERMS.index("dCL")] = -8.0
    growth, fastest = pole_summary(TERMS, np.stack([xi, growing, fast, slow_stable]), {"mode": mode},
                                   PAPER_STRUCTURE, REF)
    assert [REASONS[r] for r in reasons(growth, fastest, bounds)] == ["", "rhp-pole", "fast-pole", ""]


def test_a_coarser_time_step_resolves_fewer_poles() -> None:
    fine = pole_bounds(TERMS, {"mode": "clamped"}, PAPER_STRUCTURE, REF, 5e-4)
    coarse = pole_bounds(TERMS, {"mode": "clamped"}, PAPER_STRUCTURE, REF, 2e-2)
    assert coarse.rate == pytest.approx(np.pi / 2e-2)
    assert coarse.rate < fine.rate


def _dataset(xi: np.ndarray, mode: str, dt: float = 4e-3, ks=(0.2, 0.4, 0.8, 2.0)):
    """Gust responses of the model ``xi`` through the coupled ROM (no noise): features, eval cases, folds."""
    ids, signs, kk, forcing = [], [], [], []
    for sgn in (1, -1):
        for k in ks:
            h_gust = float(gust_H_from_k(k, REF))
            t = np.arange(0.0, 2 * h_gust / REF.u_inf + 0.6, dt)
            ug, ugd = gust_1cos(t, amplitude=sgn * 7.62, H=h_gust, t0=0.0, ref=REF)
            forcing.append(CaseForcing(t, ug, ugd))
            ids.append(f"g{'p' if sgn > 0 else 'm'}{k}")
            signs.append(sgn)
            kk.append(k)
    res = coupled_rom(TERMS, xi[None], forcing, structure=PAPER_STRUCTURE, ref=REF, mode=mode)
    assert not res.diverged.any()
    features, evals = {}, {}
    for i, cid in enumerate(ids):
        n = forcing[i].t.size
        zero = np.zeros(n)
        sig = {k: (zero if getattr(res, k) is None else getattr(res, k)[0, i, :n])
               for k in ("dCL", "dCM", "h", "theta", "h_dot", "theta_dot", "h_ddot", "theta_ddot")}
        sig.update(u_g=forcing[i].u_g, u_g_dot=forcing[i].u_g_dot, dCL_dot=sig["dCL"], dCM_dot=sig["dCM"])
        theta, _ = case_features(forcing[i].t, sig, REF, TERMS)
        features[cid] = (theta, theta @ xi.T)  # noise-free targets: the model's own derivatives
        evals[cid] = EvalCase(cid, forcing[i].t, np.column_stack([sig["dCL"], sig["dCM"]]), forcing[i])
    return features, evals, stratified_case_folds(ids, signs, kk)


@pytest.mark.parametrize("screening", [True, False])
def test_the_min_error_candidate_with_a_rhp_pole_is_not_selected(screening: bool) -> None:
    """A clamped-wing truth whose lift feeds back on itself with +0.3 1/s (grows by 2.5x over a record, not a
    divergence): without the check the grid selects it (the exact model, the smallest error); with it, every
    model with that pole is inadmissible and the selection is a stable model."""
    xi = np.zeros((2, len(TERMS)))  # a clamped wing: the motion terms of Eq. 14 are zero columns
    xi[:, TERMS.index("zK_dot_ug_uinf")] = 6.21, 1.64
    xi[0, TERMS.index("dCL")] = 0.3
    features, evals, folds = _dataset(xi, "clamped")
    grid = (np.logspace(-4, 1, 6), np.logspace(-8, 0, 3))
    plain = CoupledRomSimulator(tuple(TERMS), PAPER_STRUCTURE, REF, {"mode": "clamped"})
    out = sindy_grid(features, folds, evals, TERMS, *grid, plain, screening=screening)
    np.testing.assert_array_equal(out.min_aic.support, xi != 0)  # the test can fail: the truth wins unchecked
    checked = CoupledRomSimulator(tuple(TERMS), PAPER_STRUCTURE, REF, {"mode": "clamped", "admissibility_dt": 4e-3})
    out = sindy_grid(features, folds, evals, TERMS, *grid, checked, screening=screening)
    sel = out.min_aic.coefficients * out.min_aic.support
    growth, _ = pole_summary(TERMS, sel, {"mode": "clamped"}, PAPER_STRUCTURE, REF)
    assert growth[0] <= checked.pole_bounds().growth
    truth_rows = (out.table["support_CL"] == "dCL + zK_dot_ug_uinf")
    assert truth_rows.any() and (out.table.loc[truth_rows, "inadmissible"] == "rhp-pole").all()
    assert out.table.loc[truth_rows, "diverged"].all()
    assert (out.summary["reason"] == "rhp-pole").any()
    assert np.isposinf(out.summary.loc[out.summary["reason"] == "rhp-pole", "mean_aic_hat"]).all()


def test_an_inadmissible_refit_gives_way_to_the_next_grid_point() -> None:
    """The folds' models were admissible, the refit on all cases is not: the next point's refit is selected."""
    import pandas as pd

    from svgpipe.ident.sindy.selection import AllDivergedError, select_min_aic
    from svgpipe.ident.sindy.stlsq import LsqData

    rng = np.random.default_rng(3)
    theta = rng.standard_normal((300, 3))
    y = theta @ np.array([[1.0, 0.0], [0.0, 2.0], [0.01, 0.0]]) + 1e-3 * rng.standard_normal((300, 2))
    lsq = LsqData.from_arrays(theta, y)
    summary = pd.DataFrame({"normalize": [False, False], "threshold_CL": [1e-4, 0.1], "threshold_CM": [1e-4, 0.1],
                            "alpha_CL": [0.0, 0.0], "alpha_CM": [0.0, 0.0],
                            "mean_aic_hat": [-10.0, -9.0], "mean_d": [4.0, 2.0]})

    def with_third_term(coef: np.ndarray) -> np.ndarray:  # "inadmissible": uses the small third column
        return (coef[:, 0, 2] != 0).astype(np.int64)

    chosen = select_min_aic(summary, ("a", "b", "c"), lsq, inadmissible=with_third_term)
    assert chosen.hyperparameters["threshold_CL"] == 0.1 and not chosen.support[0, 2]
    assert chosen.metadata["passed_over"][0]["reason"] == "rhp-pole"
    with pytest.raises(AllDivergedError):
        select_min_aic(summary, ("a", "b", "c"), lsq, inadmissible=lambda c: np.ones(len(c), dtype=np.int64))
