"""The STLSQ grid: deduplication, once-per-model scoring, table, selection and a ground-truth recovery."""

from __future__ import annotations

import multiprocessing
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np
import pytest

from svgpipe.ident.sindy.criteria import relative_errors
from svgpipe.ident.sindy.folds import stratified_case_folds
from svgpipe.ident.sindy.grid import GridModel, GridResult, case_lsq, fold_lsq, grid_points, stlsq_grid
from svgpipe.ident.sindy.scores import score_supports
from svgpipe.ident.sindy.scoring import ScoreTask, score_task
from svgpipe.ident.sindy.selection import AllDivergedError, grid_table, sindy_grid, summary_table
from svgpipe.ident.sindy.simulator import EvalCase
from svgpipe.ident.sindy.stlsq import gram, refit_support, stlsq_gram

TERMS = ("x1", "x2", "u1", "u2", "u3", "u4")
# known sparse linear SINDYc model: x' = A x + B u; the two equations' coefficients differ by 100x
TRUE = np.array([[-1.5, 0.0, 6.0, 0.0, 0.0, 0.0],
                 [0.0, -3.0, 0.0, 0.06, 0.0, 0.0]])


@dataclass(frozen=True)
class LinearSim:
    """x' = Xi [x; u(t)] from x(t0) = 0, classic RK4 with u linear between samples, batched over models.
    ``case.forcing`` is u (n_t, 4). Diverged: |x| > 1e6 or not finite (the rest becomes NaN)."""

    def __call__(self, coefficients, cases):
        coef = np.asarray(coefficients)
        a, bm = coef[:, :, :2], coef[:, :, 2:]
        xhat, div = [], np.zeros((coef.shape[0], len(cases)), dtype=bool)
        for i, c in enumerate(cases):
            u = c.forcing
            dt = np.diff(c.t)
            x = np.zeros((coef.shape[0], 2))
            out = np.full((coef.shape[0], len(c.t), 2), np.nan)
            out[:, 0] = 0.0
            ok = np.ones(coef.shape[0], dtype=bool)

            def f(x, uu):
                return np.einsum("mij,mj->mi", a, x) + bm @ uu

            for n in range(len(c.t) - 1):
                h, u0, u1 = dt[n], u[n], u[n + 1]
                um = 0.5 * (u0 + u1)
                k1 = f(x, u0)
                k2 = f(x + 0.5 * h * k1, um)
                k3 = f(x + 0.5 * h * k2, um)
                k4 = f(x + h * k3, u1)
                x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
                with np.errstate(invalid="ignore"):
                    ok &= np.isfinite(x).all(axis=1) & (np.abs(x) < 1e6).all(axis=1)
                x = np.where(ok[:, None], x, 0.0)
                out[ok, n + 1] = x[ok]
            div[:, i] = ~ok
            xhat.append(out)
        return xhat, div


def _inputs(t, c):
    rng = np.random.default_rng(100 + c)
    width = 1.0 + 0.6 * c
    sign = 1.0 if c % 2 == 0 else -1.0
    on = t <= width
    u1 = sign * np.where(on, 0.5 * (1 - np.cos(2 * np.pi * t / width)), 0.0)
    u2 = 20.0 * np.sin((2 + c) * t) * np.exp(-0.3 * t)
    u3 = np.gradient(u1, t) * 0.3 + 0.2 * np.cos(1.3 * t + c)
    u4 = np.convolve(rng.standard_normal(t.size), np.ones(50) / 50, mode="same")
    return np.column_stack([u1, u2, u3, u4])


def _dataset(n_cases=12, noise=1e-3, seed=0):
    t = np.arange(0.0, 6.0 + 1e-9, 0.01)
    sim = LinearSim()
    features, evals, ids, signs, ks = {}, {}, [], [], []
    rng = np.random.default_rng(seed)
    for c in range(n_cases):
        u = _inputs(t, c)
        cid = f"case{c:02d}"
        x = sim(TRUE[None], [EvalCase(cid, t, np.zeros((t.size, 2)), u)])[0][0][0]
        theta = np.column_stack([x, u])
        y = theta @ TRUE.T
        y = y + noise * np.std(y, axis=0) * rng.standard_normal(y.shape)
        features[cid] = (theta, y)
        evals[cid] = EvalCase(cid, t, x, u)
        ids.append(cid)
        signs.append(1 if c % 2 == 0 else -1)
        ks.append(0.2 if c % 4 < 2 else 0.8)
    return features, evals, ids, signs, ks


THRESHOLDS = np.logspace(-4, 1, 11)
ALPHAS = np.logspace(-6, 0, 4)


