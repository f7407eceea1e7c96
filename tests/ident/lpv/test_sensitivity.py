"""Exact derivatives of the LPV fit (ident.lpv.sensitivity, ident.lpv.problem) against scipy and finite
differences, and the stacked simulation of all cases against physics.lpv.simulate_lpv."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from scipy.optimize._numdiff import approx_derivative

from svgpipe.ident.lpv.param import CompanionParametrisation, ModalParametrisation
from svgpipe.ident.lpv.problem import LpvSupport, OutputErrorProblem, lstsq_tall
from svgpipe.ident.lpv.sensitivity import (
    StackedCases,
    expm_frechet_rows,
    simulate_stacked,
    state_sensitivities,
)
from svgpipe.physics.lpv import simulate_lpv
from svgpipe.synth.svg_truth import (
    SVG_SCHEDULES,
    heave_coupled_svg_truth,
    paper_like_svg_truth,
    svg_angle,
    synthetic_svg_case,
)

# the whole module on one worker (make test uses --dist loadgroup), so that its session fixtures are built once
pytestmark = pytest.mark.xdist_group("ident-lpv_sensitivity")


@pytest.fixture(scope="session")
def cases():
    """Three SVG schedules of the paper-like truth at 4 ms, with a second (heave-like) scheduling column."""
    t = np.arange(0.0, 1.2, 4e-3)
    out = []
    for k, name in enumerate(("fast_step", "mid_45", "step60_slow_retract")):
        _, p, u, y = synthetic_svg_case(paper_like_svg_truth(), t, svg_angle(t, SVG_SCHEDULES[name]))
        out.append((t, np.column_stack([p, 0.03 * np.sin((20 + k) * t)]), u, y))
    return out


def test_frechet_rows_match_scipy_with_and_without_scaling():
    rng = np.random.default_rng(0)
    M = rng.normal(size=(6, 4, 4)) * rng.choice([0.05, 0.7, 3.0], size=(6, 1, 1))
    z = rng.normal(size=(6, 4))
    dE = expm_frechet_rows(M, z, 3)
    for i in range(6):
        for c in range(3):
            D = np.zeros((4, 4))
            D[c] = z[i]
            ref = scipy.linalg.expm_frechet(M[i], D, compute_expm=False)
            assert np.abs(dE[i, c] - ref).max() < 1e-12 * np.abs(ref).max()


def test_stacked_cases_simulate_each_case_from_rest(cases):
    model = heave_coupled_svg_truth().model
    data = StackedCases.from_cases(cases, 2)
    traj = simulate_stacked(data, model.A0, model.Ap, model.B0, model.Bp)
    for sl, (t, P, u, _) in zip(data.case_slices(), cases, strict=True):
        _, x = simulate_lpv(model, t, P, u)
        np.testing.assert_allclose(traj.x[sl], x, rtol=1e-12, atol=1e-14)
    # without scheduled state blocks and on a uniform grid: the exponential of one matrix serves every step
    zero_a, zero_b = np.zeros_like(model.Ap), np.zeros_like(model.Bp)
    fast = simulate_stacked(data, model.A0, zero_a, model.B0, zero_b, generators=False)
    full = simulate_stacked(data, model.A0, zero_a, model.B0, zero_b, generators=True)
    assert fast.Omega is None and full.Omega is not None
    np.testing.assert_allclose(fast.x, full.x, rtol=1e-12, atol=1e-14)


def test_state_sensitivities_are_the_derivatives_of_the_recursion(cases):
    model = heave_coupled_svg_truth().model
    data = StackedCases.from_cases(cases, 2)
    rng = np.random.default_rng(1)
    a0_dirs = rng.normal(size=(2, 2, 2))
    blocks = [(0, "A"), (1, "B"), (1, "A")]
    S = state_sensitivities(data, simulate_stacked(data, model.A0, model.Ap, model.B0, model.Bp),
                            a0_directions=a0_dirs, free_blocks=blocks)
    directions = [(d, np.zeros_like(model.Ap), np.zeros_like(model.Bp)) for d in a0_dirs]
    for i, block in blocks:
        for e in range(4 if block == "A" else 2):
            dA, dB = np.zeros_like(model.Ap), np.zeros_like(model.Bp)
            (dA[i] if block == "A" else dB[i]).flat[e] = 1.0
            directions.append((np.zeros((2, 2)), dA, dB))
    assert S.shape == (len(data.t), 2, len(directions))
    h = 1e-6
    for j, (dA0, dAp, dBp) in enumerate(directions):
        up = simulate_stacked(data, model.A0 + h * dA0, model.Ap + h * dAp, model.B0, model.Bp + h * dBp).x
        dn = simulate_stacked(data, model.A0 - h * dA0, model.Ap - h * dAp, model.B0, model.Bp - h * dBp).x
        fd = (up - dn) / (2 * h)
        assert np.abs(S[:, :, j] - fd).max() < 1e-6 * np.abs(fd).max()


@pytest.mark.parametrize("support", [("ABCD", "AC"), ("BD", ""), ("", "")])
@pytest.mark.parametrize("modal", [False, True])
def test_problem_jacobian_matches_finite_differences(cases, support, modal):
    truth = paper_like_svg_truth()
    param = ModalParametrisation(("real", "real")) if modal else CompanionParametrisation.for_matrix(truth.A0)
    grid = np.column_stack([np.linspace(0.0, 1.5, 7), np.linspace(-0.03, 0.03, 7)])
    prob = OutputErrorProblem(cases, param, LpvSupport(support), grid, 3.0, 10.0)
    a0 = np.log([7.9, 26.4]) if modal else param.params(truth.A0)
    theta = np.concatenate([a0, 0.3 * np.random.default_rng(2).normal(size=prob.n_theta - 2)])
    J = prob.jacobian(theta)
    fd = approx_derivative(prob.residuals, theta, method="3-point")
    assert J.shape == fd.shape == (prob.data.y.size + len(grid), prob.n_theta)
    assert np.abs(J - fd).max() < 1e-6 * np.abs(fd).max()
    assert prob.n_jacobians == 1


def test_lstsq_tall_matches_numpy():
    rng = np.random.default_rng(3)
    M = rng.normal(size=(500, 6)) * [1.0, 1e3, 1e-3, 1.0, 5.0, 1e2]
    b = rng.normal(size=500)
    np.testing.assert_allclose(lstsq_tall(M, b), np.linalg.lstsq(M, b, rcond=None)[0], rtol=1e-9)


def test_support_counts_and_edits():
    s = LpvSupport(("DCBA", "", "A"))
    assert s.blocks == ("ABCD", "", "A") and s.used() == (0, 2)
    assert s.state_blocks() == ((0, "A"), (0, "B"), (2, "A"))
    assert s.n_params(2) == 2 + 2 * 3 + (4 + 2 + 4 + 2) + 4
    assert s.without(0, "B").with_block(1, "C").label(["p", "q", "r"]) == "p:ACD q:C r:A"
    assert LpvSupport(("", "")).label(["p", "q"]) == "LTI"
    with pytest.raises(ValueError, match="subsets"):
        LpvSupport(("AE",))


@pytest.mark.parametrize("support", [("ABCD", "AC"), ("", "")])
def test_problem_reuses_the_last_point_bit_for_bit(cases, support):
    """The output solve, penalty and sensitivities kept for the last point (``OutputErrorProblem``) give the
    Jacobian and sensitivities of a fresh problem bit for bit, whatever was evaluated before."""
    truth = paper_like_svg_truth()
    param = CompanionParametrisation.for_matrix(truth.A0)
    grid = np.column_stack([np.linspace(0.0, 1.5, 7), np.linspace(-0.03, 0.03, 7)])
    rng = np.random.default_rng(5)

    def problem() -> OutputErrorProblem:
        return OutputErrorProblem(cases, param, LpvSupport(support), grid, 12.0, 10.0, offset=True)  # hinge on

    kept = problem()
    theta = np.concatenate([param.params(truth.A0), 0.3 * rng.normal(size=kept.n_theta - 2)])
    other = theta + 0.01 * rng.normal(size=kept.n_theta)
    r = kept.residuals(theta)  # least_squares' order: residuals, then the Jacobian at the same point
    J = kept.jacobian(theta)
    S = kept.sensitivities(theta)
    fresh = problem()
    np.testing.assert_array_equal(J, fresh.jacobian(theta))
    np.testing.assert_array_equal(S, problem().sensitivities(theta))
    np.testing.assert_array_equal(r, problem().residuals(theta))
    assert np.any(kept.penalty(theta) > 0)  # the penalty rows are exercised
    kept.residuals(other)  # another point in between: the kept values follow it
    np.testing.assert_array_equal(kept.jacobian(other), problem().jacobian(other))
    np.testing.assert_array_equal(kept.sensitivities(other), problem().sensitivities(other))
    np.testing.assert_array_equal(kept.residuals(theta), r)
    np.testing.assert_array_equal(kept.penalty(theta), problem().penalty(theta))
    moved = kept.reparametrised(CompanionParametrisation.for_matrix(truth.A0 * 1.1))  # nothing kept across
    np.testing.assert_array_equal(moved.residuals(theta), moved.reparametrised(moved.param).residuals(theta))


def _frechet_rows_per_direction(M, z, n_rows):
    """The Frechet rows with the squarings' dE_c E one product per direction c (the layout before issue 32's
    regrouping), as the reference of the regrouped kernel's bits."""
    from svgpipe.physics.lpv import expm_plan

    K, N = M.shape[0], M.shape[-1]
    squarings, order = expm_plan(float(np.abs(M).sum(axis=-2).max()))
    X, zs = M / 2.0**squarings, z / 2.0**squarings
    Y = np.zeros((K, N, n_rows + 1, N))
    Y[:, :, 0] = np.eye(N) + X / order
    Y[:, np.arange(n_rows), np.arange(n_rows) + 1, :] = zs[:, None, :] / order
    for k in range(order - 1, 0, -1):
        zE = np.einsum("ka,kab->kb", zs, Y[:, :, 0])
        Y = (X @ Y.reshape(K, N, -1)).reshape(K, N, n_rows + 1, N)
        for c in range(n_rows):
            Y[:, c, c + 1, :] += zE
        Y *= 1.0 / k
        Y[:, :, 0] += np.eye(N)
    for _ in range(squarings):
        E = Y[:, :, 0].copy()
        right = Y[:, :, 1:].swapaxes(1, 2) @ E[:, None]
        Y = (E @ Y.reshape(K, N, -1)).reshape(K, N, n_rows + 1, N)
        Y[:, :, 1:] += right.swapaxes(1, 2)
    return Y[:, :, 1:].swapaxes(1, 2)


