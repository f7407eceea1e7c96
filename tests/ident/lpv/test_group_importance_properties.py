"""``group_importance`` (the Wald statistic that drives the LPV backward search) is what its docstring says
(issue 33): the relative cost increase per parameter when the group is set to zero and every other parameter is
re-optimised -- checked against that refit itself, on data from a known LPV truth whose output depends on the
first scheduling signal only (D block) plus noise 1e-3."""

from __future__ import annotations

import numpy as np
import pytest

from svgpipe.ident.lpv.criteria import group_importance
from svgpipe.ident.lpv.select import fit_with_support
from svgpipe.physics.lpv import MultiLpvModel, simulate_lpv

NAMES = ("a", "b")


@pytest.fixture(scope="module")
def cases():
    rng = np.random.default_rng(0)
    truth = MultiLpvModel([[-30.0]], np.zeros((2, 1, 1)), [[30.0]], np.zeros((2, 1, 1)), [[1.0], [0.3]],
                          np.zeros((2, 2, 1)), [[0.0], [0.0]], np.array([[[0.5], [-0.2]], [[0.0], [0.0]]]))
    out = []
    for k in range(3):
        t = np.arange(0, 0.4, 2e-3)
        u = np.sin(2 * np.pi * (3 + k) * t) + 0.5 * np.sin(2 * np.pi * 11 * t + k)
        P = np.column_stack([0.5 + 0.5 * np.sin(2 * np.pi * (1 + k) * t), 0.5 + 0.5 * np.cos(2 * np.pi * 2 * t + k)])
        y, _ = simulate_lpv(truth, t, P, u)
        out.append((t, P, u, y + 1e-3 * rng.normal(size=y.shape)))
    return out


@pytest.mark.parametrize("floor", [0.0, 1e-4])
def test_importance_is_the_refit_cost_increase_per_parameter(cases, floor):
    fit = fit_with_support(cases, NAMES, 1, ("D", "D"))
    imp = group_importance(fit, floor)
    assert set(imp) == {(0, "D"), (1, "D")}
    for i in (0, 1):
        blocks = ["D", "D"]
        blocks[i] = ""
        without = fit_with_support(cases, NAMES, 1, tuple(blocks))
        size = 2  # a D group: one coefficient per output
        assert imp[(i, "D")] == pytest.approx((without.cost - fit.cost) / ((fit.cost + floor) * size), rel=0.02)
    assert imp[(0, "D")] > 1e4 * imp[(1, "D")]  # the truth's group matters, the other does not