def test_fold_data_is_that_of_the_concatenation():
    features, *_ = _dataset(n_cases=3)
    data = case_lsq(features)
    fold = fold_lsq(data, ["case02", "case00"])
    th = np.vstack([features["case02"][0], features["case00"][0]])
    y = np.vstack([features["case02"][1], features["case00"][1]])
    g_ref, b_ref = gram(th, y)
    g, b = fold.gram
    np.testing.assert_allclose(g, g_ref, rtol=1e-12, atol=1e-12 * np.abs(g_ref).max())
    np.testing.assert_allclose(b, b_ref, rtol=1e-12, atol=1e-12 * np.abs(b_ref).max())
    sup = np.array([[1, 0, 1, 1, 0, 1], [0, 1, 1, 0, 1, 1]], dtype=bool)
    coef = refit_support(g, b, sup, lsq=fold)
    for e in range(2):
        n = np.linalg.norm(th[:, sup[e]], axis=0)
        ref = np.linalg.lstsq(th[:, sup[e]] / n, y[:, e], rcond=None)[0] / n
        np.testing.assert_allclose(coef[e, sup[e]], ref, rtol=1e-10)


def test_grid_dedup_and_every_point_equals_direct_stlsq():
    features, _, ids, *_ = _dataset(n_cases=4)
    data = case_lsq(features)
    folds = [fold_lsq(data, ids[:3]), fold_lsq(data, ids[1:])]
    grid = stlsq_grid(folds, TERMS, THRESHOLDS, ALPHAS, per_equation=True)
    assert len(grid.points) == 2 * len(THRESHOLDS) ** 2 * len(ALPHAS)
    for f, fold in enumerate(folds):
        g, b = fold.gram
        keys = [m.support.tobytes() for m in grid.models[f]]
        assert len(keys) == len(set(keys))  # distinct supports only
        assert len(grid.models[f]) < len(grid.points) / 10  # and few of them
        for m in grid.models[f]:
            np.testing.assert_allclose(m.coefficients, refit_support(g, b, m.support, lsq=fold), rtol=1e-12)
        rows = grid.points.sample(200, random_state=f)
        for k, row in rows.iterrows():
            direct = stlsq_gram(g, b, [row.threshold_CL, row.threshold_CM], [row.alpha_CL, row.alpha_CM],
                                normalize_columns=row.normalize, lsq=fold)
            model = grid.models[f][grid.model_index[f, k]]
            np.testing.assert_array_equal(model.support, direct.support)
            np.testing.assert_allclose(model.coefficients, direct.coefficients, rtol=1e-12, atol=0)


def test_shared_grid_is_the_diagonal_of_the_per_equation_grid():
    features, _, ids, *_ = _dataset(n_cases=3)
    g = [fold_lsq(case_lsq(features), ids)]
    shared = stlsq_grid(g, TERMS, THRESHOLDS, ALPHAS, per_equation=False)
    full = stlsq_grid(g, TERMS, THRESHOLDS, ALPHAS, per_equation=True)
    diag = full.points[full.points.threshold_CL == full.points.threshold_CM].reset_index()
    assert len(diag) == len(shared.points)
    np.testing.assert_array_equal(diag[["normalize", "alpha_CL", "alpha_CM", "threshold_CL"]].to_numpy(),
                                  shared.points[["normalize", "alpha_CL", "alpha_CM", "threshold_CL"]].to_numpy())
    for k, kk in enumerate(diag["index"]):
        np.testing.assert_array_equal(shared.models[0][shared.model_index[0, k]].support,
                                      full.models[0][full.model_index[0, kk]].support)


def test_each_distinct_model_is_simulated_once_and_map_is_used():
    features, evals, ids, signs, ks = _dataset(n_cases=8)
    folds = stratified_case_folds(ids, signs, ks, folds=2, eval_fraction=0.13)
    data = case_lsq(features)
    grid = stlsq_grid([fold_lsq(data, f.train) for f in folds], TERMS, THRESHOLDS, ALPHAS)
    seen = []

    def counting_map(func, items):
        items = list(items)
        seen.extend((it.fold, tuple(c.case_id for c in it.cases), it.coefficients.shape[0]) for it in items)
        return [func(it) for it in items]

    scores = score_supports(grid, [[evals[c] for c in f.eval] for f in folds], LinearSim(),
                            map=counting_map, chunk_size=7)
    assert sum(n for *_, n in seen) == grid.n_models
    for f, fold in enumerate(folds):
        assert {cases for ff, cases, _ in seen if ff == f} == {fold.eval}
    # per-case errors are the Eq. 11 integrals of the simulated models
    m0 = grid.models[0][0]
    xh, _ = LinearSim()(m0.coefficients[None], [evals[c] for c in folds[0].eval])
    expected = relative_errors([evals[c].t for c in folds[0].eval], [evals[c].x for c in folds[0].eval],
                               [x[0] for x in xh])
    np.testing.assert_allclose(scores.errors[0][0], expected, rtol=1e-12)


