"""The STLSQ grid with one ridge alpha per equation (svgpipe.ident.sindy.grid, ``per_equation_alpha``): every point
is pysindy's STLSQ per equation, and the grid holds an equivalent of every point of the full product
(normalize, alpha_CL, alpha_CM, threshold_CL, threshold_CM), the one the tie-break prefers."""

from __future__ import annotations

import itertools
import warnings

import numpy as np
import pysindy as ps
import pytest
from threadpoolctl import threadpool_limits

from svgpipe.ident.sindy.grid import (
    POINT_KEYS,
    case_lsq,
    equation_alphas,
    fold_lsq,
    setting_classes,
    stlsq_grid,
)
from svgpipe.ident.sindy.stlsq import stlsq_batch

TERMS = ("x1", "x2", "x3", "x4", "x5", "x6", "x7")
THRESHOLDS = np.logspace(-3, 0, 7)
ALPHAS = np.array([0.0, 1e-4, 1e-2, 1.0, 30.0])


def _cases(n_cases: int = 4, n: int = 300, seed: int = 2) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Two sparse equations on correlated columns of scales over 3 decades, noisy: the ridge moves the supports
    (a nearly collinear pair x6 ~ x7 that a large alpha shares out), differently per equation."""
    rng = np.random.default_rng(seed)
    scales = np.array([1.0, 10.0, 0.1, 3.0, 0.3, 1.0, 1.0])
    xi = np.array([[0.8, 0.0, 5.0, 0.0, -0.4, 0.0, 0.0],
                   [0.0, 0.02, 0.0, 0.3, 0.0, 1.0, -0.9]])
    out = {}
    for c in range(n_cases):
        base = rng.standard_normal((n, 7))
        base[:, 6] = base[:, 5] + 0.05 * base[:, 6]
        base[:, 3] += 0.6 * base[:, 1]
        x = base * scales
        y = x @ xi.T + 0.05 * rng.standard_normal((n, 2))
        out[f"c{c}"] = (x, y)
    return out


def _pysindy(x: np.ndarray, y: np.ndarray, threshold: float, alpha: float, normalize: bool) -> np.ndarray:
    opt = ps.STLSQ(threshold=threshold, alpha=alpha, normalize_columns=normalize, unbias=True)
    with warnings.catch_warnings(), threadpool_limits(1):
        warnings.simplefilter("ignore")
        opt.fit(x, y[:, None])
    return opt.coef_[0]


def _grid(cases, per_equation_alpha: bool = True):
    data = case_lsq(cases)
    ids = sorted(cases)
    folds = [fold_lsq(data, ids[:3]), fold_lsq(data, ids[1:])]
    refit = fold_lsq(data, ids)
    grid = stlsq_grid(folds, TERMS, THRESHOLDS, ALPHAS, per_equation_alpha=per_equation_alpha, refit=refit)
    return grid, ids, refit


def test_every_point_each_equation_is_pysindy_stlsq_with_its_own_threshold_and_alpha():
    cases = _cases()
    grid, ids, _ = _grid(cases)
    pts = grid.points
    off = pts[pts["alpha_CL"] != pts["alpha_CM"]]
    assert len(off) > 50  # the alphas do move the supports here: the grid has points with two alphas
    rows = off.sample(40, random_state=0)
    for f, train in enumerate([ids[:3], ids[1:]]):
        x = np.vstack([cases[c][0] for c in train])
        y = np.vstack([cases[c][1] for c in train])
        for k, row in rows.iterrows():
            model = grid.models[f][grid.model_index[f, k]]
            for e, eq in enumerate(("CL", "CM")):
                ref = _pysindy(x, y[:, e], row[f"threshold_{eq}"], row[f"alpha_{eq}"], bool(row["normalize"]))
                np.testing.assert_array_equal(model.support[e], ref != 0)
                np.testing.assert_allclose(model.coefficients[e], ref, rtol=1e-8, atol=1e-12)


def test_the_shared_alpha_grid_is_the_first_part_with_the_same_models():
    cases = _cases()
    full, *_ = _grid(cases)
    shared, *_ = _grid(cases, per_equation_alpha=False)
    n = len(shared.points)
    assert len(full.points) > n
    np.testing.assert_array_equal(full.points.iloc[:n].to_numpy(), shared.points.to_numpy())
    assert (shared.points["alpha_CL"] == shared.points["alpha_CM"]).all()
    for f in range(2):
        for k in range(n):
            a, b = full.models[f][full.model_index[f, k]], shared.models[f][shared.model_index[f, k]]
            np.testing.assert_array_equal(a.support, b.support)
            np.testing.assert_array_equal(a.coefficients, b.coefficients)


def test_every_point_of_the_full_product_has_an_equivalent_the_tie_break_prefers():
    """Brute force over the full product of the two equations' (normalize, threshold, alpha) settings: each point
    has a grid point with the same support in every fold and in the refit on all cases (so the same models, the
    same scores and the same refit), with tie-break keys (threshold_CL, threshold_CM, alpha_CL, alpha_CM) at least
    as large, so a selection over the grid equals one over the full product."""
    cases = _cases()
    grid, _, refit = _grid(cases)
    data = case_lsq(cases)
    ids = sorted(cases)
    folds = [fold_lsq(data, ids[:3]), fold_lsq(data, ids[1:]), refit]
    tt, aa = np.repeat(THRESHOLDS, ALPHAS.size), np.tile(ALPHAS, THRESHOLDS.size)
    settings = [(t, a) for t, a in zip(tt, aa, strict=True)]
    have: dict[tuple, list[tuple]] = {}
    sup = {}
    for norm in (False, True):
        s = [stlsq_batch(*d.gram, tt, aa, normalize_columns=norm, lsq=d).support for d in folds]
        sup[norm] = s
    for _, row in grid.points.iterrows():
        norm = bool(row["normalize"])
        k1 = settings.index((row["threshold_CL"], row["alpha_CL"]))
        k2 = settings.index((row["threshold_CM"], row["alpha_CM"]))
        key = (norm, *(s[k1, 0].tobytes() + s[k2, 1].tobytes() for s in sup[norm]))
        have.setdefault(key, []).append((row["threshold_CL"], row["threshold_CM"], row["alpha_CL"], row["alpha_CM"]))
    n_product = 0
    for norm in (False, True):
        for k1, k2 in itertools.product(range(len(settings)), repeat=2):
            key = (norm, *(s[k1, 0].tobytes() + s[k2, 1].tobytes() for s in sup[norm]))
            assert key in have, (norm, settings[k1], settings[k2])
            mine = (settings[k1][0], settings[k2][0], settings[k1][1], settings[k2][1])
            assert max(have[key]) >= mine
            n_product += 1
    assert n_product > 3 * len(grid.points)  # the grid is much smaller than the product it stands for


def test_setting_classes_pick_the_largest_threshold_then_alpha():
    thr, al = np.array([0.1, 1.0]), np.array([1e-3, 1e-1])
    # settings threshold-major: (0.1, 1e-3), (0.1, 1e-1), (1.0, 1e-3), (1.0, 1e-1)
    assert setting_classes(["a", "a", "a", "b"], thr, al) == [2, 3]
    assert setting_classes(["a", "b", "b", "a"], thr, al) == [3, 2]  # threshold before alpha
    assert setting_classes(["a"] * 4, thr, al) == [3]


def test_equation_alphas_read_new_and_old_hyperparameters():
    assert equation_alphas({"alpha_CL": 1e-5, "alpha_CM": 1e-4}) == (1e-5, 1e-4)
    assert equation_alphas({"alpha": 3e-5}) == (3e-5, 3e-5)  # a model file written before the per-equation alpha


def test_per_equation_alpha_needs_per_equation_thresholds():
    cases = _cases(n_cases=2)
    data = case_lsq(cases)
    with pytest.raises(ValueError, match="per_equation"):
        stlsq_grid([fold_lsq(data, sorted(cases))], TERMS, THRESHOLDS, ALPHAS, per_equation=False,
                   per_equation_alpha=True)


def test_point_keys_are_the_points_columns():
    grid, *_ = _grid(_cases())
    assert tuple(grid.points.columns) == POINT_KEYS
