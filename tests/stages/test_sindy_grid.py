"""Stage ``sindy-grid``: selection, refit on all cases, tie-break, CV strata, per-sample thresholds, holdout.

Data: eight gust cases (k = 0.1, 0.3, 0.5, 0.7, each with a + and a - gust, 1-cos gusts with prescribed
sinusoidal heave and pitch), loads from the paper's Eq. 14 model (typed in, ``stage_inputs.EQ14``) in
``prescribed`` structure mode. The targets dC_L', dC_M' are Xi Theta exactly (noise-free, exact derivatives);
the measured dC_L, dC_M are the model's integrals written out from the filter outputs (dC_L = -0.0992 h'/b +
6.21 z_K(u_g/u_inf), dC_M = -0.0485 z_W(h'/b) + 1.64 z_K), not from the ROM, so the scoring simulations
reproduce them only to the ROM's discretization error (the h''/b term is integrated with the trapezoidal rule:
O(dt^2)). The features come from the ``library`` stage.

Expected values are independent of the stage: the truth, numpy least squares on the stacked feature
tables, and a small STLSQ written out here (pysindy's algorithm: threshold the ridge solution on
normalized columns until the support settles, then the unbiased least-squares refit).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd
import pytest
from stage_inputs import EQ14, cases_table, coefficient_rows, derivatives_table

from svgpipe.errors import InputError
from svgpipe.ident.sindy.library import eq13_inputs
from svgpipe.ident.sindy.selection import best_point
from svgpipe.physics.indicial import kuessner_filter, wagner_filter
from svgpipe.physics.reference import Reference
from svgpipe.pipeline.store import encode
from svgpipe.pipeline.testing import FakeContext
from svgpipe.stages.library import LibraryParams, library
from svgpipe.stages.settings import StructureSettings
from svgpipe.stages.sindy_grid import SindyGridParams, sindy_grid_stage

REF = Reference()
STRUCTURE = StructureSettings(mode="prescribed").structure  # GLOBALS' structure
TERMS = ["dCL", "dCM", "theta_dot", "h_ddot_b", "theta_ddot", "zW_dot_theta", "zW_dot_hdot_b",
         "zW_dot_theta_dot", "ug_dot_uinf", "zK_dot_ug_uinf"]
XI = coefficient_rows(EQ14, TERMS)
SUPPORT = XI != 0
DT = 2e-3
T = np.arange(0.0, 0.6 + DT / 2, DT)
KS = (0.1, 0.1, 0.3, 0.3, 0.5, 0.5, 0.7, 0.7)
SIGNS = (1, -1, 1, -1, 1, -1, 1, -1)
GLOBALS = {"reference": {}, "structure": {"mode": "prescribed"}, "seed": 0}


def _case_signals(c: int, k: float, sign: int) -> dict[str, np.ndarray]:
    """1-cos gust of reduced frequency k = pi b / H (amplitude 5 m/s, sign ``sign``) from t = 0, and a
    prescribed motion (sines starting at rest for h, theta) that differs from case to case."""
    b, u = REF.b, REF.u_inf
    duration = 2 * (np.pi * b / k) / u
    wg = 2 * np.pi / duration
    on = T <= duration
    w1, w2 = 9.0 + 3 * c, 5.0 + 2 * c
    th0, h0 = 0.02 * (1 + 0.3 * c), 0.04 * (1 + 0.2 * c)
    return {"theta": th0 * np.sin(w1 * T), "theta_dot": th0 * w1 * np.cos(w1 * T),
            "theta_ddot": -th0 * w1**2 * np.sin(w1 * T), "h": h0 * (1 - np.cos(w2 * T)),
            "h_dot": h0 * w2 * np.sin(w2 * T), "h_ddot": h0 * w2**2 * np.cos(w2 * T),
            "u_g": np.where(on, 2.5 * sign * (1 - np.cos(wg * T)), 0.0),
            "u_g_dot": np.where(on, 2.5 * sign * wg * np.sin(wg * T), 0.0)}


def _dataset(*, xi_of: dict[str, np.ndarray] | None = None, perturb: float = 0.0,
             extra: Sequence[tuple[str, float, int]] = ()) -> dict[str, Any]:
    """The stage's inputs. ``xi_of[case]``: another truth for that case; ``perturb``: a case-dependent
    model error added to the targets (a signal outside the library); ``extra``: more (case_id, k, sign)."""
    specs = [(f"g{c}", k, s) for c, (k, s) in enumerate(zip(KS, SIGNS, strict=True))] + list(extra)
    signals, rows = {}, []
    for c, (cid, k, sign) in enumerate(specs):
        sig = _case_signals(c, k, sign)
        xi = (xi_of or {}).get(cid, XI)
        u = eq13_inputs(T, sig, REF)
        theta_u = np.column_stack([u[n] for n in TERMS[2:]])
        x_dot = theta_u @ xi[:, 2:].T  # state-free truth: the dCL, dCM columns have zero coefficients
        x_dot += perturb * (c + 1) * np.column_stack([np.sin(23 * T + c), np.cos(17 * T)])
        z_k, _ = kuessner_filter(T, sig["u_g"] / REF.u_inf, REF)
        z_w, _ = wagner_filter(T, sig["h_dot"] / REF.b, REF)
        integrals = {"h_ddot_b": sig["h_dot"] / REF.b, "zW_dot_hdot_b": z_w, "zK_dot_ug_uinf": z_k}
        x = np.column_stack([sum(xi[e, TERMS.index(n)] * v for n, v in integrals.items()) for e in (0, 1)])
        assert np.count_nonzero(xi[:, [TERMS.index(n) for n in TERMS if n not in integrals]]) == 0
        signals[cid] = {"t": T, **sig, "dCL": x[:, 0], "dCM": x[:, 1], "dCL_dot": x_dot[:, 0], "dCM_dot": x_dot[:, 1]}
        rows.append({"case_id": cid, "kind": "gust", "sign": sign, "k": k})
    derivatives, cases = derivatives_table(signals), cases_table(rows)
    # the derivative form (the default is integral): the targets' model error ``perturb`` is one of the derivatives
    lib = library({"derivatives": derivatives, "cases": cases}, LibraryParams(formulation="derivative"),
                  FakeContext(GLOBALS))
    assert lib["library.json"]["terms"] == TERMS
    return {"features": lib["features.parquet"], "library": lib["library.json"], "derivatives": derivatives,
            "cases": cases}


def _run(inputs: dict[str, Any], **params: Any) -> tuple[dict[str, Any], FakeContext]:
    ctx = FakeContext(GLOBALS)
    out = sindy_grid_stage(inputs, SindyGridParams(**params), ctx)
    for name, value in out.items():
        assert len(encode(name, value)) > 0
    return out, ctx


def _stacked(inputs: dict[str, Any], case_ids: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    f = inputs["features"]
    rows = pd.concat([f[f["case_id"] == c] for c in case_ids])
    return rows[TERMS].to_numpy(), rows[["dCL_dot", "dCM_dot"]].to_numpy()


def _stlsq(theta: np.ndarray, y: np.ndarray, threshold: float, alpha: float, *, normalize: bool,
           per_sample: bool = True, max_iter: int = 20) -> tuple[np.ndarray, np.ndarray]:
    """Reference STLSQ (pysindy's, per equation): (support (2, p), unbiased coefficients (2, p)).

    With ``per_sample`` the data is scaled by 1/sqrt(n) first (what the stage's documentation says)."""
    scale = 1 / np.sqrt(len(theta)) if per_sample else 1.0
    th, yy = theta * scale, y * scale
    norms = np.linalg.norm(th, axis=0) if normalize else np.ones(th.shape[1])
    x = th / norms
    support = np.zeros((2, th.shape[1]), dtype=bool)
    coef = np.zeros((2, th.shape[1]))
    for e in range(2):
        ind = np.ones(th.shape[1], dtype=bool)
        for _ in range(max_iter):
            xs = x[:, ind]
            c = np.linalg.solve(xs.T @ xs + alpha * np.eye(ind.sum()), xs.T @ yy[:, e])
            new = ind.copy()
            new[np.flatnonzero(ind)[np.abs(c) < threshold]] = False
            if np.array_equal(new, ind):
                break
            ind = new
        support[e] = ind
        coef[e, ind] = np.linalg.lstsq(theta[:, ind], y[:, e], rcond=None)[0]
    return support, coef


def _min_aic(out: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    model = out["models:gust_min_aic.json"]
    assert model["terms"] == TERMS
    coef = np.array(model["coefficients"])
    return coef != 0, coef


def test_noise_free_sparse_model_is_recovered_exactly() -> None:
    """On noise-free data from Eq. 14 the min-AIC model has Eq. 14's support and coefficients (to 1e-8,
    the least-squares round-off on a library of condition number ~1e3), the overfit model (every term, plain
    least squares) is Eq. 14 too, and both reproduce the measured loads (NRMSE < 1e-4: the ROM's O(dt^2)
    integration of h''/b is the only difference)."""
    inputs = _dataset()
    out, ctx = _run(inputs, threshold={"values": [1e-3, 0.05, 1.0]}, alpha={"values": [1e-8]},
                    normalize_columns=[True])
    support, coef = _min_aic(out)
    np.testing.assert_array_equal(support, SUPPORT)
    np.testing.assert_allclose(coef, XI, rtol=0, atol=1e-8)
    assert out["selection.json"]["min_aic"]["equations"]["CL"].keys() == {"h_ddot_b", "zK_dot_ug_uinf"}
    assert out["models:gust_min_aic.json"]["mode"] == "prescribed"
    assert out["models:gust_min_aic.json"]["metadata"]["d"] == 4
    overfit = np.array(out["models:gust_overfit.json"]["coefficients"])
    np.testing.assert_allclose(overfit, XI, rtol=0, atol=1e-8)
    for name in ("min_aic", "overfit"):
        for cid, e in out["selection.json"]["per_case_nrmse"][name].items():
            assert e["dCL"] < 1e-4 and e["dCM"] < 1e-4, (name, cid, e)
    pred = out["predictions.parquet"]
    meas = pred[(pred["model"] == "measured") & (pred["case_id"] == "g3")]
    np.testing.assert_allclose(meas["dCL"], inputs["derivatives"].query("case_id == 'g3'")["dCL"], rtol=0, atol=0)
    assert ctx.warnings == []


def test_min_aic_model_is_refit_on_all_cases() -> None:
    """With a case-dependent model error in the targets (a signal outside the library), the min-AIC model
    equals STLSQ with its hyperparameters refit on ALL cases (reference STLSQ here, to 1e-9) and NOT the refit
    on a fold's training cases (which differs by more than 1e-5): the refit must see every case. The overfit
    model is least squares on all cases."""
    inputs = _dataset(perturb=0.02)
    out, _ = _run(inputs, threshold={"values": [0.1]}, alpha={"values": [1e-8]}, normalize_columns=[True])
    support, coef = _min_aic(out)
    all_ids = [f"g{c}" for c in range(8)]
    theta, y = _stacked(inputs, all_ids)
    ref_support, ref_coef = _stlsq(theta, y, 0.1, 1e-8, normalize=True)
    np.testing.assert_array_equal(support, ref_support)
    assert 4 < support.sum() < support.size  # the model error brings in more terms, not all
    np.testing.assert_allclose(coef, ref_coef, rtol=1e-9, atol=1e-12)
    folds = out["selection.json"]["folds"]
    assert len(folds) == 2
    for fold in folds:
        _, fold_coef = _stlsq(*_stacked(inputs, fold["train"]), 0.1, 1e-8, normalize=True)
        assert np.max(np.abs(fold_coef - coef)) > 1e-5
    overfit = np.array(out["models:gust_overfit.json"]["coefficients"])
    np.testing.assert_allclose(overfit, np.linalg.lstsq(theta, y, rcond=None)[0].T, rtol=1e-9, atol=1e-12)


def test_tie_break_through_the_stage() -> None:
    """Noise-free data: many grid points give Eq. 14's support in every fold, so the same model and the same
    mean AIC-hat. The stage picks, among them, by the documented order (smaller mean d, larger threshold_CL,
    larger threshold_CM, larger alpha, normalize True before False) -- here threshold 0.1 for both equations
    (normalized coefficients of Eq. 14 are >= 0.21, raw ones down to 0.0485, so normalize False keeps it only
    up to 0.01), alpha 1e-6 and normalize True."""
    inputs = _dataset()
    out, _ = _run(inputs, threshold={"values": [1e-3, 0.01, 0.1]}, alpha={"values": [1e-8, 1e-6]},
                  normalize_columns=[False, True])
    s = out["scores.parquet"]
    best = s["mean_aic_hat"].min()
    tied = s[s["mean_aic_hat"] == best]
    assert len(tied) > 10 and set(tied["normalize"]) == {False, True}
    expected = tied.sort_values(["d", "threshold_CL", "threshold_CM", "alpha_CL", "alpha_CM", "normalize"],
                                ascending=[True, False, False, False, False, False]).iloc[0]
    hyper = out["selection.json"]["min_aic"]["hyperparameters"]
    keys = ("threshold_CL", "threshold_CM", "alpha_CL", "alpha_CM")
    assert (*(hyper[k] for k in keys), hyper["normalize_columns"]) == (*(expected[k] for k in keys),
                                                                         expected["normalize"])
    assert (*(hyper[k] for k in keys), hyper["normalize_columns"]) == (0.1, 0.1, 1e-6, 1e-6, True)
    assert s["selected"].sum() == 1
    assert s.loc[s["selected"], [*keys, "normalize"]].iloc[0].tolist() == [0.1, 0.1, 1e-6, 1e-6, True]
    # only normalize differs: True wins
    out, _ = _run(inputs, threshold={"values": [1e-3, 0.01]}, alpha={"values": [1e-6]},
                  normalize_columns=[False, True])
    hyper = out["selection.json"]["min_aic"]["hyperparameters"]
    assert (hyper["threshold_CL"], hyper["threshold_CM"], hyper["normalize_columns"]) == (0.01, 0.01, True)


def _summary(rows: list[tuple]) -> pd.DataFrame:
    """Rows (mean_aic_hat, mean_d, threshold_CL, threshold_CM, alpha, normalize) with one shared alpha, or
    (mean_aic_hat, mean_d, threshold_CL, threshold_CM, alpha_CL, alpha_CM, normalize)."""
    rows = [r if len(r) == 7 else (*r[:5], r[4], r[5]) for r in rows]
    return pd.DataFrame(rows, columns=["mean_aic_hat", "mean_d", "threshold_CL", "threshold_CM", "alpha_CL",
                                       "alpha_CM", "normalize"])


def test_tie_break_order_on_a_constructed_summary() -> None:
    """A summary with ties in mean AIC-hat: each documented criterion decides in turn (removing the winner
    exposes the next criterion). A lower AIC-hat beats every tie-breaker; +inf (diverged) never wins."""
    rows = [
        (-10.0, 4.0, 0.1, 0.1, 1e-3, 1e-3, True),   # 0: the winner
        (-10.0, 4.0, 0.1, 0.1, 1e-3, 1e-3, False),  # 1: loses on normalize only
        (-10.0, 4.0, 0.1, 0.1, 1e-3, 1e-6, True),   # 2: loses on alpha_CM
        (-10.0, 4.0, 0.1, 0.1, 1e-6, 1.0, True),    # 3: loses on alpha_CL
        (-10.0, 4.0, 0.1, 0.01, 1.0, 1.0, True),    # 4: loses on threshold_CM
        (-10.0, 4.0, 0.01, 1.0, 1.0, 1.0, True),    # 5: loses on threshold_CL
        (-10.0, 5.0, 1.0, 1.0, 1.0, 1.0, True),     # 6: loses on mean d
        (-9.0, 1.0, 10.0, 10.0, 1.0, 1.0, True),    # 7: higher AIC-hat
        (np.inf, 0.0, 10.0, 10.0, 1.0, 1.0, True),  # 8: diverged
    ]
    order = [6, 2, 8, 0, 5, 3, 7, 1, 4]  # shuffled, so that row position cannot decide
    summary = _summary([rows[i] for i in order]).set_axis(order)
    for expected in range(8):
        assert best_point(summary).name == expected
        summary = summary.drop(index=expected)


def test_a_perfect_model_with_minus_inf_aic_is_selected() -> None:
    """AIC-hat = -inf (zero simulation error) is the best possible score (ident.sindy.criteria.delta_aic gives it 0)."""
    summary = _summary([(-np.inf, 4.0, 0.1, 0.1, 1e-3, True), (-5.0, 4.0, 0.01, 0.01, 1e-3, True)])
    assert best_point(summary).name == 0


def _eval_ids(out: dict[str, Any]) -> list[str]:
    return [c for f in out["selection.json"]["folds"] for c in f["eval"]]


def test_k_split_moves_cases_between_cv_strata() -> None:
    """Eight cases, k in {0.1, 0.3, 0.5, 0.7} x {+, -}, two folds of two evaluation cases. The strata are
    (sign, k <= k_split): with k_split 0.4 there are four strata of two cases and the four evaluation slots
    go one to each; with k_split 0.2 the two k = 0.1 cases form strata whose quota (0.5) loses the remainder
    to the larger strata, so no k = 0.1 case is evaluated; with k_split 0.6 likewise no k = 0.7 case."""
    inputs = _dataset()
    k_of = dict(zip(inputs["cases"]["case_id"], inputs["cases"]["k"], strict=True))
    sign_of = dict(zip(inputs["cases"]["case_id"], inputs["cases"]["sign"], strict=True))
    grid = {"threshold": {"values": [0.1]}, "alpha": {"values": [1e-8]}, "normalize_columns": [True],
            "eval_fraction": 0.25}
    out, ctx = _run(inputs, **grid)
    ev = _eval_ids(out)
    assert len(ev) == 4 and ctx.notes["fold_0_eval"] + ctx.notes["fold_1_eval"] == ev
    assert sorted((sign_of[c], k_of[c] <= 0.4) for c in ev) == [(-1, False), (-1, True), (1, False), (1, True)]
    out, _ = _run(inputs, k_split=0.2, **grid)
    ev = _eval_ids(out)
    assert all(k_of[c] > 0.2 for c in ev) and sorted(sign_of[c] for c in ev) == [-1, -1, 1, 1]
    out, _ = _run(inputs, k_split=0.6, **grid)
    ev = _eval_ids(out)
    assert all(k_of[c] < 0.6 for c in ev) and sorted(sign_of[c] for c in ev) == [-1, -1, 1, 1]


def test_per_sample_false_changes_what_a_threshold_means() -> None:
    """normalize True, threshold 0.25: per sample (default) a normalized coefficient is xi_j RMS(theta_j)
    (0.21 for dC_M's z_W'(h'/b) term, below 0.25: dropped), without it xi_j ||theta_j||_2 = sqrt(n) times
    more (kept). The expected supports come from the reference STLSQ and the RMS written out here."""
    inputs = _dataset()
    theta, y = _stacked(inputs, [f"g{c}" for c in range(8)])
    rms = np.sqrt(np.mean(theta**2, axis=0))
    j = TERMS.index("zW_dot_hdot_b")
    assert 0.15 < abs(XI[1, j]) * rms[j] < 0.25 < abs(XI[1, j]) * rms[j] * np.sqrt(len(theta))
    grid = {"threshold": {"values": [0.25]}, "alpha": {"values": [1e-8]}, "normalize_columns": [True]}
    out, _ = _run(inputs, **grid)
    support, coef = _min_aic(out)
    expected = SUPPORT.copy()
    expected[1, j] = False
    np.testing.assert_array_equal(support, expected)
    ref_support, ref_coef = _stlsq(theta, y, 0.25, 1e-8, normalize=True, per_sample=True)
    np.testing.assert_array_equal(ref_support, expected)
    np.testing.assert_allclose(coef, ref_coef, rtol=1e-9, atol=1e-12)

    out, _ = _run(inputs, per_sample=False, **grid)
    support, coef = _min_aic(out)
    np.testing.assert_array_equal(support, SUPPORT)
    np.testing.assert_array_equal(_stlsq(theta, y, 0.25, 1e-8, normalize=True, per_sample=False)[0], SUPPORT)
    np.testing.assert_allclose(coef, XI, rtol=0, atol=1e-8)


def test_holdout_cases_are_neither_fitted_nor_scored() -> None:
    """A ninth case made by another model (Eq. 14 with dC_L's coefficients doubled) is held out: the models
    are still exactly Eq. 14 (it was not fitted), no fold trains or evaluates on it and the grid table has no
    error column for it (it was not scored); it is predicted, flagged held_out, and its dC_L NRMSE is large."""
    xi2 = XI.copy()
    xi2[0] *= 2.0
    inputs = _dataset(xi_of={"gh": xi2}, extra=[("gh", 0.3, 1)])
    out, _ = _run(inputs, threshold={"values": [1e-3, 0.05]}, alpha={"values": [1e-8]}, normalize_columns=[True],
                  holdout=["gh"])
    support, coef = _min_aic(out)
    np.testing.assert_array_equal(support, SUPPORT)
    np.testing.assert_allclose(coef, XI, rtol=0, atol=1e-8)
    np.testing.assert_allclose(np.array(out["models:gust_overfit.json"]["coefficients"]), XI, rtol=0, atol=1e-8)
    for fold in out["selection.json"]["folds"]:
        assert "gh" not in fold["train"] and "gh" not in fold["eval"]
    assert "eval_error:gh" not in out["grid.parquet"].columns
    meta = out["models:gust_min_aic.json"]["metadata"]
    assert meta["held_out"] == ["gh"] and "gh" not in meta["cases"]
    pred = out["predictions.parquet"]
    assert set(pred.loc[pred["held_out"], "case_id"]) == {"gh"}
    e = out["selection.json"]["per_case_nrmse"]["min_aic"]["gh"]
    assert e["held_out"] is True and e["dCL"] > 0.3  # the case's dC_L is twice the model's (NRMSE ~ 0.5)
    with pytest.raises(InputError, match="holdout case 'nope'"):
        _run(inputs, threshold={"values": [0.05]}, alpha={"values": [1e-8]}, holdout=["nope"])


def test_each_fold_is_scored_on_its_own_evaluation_cases() -> None:
    """grid.parquet: a fold's rows carry an evaluation error for exactly that fold's evaluation cases (disjoint
    from its training cases), and with ``criterion: eq11`` each AIC-hat is Eq. 11 of those errors,
    2 ln(mean error) + 2 d."""
    inputs = _dataset(perturb=0.02)
    out, _ = _run(inputs, threshold={"values": [1e-3, 0.1, 1.0]}, alpha={"values": [1e-8]},
                  normalize_columns=[False, True], criterion="eq11")
    table = out["grid.parquet"]
    folds = out["selection.json"]["folds"]
    columns = [c for c in table.columns if c.startswith("eval_error:")]
    assert sorted(columns) == sorted(f"eval_error:{c}" for f in folds for c in f["eval"])
    for f, fold in enumerate(folds):
        assert not set(fold["train"]) & set(fold["eval"])
        assert sorted(fold["train"] + fold["eval"]) == [f"g{c}" for c in range(8)]
        rows = table[table["fold"] == f]
        own = [f"eval_error:{c}" for c in fold["eval"]]
        assert rows[own].notna().all().all()
        assert rows[[c for c in columns if c not in own]].isna().all().all()
        np.testing.assert_allclose(rows["aic_hat"], 2 * np.log(rows[own].mean(axis=1)) + 2 * rows["d"], rtol=1e-12)
    summary = out["scores.parquet"]
    keys = ["normalize", "threshold_CL", "threshold_CM", "alpha_CL", "alpha_CM"]
    mean = table.groupby(keys)["aic_hat"].mean()
    np.testing.assert_allclose(summary.set_index(keys)
                               ["mean_aic_hat"].loc[mean.index], mean, rtol=1e-12)


@pytest.mark.parametrize("lift_only", [False, True])
def test_a_selected_equation_without_terms_is_warned_of(lift_only: bool) -> None:
    """A selected model with no term in an identified equation predicts that load as zero (relative error 1 on every
    case): the stage says so (found on paper-eq16 data with prescribed motion fitted in structure mode free, where
    every model of the grid simulated worse than zero and dC_L' = dC_M' = 0 was exported without a word). Lift-only
    data do not identify dC_M', so an empty dC_M' is no news there."""
    from svgpipe.ident.sindy.selection import SelectedModel
    from svgpipe.ident.sindy.simulator import CoupledRomSimulator
    from svgpipe.physics.structure import PAPER_STRUCTURE
    from svgpipe.stages.sindy_grid import admissibility_note

    terms = ("h_ddot_b", "zK_dot_ug_uinf")
    coef = np.array([[-0.0992, 6.21], [0.0, 0.0]])
    rom = {"mode": "free", "outputs": ("dCL", "dCM"), "admissibility_dt": 1e-3,
           **({"scored": ("dCL",)} if lift_only else {})}
    sim = CoupledRomSimulator(terms, PAPER_STRUCTURE, Reference(), rom)
    ctx = FakeContext()
    admissibility_note(SelectedModel(terms, coef, coef != 0, {}, {}), sim, ctx)
    warned = [w for w in ctx.warnings if "no term in" in w]
    if lift_only:
        assert warned == []
    else:
        assert len(warned) == 1 and "dCM'" in warned[0] and "dCL'" not in warned[0]
    ctx = FakeContext()
    admissibility_note(SelectedModel(terms, coef, np.ones_like(coef, dtype=bool), {}, {}), sim, ctx)
    assert not [w for w in ctx.warnings if "no term in" in w]


def test_the_grid_gets_every_setting_of_the_section_and_the_stage_notes_what_it_did(monkeypatch) -> None:
    """What the stage hands the grid (svgpipe.ident.sindy.selection.sindy_grid), setting by setting, with values
    that are none of the defaults; the folds built with the run's seed; the simulator at the data's time step; the
    notes and the records that say how the model was selected (issue 33: the stage glue's mutmut survivors)."""
    import svgpipe.stages.sindy_grid as module
    from svgpipe.ident.sindy.folds import stratified_case_folds

    inputs = _dataset()
    # the regression columns and targets are the ones the library names (the integral form's differ from its terms)
    lib = inputs["library"]
    renamed = {**{c: f"column {c}" for c in lib["columns"]}, **{c: f"target {c}" for c in lib["targets"]}}
    inputs = {**inputs, "features": inputs["features"].rename(columns=renamed),
              "library": {**{k: v for k, v in lib.items() if k != "indicial"},  # a library file without it: fixed
                          "columns": [renamed[c] for c in lib["columns"]],
                          "targets": [renamed[c] for c in lib["targets"]]}}
    seen: dict[str, Any] = {}
    real = module.sindy_grid

    def grid(features, folds, eval_cases, terms, thresholds, alphas, simulator, **kw):  # noqa: ANN001, ANN003, ANN202
        seen.update(features=features, folds=folds, eval_cases=eval_cases, terms=terms, thresholds=thresholds,
                    alphas=alphas, simulator=simulator, kw=kw)
        return real(features, folds, eval_cases, terms, thresholds, alphas, simulator, **kw)

    monkeypatch.setattr(module, "sindy_grid", grid)
    monkeypatch.setattr(module, "divergence_summary", lambda table, terms: "2 models diverged")
    provenance = {"inputs": {"features": "f" * 8}, "config_hash": "c" * 8, "svgpipe_version": "9.9.9"}
    ctx = FakeContext({**GLOBALS, "seed": 5, "provenance": provenance})
    params = SindyGridParams(threshold={"values": [1e-3, 0.05]}, alpha={"values": [1e-8, 1e-6]},
                             normalize_columns=[True], per_equation=True, per_equation_alpha=False, max_iter=7,
                             chunk_size=3, per_sample=False, parsimony="min", criterion="eq11", aic_errors="per-state",
                             aic_log_weight=3.0, scoring="full", refit_check=False, folds=2, eval_fraction=0.25,
                             k_split=0.2, bags=0)
    out = sindy_grid_stage(inputs, params, ctx)
    kw = seen["kw"]
    assert {k: v for k, v in kw.items() if k != "map"} == {
        "normalize": (True,), "per_equation": True, "per_equation_alpha": False, "max_iter": 7, "chunk_size": 3,
        "per_sample": False, "parsimony": "min", "per_state": True, "log_weight": 3.0, "criterion": "eq11",
        "screening": False, "refit_check": False}
    assert seen["thresholds"].tolist() == [1e-3, 0.05] and seen["alphas"].tolist() == [1e-8, 1e-6]
    assert seen["terms"] == TERMS and ctx.mapped and set(ctx.mapped) == {"ROM simulations"}
    ids = [f"g{c}" for c in range(8)]
    want = stratified_case_folds(ids, list(SIGNS), list(KS), folds=2, eval_fraction=0.25, seed=5, k_split=0.2)
    assert [(f.train, f.eval) for f in seen["folds"]] == [(f.train, f.eval) for f in want]
    for i, f in enumerate(want):
        assert ctx.notes[f"fold_{i}_eval"] == list(f.eval)
    features = inputs["features"]
    for cid in ids:
        rows = features[features["case_id"] == cid].sort_values("t")
        np.testing.assert_array_equal(seen["features"][cid][0], rows[inputs["library"]["columns"]].to_numpy())
        np.testing.assert_array_equal(seen["features"][cid][1], rows[inputs["library"]["targets"]].to_numpy())
    sim = seen["simulator"]
    assert sim.rom_kwargs == {"mode": "prescribed", "outputs": ("dCL", "dCM"), "admissibility_dt": pytest.approx(DT)}
    selection = out["selection.json"]
    assert selection["terms"] == TERMS and selection["folds"] == [{"train": list(f.train), "eval": list(f.eval)}
                                                                  for f in want]
    assert selection["scoring"] == "full" and selection["grid"] == {
        "thresholds": [1e-3, 0.05], "alphas": [1e-8, 1e-6], "normalize_columns": [True], "per_equation": True,
        "per_equation_alpha": False}
    assert ctx.notes["grid_points"] == selection["grid_points"] == len(out["scores.parquet"]) > 0
    # scoring full: every distinct model of every fold is simulated nonlinearly
    assert ctx.notes["models_simulated_nonlinearly_per_fold"] == ctx.notes["distinct_models_per_fold"]
    assert all(n > 0 for n in ctx.notes["distinct_models_per_fold"])
    assert ctx.notes["distinct_models_per_fold"] == selection["distinct_models_per_fold"]
    assert ctx.notes["models_simulated_nonlinearly_per_fold"] == selection["models_simulated_nonlinearly_per_fold"]
    assert ctx.notes["inadmissible_models"] == selection["inadmissible"] == 0
    assert selection["diverged"] == int(out["grid.parquet"]["diverged"].sum()) and type(selection["diverged"]) is int
    assert "2 models diverged" in ctx.warnings  # scoring full: no note on screened models
    meta = out["models:gust_min_aic.json"]["metadata"]
    assert meta["selected_by"] == "parsimony min over folds" and meta["name"] == "gust_min_aic"
    assert meta["hyperparameters"] == selection["min_aic"]["hyperparameters"] and "threshold_CL" in meta[
        "hyperparameters"]
    over = out["models:gust_overfit.json"]["metadata"]
    scores = out["scores.parquet"]
    assert meta["aic_hat"] == float(scores[scores["selected"]].iloc[0]["mean_aic_hat"]) == selection["min_aic"][
        "aic_hat"]
    assert meta["d"] == int(np.count_nonzero(out["models:gust_min_aic.json"]["coefficients"]))
    assert over["d"] == int(np.count_nonzero(out["models:gust_overfit.json"]["coefficients"])) == 2 * len(TERMS)
    assert (over["name"], over["aic_hat"]) == ("gust_overfit", None)
    assert over["hyperparameters"] == selection["overfit"]["hyperparameters"]
    assert meta["per_case_nrmse"] == selection["per_case_nrmse"]["min_aic"]
    assert over["per_case_nrmse"] == selection["per_case_nrmse"]["overfit"]
    assert meta["per_case_nrmse"] != over["per_case_nrmse"]
    assert {"growth_rate", "fastest_pole", "column_condition", "passed_over"} <= set(meta["admissibility"])
    for m in (meta, over):
        assert (m["data_hashes"], m["config_hash"], m["svgpipe_version"]) == ({"features": "f" * 8}, "c" * 8, "9.9.9")
        assert (m["cases"], m["held_out"], m["lift_only"]) == (ids, [], False)
        assert m["folds"] == [{"train": list(f.train), "eval": list(f.eval)} for f in want]
    assert out["models:gust_overfit.json"]["metadata"]["selected_by"] == "all candidate terms"
    assert "uncertainty" not in out["models:gust_min_aic.json"] or out["models:gust_min_aic.json"][
        "uncertainty"] is None  # bags: 0


def _recorded_fit(monkeypatch, fitted: tuple[str, ...]) -> dict[str, Any]:
    """``reselect_with_fitted_indicial`` replaced by a recorder: it runs the grid it is given once (with the
    simulator it is given) and returns "fitted" functions that are not the textbook ones."""
    from types import SimpleNamespace

    import svgpipe.stages.sindy_grid as module
    from svgpipe.physics.indicial import IndicialFunction

    seen: dict[str, Any] = {"wagner": IndicialFunction("fitted wagner", (0.2, 0.3), (0.05, 0.4)),
                            "kuessner": IndicialFunction("fitted kuessner", (0.6, 0.4), (0.2, 1.5))}

    def reselect(outcome, library, signals, fit_cases, terms, ref, structure, rom, run_grid, progress):  # noqa: ANN001, ANN202
        seen.update(outcome=outcome, library=library, signals=signals, fit_cases=fit_cases, terms=terms, ref=ref,
                    structure=structure, rom=rom, progress=progress)
        features = {cid: (rows[library["columns"]].to_numpy(), rows[library["targets"]].to_numpy())
                    for cid, rows in seen["features"].groupby("case_id")}
        out = run_grid(features, seen["simulator"](rom))
        fit = SimpleNamespace(wagner=seen["wagner"], kuessner=seen["kuessner"], fitted=fitted)
        return SimpleNamespace(outcome=out, fit=fit, note={"rounds": 1})

    monkeypatch.setattr(module, "reselect_with_fitted_indicial", reselect)
    real_table = module.prediction_table

    def table(models, shown, x_dot, simulator, holdout):  # noqa: ANN001, ANN202
        seen["prediction_simulator"] = simulator
        return real_table(models, shown, x_dot, simulator, holdout)

    monkeypatch.setattr(module, "prediction_table", table)
    return seen


@pytest.mark.parametrize("fitted", [("wagner", "kuessner"), ()])
def test_with_fitted_indicial_functions_the_models_carry_and_predict_with_them(monkeypatch, fitted) -> None:
    """``library.indicial: fit`` (svgpipe.ident.sindy.indicial_fit does the fitting): the stage hands the refit
    every fitted case's measured signals and evaluation case, its terms, the plant and the run's progress; the
    model files carry the functions it returns, the predictions are simulated with them, its note is the stage's;
    and when nothing was fitted the stage says so word for word."""
    from svgpipe.ident.sindy.simulator import CoupledRomSimulator
    from svgpipe.physics.indicial import KUESSNER_SEARS_SPARKS, WAGNER_JONES

    inputs = _dataset()
    inputs = {**inputs, "library": {**inputs["library"], "indicial": {"mode": "fit"}}}
    seen = _recorded_fit(monkeypatch, fitted)
    seen["features"] = inputs["features"]
    seen["simulator"] = lambda rom: CoupledRomSimulator(tuple(TERMS), STRUCTURE, REF, rom)
    out, ctx = _run(inputs, threshold={"values": [1e-3, 0.05]}, alpha={"values": [1e-8]}, normalize_columns=[True],
                    holdout=["g7"], bags=0)
    fitted_ids = [f"g{c}" for c in range(7)]
    assert seen["outcome"] is None and seen["library"] is inputs["library"] and seen["terms"] == TERMS
    assert list(seen["signals"]) == fitted_ids and [c.case_id for c in seen["fit_cases"]] == fitted_ids
    derivs = inputs["derivatives"]
    for cid in fitted_ids:
        rows = derivs[derivs["case_id"] == cid].sort_values("t")
        assert sorted(seen["signals"][cid]) == sorted(c for c in rows.columns if c != "case_id")
        np.testing.assert_array_equal(seen["signals"][cid]["dCL"], rows["dCL"].to_numpy())
    assert seen["rom"] == {"mode": "prescribed", "outputs": ("dCL", "dCM"), "admissibility_dt": pytest.approx(DT)}
    assert seen["progress"] == ctx.progress and seen["structure"] == STRUCTURE and seen["ref"] == REF
    for name in ("gust_min_aic", "gust_overfit"):
        model = out[f"models:{name}.json"]
        assert model["indicial"] == {"wagner": {"amplitudes": [0.2, 0.3], "rates": [0.05, 0.4]},
                                     "kuessner": {"amplitudes": [0.6, 0.4], "rates": [0.2, 1.5]}}, name
    kw = seen["prediction_simulator"].rom_kwargs
    assert kw["wagner"] is seen["wagner"] and kw["kuessner"] is seen["kuessner"] and "admissibility_dt" not in kw
    assert kw["wagner"] is not WAGNER_JONES and kw["kuessner"] is not KUESSNER_SEARS_SPARKS
    assert ctx.notes["indicial_fit"] == {"rounds": 1}
    said = "library.indicial fit: the min-AIC model uses no Wagner or Kuessner term, nothing to fit"
    assert (said in ctx.warnings) is (not fitted)


def test_lift_only_data_score_the_lift_equation_and_predict_both_loads(monkeypatch) -> None:
    """Lift-only data (dC_M = 0, prescribed motion): the grid's simulator scores dC_L alone, the predictions'
    simulator shows both loads (no ``scored``), and the stage warns once (word for word in test_sindy_grid_glue)."""
    import svgpipe.stages.sindy_grid as module

    inputs = _dataset()
    derivatives = inputs["derivatives"].assign(dCM=0.0, dCM_dot=0.0)
    features = inputs["features"].assign(dCM_dot=0.0)
    inputs = {**inputs, "derivatives": derivatives, "features": features}
    seen = _recorded_fit(monkeypatch, ())
    real = module.sindy_grid

    def grid(*args, **kw):  # noqa: ANN002, ANN003, ANN202
        seen["grid_simulator"] = args[6]
        return real(*args, **kw)

    monkeypatch.setattr(module, "sindy_grid", grid)
    out, ctx = _run(inputs, threshold={"values": [1e-3, 0.05]}, alpha={"values": [1e-8]}, normalize_columns=[True],
                    bags=0)
    assert seen["grid_simulator"].rom_kwargs["scored"] == ("dCL",)
    assert "scored" not in seen["prediction_simulator"].rom_kwargs
    assert sum("lift-only data (no CM)" in w for w in ctx.warnings) == 1
    assert out["models:gust_min_aic.json"]["metadata"]["lift_only"] is True


def test_a_grid_whose_every_model_diverged_is_the_user_s_data_error(monkeypatch) -> None:
    """... and the defaults reach the grid as the section's docstrings say (screened scoring: screening on)."""
    import svgpipe.stages.sindy_grid as module
    from svgpipe.ident.sindy.selection import AllDivergedError

    seen = {}

    def grid(*args, **kw):  # noqa: ANN002, ANN003, ANN202
        seen.update(kw)
        raise AllDivergedError("every grid point diverged in some fold")

    monkeypatch.setattr(module, "sindy_grid", grid)
    with pytest.raises(InputError) as err:
        _run(_dataset(), threshold={"values": [0.05]}, alpha={"values": [1e-8]})
    assert (err.value.message, err.value.key) == ("every grid point diverged in some fold", "sindy-grid")
    assert {k: v for k, v in seen.items() if k != "map"} == {
        "normalize": (False, True), "per_equation": True, "per_equation_alpha": True, "max_iter": 20, "chunk_size": 64,
        "per_sample": True, "parsimony": "one-se-feedback", "per_state": False, "log_weight": 2.0,
        "criterion": "bic-eff", "screening": True, "refit_check": True}


def test_folds_that_cannot_be_built_are_the_user_s_data_error(monkeypatch) -> None:
    import svgpipe.stages.sindy_grid as module

    def folds(*args, **kw):  # noqa: ANN002, ANN003, ANN202
        raise ValueError("2 folds need at least 4 cases per stratum")

    monkeypatch.setattr(module, "stratified_case_folds", folds)
    with pytest.raises(InputError) as err:
        _run(_dataset(), threshold={"values": [0.05]}, alpha={"values": [1e-8]})
    assert (err.value.message, err.value.key) == (
        "cannot build the cross-validation folds: 2 folds need at least 4 cases per stratum", "sindy-grid.folds")


def test_without_a_run_seed_the_folds_are_drawn_with_seed_zero(monkeypatch) -> None:
    import svgpipe.stages.sindy_grid as module

    seen = {}
    real = module.stratified_case_folds

    def folds(*args, **kw):  # noqa: ANN002, ANN003, ANN202
        seen.update(kw)
        return real(*args, **kw)

    real_uncertainty = module._uncertainty

    def uncertainty(outcome, params, case_ids, seed):  # noqa: ANN001, ANN202
        seen["bagging_seed"] = seed
        return real_uncertainty(outcome, params, case_ids, seed)

    monkeypatch.setattr(module, "stratified_case_folds", folds)
    monkeypatch.setattr(module, "_uncertainty", uncertainty)
    monkeypatch.setattr(module, "divergence_summary", lambda table, terms: "3 models diverged (h''/b)")
    globals_ = {k: v for k, v in GLOBALS.items() if k != "seed"}
    ctx = FakeContext(globals_)
    sindy_grid_stage(_dataset(), SindyGridParams(threshold={"values": [0.05]}, alpha={"values": [1e-8]},
                                                 normalize_columns=[True], bags=2), ctx)
    assert seen["seed"] == 0 and seen["bagging_seed"] == 0
    # a divergence summary is warned; screened scoring (the default) says what a screened divergence is
    assert "3 models diverged (h''/b); a screened model's divergence is that of its linear part" in ctx.warnings


def test_the_uncertainty_is_bagged_with_the_run_s_seed_over_the_fitted_cases(monkeypatch) -> None:
    import svgpipe.stages.sindy_grid as module

    seen = {}
    real = module._uncertainty

    def uncertainty(outcome, params, case_ids, seed):  # noqa: ANN001, ANN202
        seen.update(case_ids=case_ids, seed=seed, bags=params.bags)
        return real(outcome, params, case_ids, seed)

    monkeypatch.setattr(module, "_uncertainty", uncertainty)
    ctx = FakeContext({**GLOBALS, "seed": 11})
    out = sindy_grid_stage(_dataset(), SindyGridParams(threshold={"values": [1e-3, 0.05]}, alpha={"values": [1e-8]},
                                                       normalize_columns=[True], holdout=["g0"], bags=4), ctx)
    assert seen == {"case_ids": [f"g{c}" for c in range(1, 8)], "seed": 11, "bags": 4}
    block = out["models:gust_min_aic.json"]["uncertainty"]
    assert block is not None and block["n_bags"] == 4