def test_process_pool_map_gives_the_same_scores():
    features, evals, ids, signs, ks = _dataset(n_cases=8)
    folds = stratified_case_folds(ids, signs, ks, folds=2, eval_fraction=0.13)
    data = case_lsq(features)
    grid = stlsq_grid([fold_lsq(data, f.train) for f in folds], TERMS, THRESHOLDS[::3], ALPHAS[::2])
    ev = [[evals[c] for c in f.eval] for f in folds]
    serial = score_supports(grid, ev, LinearSim(), chunk_size=5)
    # fork: the workers inherit this test module (LinearSim is defined here, not in an importable package)
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("fork")) as pool:
        par = score_supports(grid, ev, LinearSim(), map=pool.map, chunk_size=5)
    for f in range(2):
        np.testing.assert_array_equal(serial.aic_hat[f], par.aic_hat[f])


def test_diverging_model_gets_inf_and_is_reported():
    _, evals, ids, *_ = _dataset(n_cases=2)
    stable = TRUE * 1.01
    unstable = TRUE.copy()
    unstable[0, 0] = +40.0
    sup = stable != 0
    models = (GridModel(sup, stable), GridModel(sup, unstable))
    import pandas as pd

    pts = pd.DataFrame({"normalize": [False, True], "alpha_CL": [1e-3, 1e-3], "alpha_CM": [1e-3, 1e-3],
                        "threshold_CL": [0.1, 0.1],
                        "threshold_CM": [0.1, 0.1]})
    grid = GridResult(TERMS, pts, np.array([[0, 1]]), (models,), np.ones((1, 2), dtype=bool))
    scores = score_supports(grid, [[evals[ids[0]], evals[ids[1]]]], LinearSim())
    assert np.isfinite(scores.aic_hat[0][0]) and scores.aic_hat[0][1] == np.inf
    assert list(scores.diverged[0]) == [False, True]
    table = grid_table(grid, scores)
    assert len(table) == 2 and table["diverged"].tolist() == [False, True]
    assert table["delta_aic"].tolist() == [0.0, np.inf]
    summ = summary_table(table)
    assert summ["mean_aic_hat"].iloc[1] == np.inf
    # a direct task too
    res = score_task(ScoreTask(0, 0, np.stack([unstable]), np.array([4]), (evals[ids[0]],), LinearSim()))
    assert res.aic_hat[0] == np.inf and res.diverged[0]
    # if everything diverged there is nothing to select
    from svgpipe.ident.sindy.selection import best_point

    with pytest.raises(AllDivergedError):
        best_point(summ.iloc[[1]])


def test_grid_points_order_and_validation():
    pts = grid_points([1.0, 2.0], [0.1], normalize=(True,), per_equation=True)
    assert pts[["threshold_CL", "threshold_CM"]].to_numpy().tolist() == [[1, 1], [1, 2], [2, 1], [2, 2]]
    with pytest.raises(ValueError):
        grid_points([], [0.1])


def test_recovery_min_aic_picks_the_true_support():
    """Ground truth: a sparse linear SINDYc system; the grid's min-AIC model has exactly its support."""
    features, evals, ids, signs, ks = _dataset(n_cases=12)
    folds = stratified_case_folds(ids, signs, ks, folds=2, eval_fraction=0.13, seed=0)
    out = sindy_grid(features, folds, evals, TERMS, THRESHOLDS, ALPHAS, LinearSim())
    np.testing.assert_array_equal(out.min_aic.support, TRUE != 0)
    np.testing.assert_allclose(out.min_aic.coefficients[TRUE != 0], TRUE[TRUE != 0], rtol=5e-3)
    assert out.min_aic.metadata["refit"].startswith("STLSQ with these hyperparameters refit on all cases")
    assert out.overfit.support.all() and out.overfit.d == TRUE.size
    # the table: every (point, fold), AIC finite here, Delta AIC >= 0 with a zero per fold
    assert len(out.table) == 2 * len(out.grid.points)
    for _, grp in out.table.groupby("fold"):
        assert grp["delta_aic"].min() == 0.0
    best = out.summary.sort_values("mean_aic_hat").iloc[0]
    assert best["mean_aic_hat"] == out.min_aic.metadata["mean_aic_hat"]
    d = out.min_aic.to_dict()
    assert d["equations"]["CL"] == pytest.approx({"x1": -1.5, "u1": 6.0}, rel=5e-3)


