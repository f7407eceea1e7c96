"""``group_importance`` against its formula typed in independently (issue 33), on every kind of group at once.

The docstring's statistic for a group G of the parameters phi = [theta, output coefficients]:
``phi_G^T [(J^T J)^-1]_GG^-1 phi_G / ((cost + floor) |G|)``, J the Jacobian of the weighted output residuals
``r(phi) = w * (regressors(x(theta)) @ coef^T - y)`` with respect to all of phi (no variable projection). Here J
is built by central finite differences of the simulation (state columns) and from the regressors (output
columns), the groups' columns are typed in from the layouts the problem documents (theta: A0/B0, then each free
A_i (n^2) and B_i (n) in support order; coefficients output-major, each output's regressors
[x, p_i x (free C_i), u, p_i u (free D_i), 1]), and the Wald statistic is computed in its other form, the squared
part of J_G phi_G that the other columns cannot explain (Schur complement: the first-order refit cost increase).

The support mixes every block, two states (an A group has n^2 = 4 parameters, a B group n = 2), two outputs, a
signal that does not enter between two that do and one signal without a C block, so that every column offset
and every block filter of ``group_importance`` / ``_group_columns`` is exercised. The point is not a fitted
one: the statistic is a formula of (theta, data), defined anywhere, and a mutant must move it there too.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from svgpipe.ident.lpv.criteria import group_importance
from svgpipe.ident.lpv.param import CompanionParametrisation
from svgpipe.ident.lpv.problem import LpvSupport, OutputErrorProblem

SUPPORT = ("ABCD", "", "ABD")  # signal 1 does not enter; signal 2 has no C block
N_STATES = 2


def _problem(seed: int = 1) -> tuple[OutputErrorProblem, np.ndarray]:
    rng = np.random.default_rng(seed)
    t = np.arange(0, 0.3, 2e-3)
    raw = []
    for k in range(3):
        u = np.sin(2 * np.pi * (3 + k) * t) + 0.5 * rng.normal(size=t.size)
        P = np.column_stack([0.5 + 0.5 * np.sin(2 * np.pi * (1 + k) * t), rng.uniform(size=t.size),
                             0.5 + 0.5 * np.cos(2 * np.pi * 2 * t + k)])
        raw.append((t, P, u))
    support = LpvSupport(SUPPORT)
    param = CompanionParametrisation(N_STATES, 20.0)
    probe = OutputErrorProblem([(t, P, u, np.ones((t.size, 2))) for t, P, u in raw], param, support,
                               np.zeros((1, 3)), 0.0, 0.0, offset=True)
    theta = np.concatenate([[0.5, 1.5], 0.3 * rng.normal(size=probe.n_theta - N_STATES)])  # poles -10, -20 at p=0
    # outputs: the model's own regressors at theta with known coefficients, plus noise (every group matters)
    x = probe.simulate(theta).x
    Phi = probe.regressors(x)
    coef = rng.normal(size=(2, Phi.shape[1]))
    y_all = Phi @ coef.T
    cases, start = [], 0
    for t, P, u in raw:
        y = y_all[start : start + t.size]
        cases.append((t, P, u, y + 0.05 * np.std(y, axis=0) * rng.normal(size=y.shape)))
        start += t.size
    return OutputErrorProblem(cases, param, support, np.zeros((1, 3)), 0.0, 0.0, offset=True), theta


def _typed_in_columns(prob: OutputErrorProblem) -> dict[tuple[int, str], list[int]]:
    """Column indices of each (signal, block) group in phi = [theta, coef.ravel()], typed in from the layouts."""
    n, cols, k = N_STATES, {}, N_STATES
    used = [i for i, s in enumerate(SUPPORT) if s]
    for i in used:
        for block in "AB":
            if block in SUPPORT[i]:
                size = n * n if block == "A" else n
                cols[(i, block)] = list(range(k, k + size))
                k += size
    n_theta = k
    reg, pos = {}, n  # regressor columns of one output: x first
    for i in used:
        if "C" in SUPPORT[i]:
            reg[(i, "C")] = list(range(pos, pos + n))
            pos += n
    pos += 1  # u
    for i in used:
        if "D" in SUPPORT[i]:
            reg[(i, "D")] = [pos]
            pos += 1
    q = pos + 1  # the offset column
    for g, local in reg.items():
        cols[g] = [n_theta + o * q + c for o in range(2) for c in local]
    return cols


def _residual(prob: OutputErrorProblem, theta: np.ndarray, coef: np.ndarray) -> np.ndarray:
    x = prob.simulate(theta).x
    return ((prob.regressors(x) @ coef.T - prob.data.y) * prob.weights).ravel()  # sample-major, then output


def _typed_in_importance(prob: OutputErrorProblem, theta: np.ndarray, floor: float) -> dict:
    x = prob.simulate(theta).x
    Phi = prob.regressors(x)
    coef = np.array([np.linalg.lstsq(prob.weights[:, o, None] * Phi, prob.weights[:, o] * prob.data.y[:, o],
                                     rcond=None)[0] for o in range(2)])
    n_theta, q = len(theta), Phi.shape[1]
    columns = []
    for j in range(n_theta):  # state columns: central differences of the simulation
        h = 1e-6 * max(1.0, abs(theta[j]))
        tp, tm = theta.copy(), theta.copy()
        tp[j] += h
        tm[j] -= h
        columns.append((_residual(prob, tp, coef) - _residual(prob, tm, coef)) / (2 * h))
    for o in range(2):  # output columns: d r_o / d coef_oc = w_o Phi_c, zero on the other output's rows
        for c in range(q):
            col = np.zeros((len(Phi), 2))
            col[:, o] = prob.weights[:, o] * Phi[:, c]
            columns.append(col.ravel())
    J = np.column_stack(columns)
    phi = np.concatenate([theta, coef.ravel()])
    cost = float(np.sum(_residual(prob, theta, coef) ** 2))
    out = {}
    for g, cols in _typed_in_columns(prob).items():
        rest = [j for j in range(J.shape[1]) if j not in cols]
        v = J[:, cols] @ phi[cols]
        left = v - J[:, rest] @ np.linalg.lstsq(J[:, rest], v, rcond=None)[0]
        out[g] = float(left @ left) / ((cost + floor) * len(cols))
    return out


@pytest.fixture(scope="module")
def problem():
    return _problem()


@pytest.mark.parametrize("floor", [0.0, 3e-3])
def test_every_group_is_the_typed_in_wald_statistic(problem, floor):
    prob, theta = problem
    got = group_importance(SimpleNamespace(problem=prob, theta=theta), floor)
    want = _typed_in_importance(prob, theta, floor)
    assert set(got) == {(0, "A"), (0, "B"), (0, "C"), (0, "D"), (2, "A"), (2, "B"), (2, "D")} == set(want)
    for g in want:
        assert got[g] == pytest.approx(want[g], rel=1e-5), g
    assert min(want.values()) > 0


def test_the_floor_defaults_to_zero(problem):
    prob, theta = problem
    fit = SimpleNamespace(problem=prob, theta=theta)
    assert group_importance(fit) == pytest.approx(group_importance(fit, 0.0), rel=1e-12)


def test_the_floor_divides_every_group_alike(problem):
    """importance(floor) * (cost + floor) does not depend on the floor (metamorphic)."""
    prob, theta = problem
    fit = SimpleNamespace(problem=prob, theta=theta)
    cost = float(np.sum(prob.residuals(theta)[: prob.data.y.size] ** 2))
    a, b = group_importance(fit, 0.0), group_importance(fit, 0.7)
    for g in a:
        assert a[g] * cost == pytest.approx(b[g] * (cost + 0.7), rel=1e-9)