@pytest.mark.parametrize("n_rows", [1, 2, 3, 4])
def test_frechet_rows_are_bit_identical_to_one_product_per_direction(n_rows):
    """The regrouped products (one per sample, not per direction) give the same floating-point numbers: the model
    files must not change (BLAS sums each entry over the inner index in the same order)."""
    rng = np.random.default_rng(n_rows)
    for scale in (0.01, 0.3, 4.0):  # no squaring, a few, many
        M = rng.normal(size=(40, 4, 4)) * scale
        z = rng.normal(size=(40, 4))
        assert np.array_equal(expm_frechet_rows(M, z, n_rows), _frechet_rows_per_direction(M, z, n_rows))


def test_state_sensitivities_are_bit_identical_to_one_product_per_direction(cases):
    """The sensitivities' adjoint products T1*(W), T2*(W), regrouped per sample, against the same formula with a
    product per (sample, direction) written out here: equal to the last bit."""
    data = StackedCases.from_cases(cases, 2)
    n = 3
    rng = np.random.default_rng(3)
    A0 = np.diag([-20.0, -35.0, -60.0]) + 2.0 * rng.normal(size=(n, n))
    Ap, B0, Bp = 5.0 * rng.normal(size=(2, n, n)), rng.normal(size=(n, 1)), rng.normal(size=(2, n, 1))
    traj = simulate_stacked(data, A0, Ap, B0, Bp, generators=True)
    directions = rng.normal(size=(n, n, n))
    blocks = ((0, "A"), (0, "B"), (1, "A"))
    S = state_sensitivities(data, traj, a0_directions=directions, free_blocks=blocks)
    z = np.concatenate([traj.x[:-1], np.ones((len(traj.h), 1))], axis=1)
    W = _frechet_rows_per_direction(np.swapaxes(traj.Omega, -1, -2), z, n)
    hh = traj.h[:, None, None, None]
    c2 = (np.sqrt(3.0) / 12.0) * hh**2
    M1t, M2t = np.swapaxes(traj.M1, -1, -2)[:, None], np.swapaxes(traj.M2, -1, -2)[:, None]
    V1 = 0.5 * hh * W + c2 * (M2t @ W - W @ M2t)
    V2 = 0.5 * hh * W + c2 * (W @ M1t - M1t @ W)
    gauss = (0.5 - np.sqrt(3.0) / 6.0, 0.5 + np.sqrt(3.0) / 6.0)
    P1, P2 = (data.P[:-1] + c * (data.P[1:] - data.P[:-1]) for c in gauss)
    u1, u2 = (data.u[:-1, 0] + c * (data.u[1:, 0] - data.u[:-1, 0]) for c in gauss)
    cols = [np.einsum("jab,kcab->kcj", directions, V1[:, :, :n, :n] + V2[:, :, :n, :n])]
    for i, block in blocks:
        if block == "A":
            F = P1[:, i, None, None, None] * V1[:, :, :n, :n] + P2[:, i, None, None, None] * V2[:, :, :n, :n]
            cols.append(F.reshape(len(traj.h), n, n * n))
        else:
            cols.append((P1[:, i] * u1)[:, None, None] * V1[:, :, :n, n]
                        + (P2[:, i] * u2)[:, None, None] * V2[:, :, :n, n])
    forcing = np.concatenate(cols, axis=2)
    forcing[data.resets] = 0.0
    x = np.zeros((len(traj.h) + 1, n, forcing.shape[-1]))
    for k in range(len(traj.h)):  # the plain recursion: the scan's blocks change the sums, so compare closely
        x[k + 1] = traj.Phi[k] @ x[k] + forcing[k]
    assert np.abs(S - x).max() <= 1e-12 * np.abs(x).max()
    from svgpipe.physics.lpv import affine_recurrence

    assert np.array_equal(S, affine_recurrence(traj.Phi, forcing, np.zeros((n, forcing.shape[-1]))))