def _eq14_dataset(dt=4e-3, ks=(0.05, 0.1, 0.2, 0.4, 0.6, 0.8, 1.0, 2.0)):
    from svgpipe.ident.sindy.library import case_features, library_terms
    from svgpipe.physics.gust import gust_1cos, gust_H_from_k
    from svgpipe.physics.reference import Reference
    from svgpipe.physics.rom import coupled_rom
    from svgpipe.physics.rom_types import CaseForcing
    from svgpipe.physics.structure import PAPER_STRUCTURE

    ref = Reference()
    terms = library_terms()
    from svgpipe.models.gust_file import coefficients_over
    from svgpipe.synth.paper_models import paper_eq14_model

    xi = coefficients_over(paper_eq14_model(), terms)  # the paper's Eq. 14 on the library's terms
    ids, signs, kk, forcing = [], [], [], []
    for sgn in (1, -1):
        for k in ks:
            h_gust = float(gust_H_from_k(k, ref))
            t = np.arange(0.0, 2 * h_gust / ref.u_inf + 0.6, dt)
            ug, ugd = gust_1cos(t, amplitude=sgn * 7.62, H=h_gust, t0=0.0, ref=ref)
            forcing.append(CaseForcing(t, ug, ugd))
            ids.append(f"g{'p' if sgn > 0 else 'm'}{k}")
            signs.append(sgn)
            kk.append(k)
    res = coupled_rom(terms, xi[None], forcing, structure=PAPER_STRUCTURE, ref=ref)
    assert not res.diverged.any()
    features, evals = {}, {}
    for i, cid in enumerate(ids):
        n = forcing[i].t.size
        sig = {k: getattr(res, k)[0, i, :n] for k in ("dCL", "dCM", "h", "theta", "h_dot", "theta_dot",
                                                        "h_ddot", "theta_ddot")}
        sig.update(u_g=forcing[i].u_g, u_g_dot=forcing[i].u_g_dot, dCL_dot=sig["dCL"], dCM_dot=sig["dCM"])
        theta, _ = case_features(forcing[i].t, sig, ref, terms)
        features[cid] = (theta, theta @ xi.T)  # noise-free targets: the model's own derivatives
        evals[cid] = EvalCase(cid, forcing[i].t, np.column_stack([sig["dCL"], sig["dCM"]]), forcing[i])
    return terms, xi, features, evals, ids, signs, kk, PAPER_STRUCTURE, ref


def test_eq14_recovered_through_the_coupled_rom():
    """Ground truth: data generated from the paper's Eq. 14 by the coupled ROM (no noise), 16 gusts as in
    Table 4; the min-AIC model of the grid, scored by the same coupled ROM, has exactly Eq. 14's support."""
    from svgpipe.ident.sindy.simulator import CoupledRomSimulator

    terms, xi, features, evals, ids, signs, ks, structure, ref = _eq14_dataset()
    folds = stratified_case_folds(ids, signs, ks)
    sim = CoupledRomSimulator(tuple(terms), structure, ref)
    out = sindy_grid(features, folds, evals, terms, np.logspace(-4, 1, 11), np.logspace(-8, 0, 5), sim)
    np.testing.assert_array_equal(out.min_aic.support, xi != 0)
    np.testing.assert_allclose(out.min_aic.coefficients[xi != 0], xi[xi != 0], rtol=5e-3)
    assert not out.table["diverged"].all()


def test_coupled_rom_task_survives_pickling():
    """Work items must travel to process pools / dask workers: same scores after a pickle round trip."""
    import pickle

    from svgpipe.ident.sindy.simulator import CoupledRomSimulator

    terms, xi, features, evals, ids, *_, structure, ref = _eq14_dataset(dt=4e-3, ks=(0.4,))
    sim = CoupledRomSimulator(tuple(terms), structure, ref)
    task = ScoreTask(0, 0, np.stack([xi, 1.1 * xi]), np.array([4, 4]), (evals[ids[0]], evals[ids[1]]), sim)
    direct = score_task(task)
    again = score_task(pickle.loads(pickle.dumps(task)))
    np.testing.assert_array_equal(direct.aic_hat, again.aic_hat)
    assert direct.aic_hat[0] < direct.aic_hat[1]  # the true model fits its own data better
