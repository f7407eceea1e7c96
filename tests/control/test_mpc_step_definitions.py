"""One MPC period against control/mpc.py's docstrings, typed in here (issue 33; mutmut on control/mpc.py):
the gust on the prediction grid and its central differences (``_gust_grid``), what the estimator is given (u_g
in m/s and u_g' in m/s^2 at the leading edge now), the iteration and failure counters over the SQP iterations, a
QP that does not solve (counted, the previous plan kept, never an exception), the limits of the QP's plan (the
knots' box and rate bounds, row 0 from theta_0: ``first_bounds``), the timers, and a controller that writes
nothing to the terminal of the solver that calls it."""

from __future__ import annotations

import re
import time

import numpy as np
import pytest

from svgpipe.control.mpc import MpcController
from svgpipe.control.svg import SvgSubsystem
from svgpipe.models.controller_file import ControllerSettings, Limits, SolverSettings
from svgpipe.synth.truth import SVG_SCHEDULING_FILTER, resolve_truth

TRUTH = resolve_truth("paper-eq14")
GM, REF = TRUTH.gust_model, TRUTH.reference
SVG = SvgSubsystem(TRUTH.lpv, SVG_SCHEDULING_FILTER, REF)
ZERO = {"h": 0.0, "theta": 0.0, "h_dot": 0.0, "theta_dot": 0.0, "dCL": 0.0, "dCM": 0.0}


def grid_gust(preview: np.ndarray, before_now: float, M: int, N: int, dt: float, u_inf: float) -> np.ndarray:
    """``_gust_grid``'s docstring: [u_g, u_g'] / u_inf at grid samples i = j M (j = 0..N); u_g' by central
    differences, one-sided at the preview's end, with the sample before now at i = 0; past the end u_g held,
    u_g' = 0."""
    n = len(preview)
    out = np.zeros((N + 1, 2))
    for j in range(N + 1):
        i = j * M
        if i >= n:
            out[j] = preview[-1], 0.0
            continue
        before = before_now if i == 0 else preview[i - 1]
        after_i = min(i + 1, n - 1)
        out[j] = preview[i], (preview[after_i] - before) / ((after_i - i + 1) * dt)
    return out / u_inf


@pytest.mark.parametrize(("step", "distance"), [(0.01, 30.0), (0.004, 3.0), (0.002, 0.5)])
def test_the_gust_on_the_grid_is_its_central_differences(step, distance):
    """A random preview, shorter or longer than the grid: after construction (and reset) the sample before now
    is 0; after a step it is that step's preview[0]."""
    s = ControllerSettings(horizon=0.1, prediction_step=step, preview_distance=distance)
    ctrl = MpcController(GM, SVG, s)
    rng = np.random.default_rng(3)
    p = rng.normal(0.0, 2.0, ctrl.preview_steps)
    want = grid_gust(p, 0.0, ctrl.M, ctrl.N, ctrl.dt, REF.u_inf)
    np.testing.assert_allclose(ctrl._gust_grid(p), want, rtol=1e-12, atol=1e-15)
    ctrl.step(ZERO, p)
    q = rng.normal(0.0, 2.0, ctrl.preview_steps)
    want = grid_gust(q, p[0], ctrl.M, ctrl.N, ctrl.dt, REF.u_inf)
    np.testing.assert_allclose(ctrl._gust_grid(q), want, rtol=1e-12, atol=1e-15)
    ctrl.reset()
    np.testing.assert_allclose(ctrl._gust_grid(q), grid_gust(q, 0.0, ctrl.M, ctrl.N, ctrl.dt, REF.u_inf),
                               rtol=1e-12, atol=1e-15)


def test_a_linear_gust_has_its_slope_at_every_grid_point_inside_the_preview():
    """u_g = a + b t sampled at t = -dt, 0, dt, ...: u_g' = b wherever the preview reaches (central and one-sided
    differences are exact on a line)."""
    ctrl = MpcController(GM, SVG, ControllerSettings(horizon=0.1, preview_distance=20.0))
    t = np.arange(-1, ctrl.preview_steps) * ctrl.dt
    u = 1.5 + 40.0 * t
    ctrl.step(ZERO, u[:-1])  # leaves the sample before now = u(-dt)
    g = ctrl._gust_grid(u[1:])
    inside = np.arange(ctrl.N + 1) * ctrl.M < ctrl.preview_steps
    np.testing.assert_allclose(g[inside, 1] * REF.u_inf, 40.0, rtol=1e-9)
    np.testing.assert_allclose(g[inside, 0] * REF.u_inf, u[1:][np.arange(ctrl.N + 1)[inside] * ctrl.M], rtol=1e-12)
    assert np.all(g[~inside, 1] == 0.0) and np.all(g[~inside, 0] * REF.u_inf == pytest.approx(u[-1], rel=1e-12))


def test_the_estimator_gets_the_gust_now_in_metres_per_second_and_its_rate_in_metres_per_second_squared():
    ctrl = MpcController(GM, SVG, ControllerSettings(horizon=0.1, preview_distance=5.0))
    seen = []
    update = ctrl.estimator.update

    def spy(y, u_g, svg, u_g_dot=0.0):
        seen.append((u_g, u_g_dot))
        return update(y, u_g, svg, u_g_dot)

    ctrl.estimator.update = spy
    p1 = np.linspace(2.0, 3.0, ctrl.preview_steps)
    p2 = np.linspace(2.5, 0.5, ctrl.preview_steps)
    ctrl.step(ZERO, p1)
    ctrl.step(ZERO, p2)
    dt = ctrl.dt
    assert seen[0] == pytest.approx((2.0, (p1[1] - 0.0) / (2 * dt)), rel=1e-12)
    assert seen[1] == pytest.approx((2.5, (p2[1] - p1[0]) / (2 * dt)), rel=1e-12)


@pytest.mark.parametrize(("oks", "failures"), [((True, True), 0), ((False, True), 1), ((True, False), 1),
                                                ((False, False), 1)])
def test_a_step_fails_when_any_of_its_sqp_iterations_fails_and_counts_all_their_iterations(oks, failures):
    """``step``: iterations = the sum over the SQP iterations; a step is one failure when any QP failed."""
    ctrl = MpcController(GM, SVG, ControllerSettings(horizon=0.1, preview_distance=5.0, sqp_iterations=2))
    calls = iter(zip((5, 7), oks, strict=True))

    def fake_qp(z0, w0, x0, nominal):
        it, ok = next(calls)
        return nominal, it, ok

    ctrl._qp = fake_qp
    ctrl.step(ZERO, np.full(ctrl.preview_steps, 2.0))
    assert ctrl.stats.iterations == [12]
    assert ctrl.stats.failures == failures


@pytest.mark.parametrize("direct", [True, False])
def test_a_qp_that_does_not_solve_is_counted_and_the_previous_plan_kept(direct):
    """One OSQP iteration cannot reach 1e-12: every step is a failure, the plan stays the previous one moved on
    (all zero from the start), and the command is flush; on both paths (the solver object's calls, and the
    public OSQP methods where it lacks them), neither raising."""
    s = ControllerSettings(horizon=0.1, preview_distance=5.0,
                           solver=SolverSettings(eps_abs=1e-12, eps_rel=1e-12, max_iter=1))
    ctrl = MpcController(GM, SVG, s)
    if not direct:
        ctrl._direct = None
    gust = np.full(ctrl.preview_steps, 5.0)
    cmds = [ctrl.step(dict(ZERO, dCL=0.05), gust) for _ in range(4)]
    assert ctrl.stats.failures == 4
    assert cmds == [0.0] * 4 and np.all(ctrl.plan == 0.0)
    assert all(i >= 1 for i in ctrl.stats.iterations)


def test_the_same_controller_on_both_solver_paths_commands_the_same():
    s = ControllerSettings(horizon=0.1, preview_distance=5.0)
    a, b = MpcController(GM, SVG, s), MpcController(GM, SVG, s)
    b._direct = None
    gust = np.concatenate([np.linspace(0.0, 6.0, 40), np.full(200, 6.0)])
    for n in range(8):
        y = dict(ZERO, dCL=0.02 * n)
        assert a.step(y, gust[n:]) == pytest.approx(b.step(y, gust[n:]), abs=1e-9)
    assert a.stats.failures == b.stats.failures == 0 and max(a.plan) > 0.0


def test_the_plan_keeps_the_knots_limits_from_the_angle_now():
    """CondensedQp: 0 <= v_k <= theta_max and |v_k - v_(k-1)| <= rate_max B h with v_0 = theta_0 (row 0's
    bounds moved to theta_0 by ``first_bounds`` every step). A strong gust deploys the SVG; the gust then turns
    down so the controller wants it flush faster than the rate limit allows: each plan's first knot stays within
    one knot's travel of the angle now, and the QP's solutions needed no projection beyond OSQP's tolerance."""
    limits = Limits(theta_max_deg=30.0, rate_max_deg_per_s=150.0)
    s = ControllerSettings(horizon=0.1, preview_distance=10.0, limits=limits, knot_steps=1)
    ctrl = MpcController(GM, SVG, s)
    n = 400
    t = np.arange(n + ctrl.preview_steps) * ctrl.dt
    gust = np.where(t < 0.15, 8.0, -8.0)
    rate_knot = ctrl.cqp.rate_knot
    tol = 2e-3 * rate_knot
    for k in range(n):
        ctrl.step(ZERO, gust[k:k + ctrl.preview_steps])
        knots = ctrl.plan[:: ctrl.B]
        assert np.all(knots >= -tol) and np.all(knots <= limits.theta_max + tol)
        assert np.all(np.abs(np.diff(knots)) <= rate_knot + tol), k
    assert ctrl.stats.raw_violation <= tol
    assert ctrl.stats.failures == 0


def test_the_timers_measure_the_step_itself():
    ctrl = MpcController(GM, SVG, ControllerSettings(horizon=0.1, preview_distance=5.0))
    wall0, cpu0 = time.perf_counter(), time.thread_time()
    for _ in range(3):
        ctrl.step(ZERO, np.full(ctrl.preview_steps, 1.0))
    wall, cpu = time.perf_counter() - wall0, time.thread_time() - cpu0
    assert all(0.0 < t <= wall for t in ctrl.stats.step_times)
    assert sum(ctrl.stats.step_times) <= wall
    assert all(0.0 <= t <= cpu + 1e-3 for t in ctrl.stats.cpu_times)


@pytest.mark.parametrize("direct", [True, False])
def test_a_controller_writes_nothing_to_the_terminal(capfd, direct):
    """Called from inside a CFD solver's loop: no OSQP banner, no per-solve output -- through a whole 1-cos gust,
    whose middle has QPs with no active limit (where OSQP's polishing, were it on, prints that it is not
    needed), on both solver paths."""
    ctrl = MpcController(GM, SVG, ControllerSettings(horizon=0.1, preview_distance=10.0))
    if not direct:
        ctrl._direct = None
    t = np.arange(300 + ctrl.preview_steps) * ctrl.dt
    gust = 4.0 * (1.0 - np.cos(2.0 * np.pi * np.clip(t - 0.05, 0.0, 0.1) / 0.1))
    cmds = [ctrl.step(ZERO, gust[k:k + ctrl.preview_steps]) for k in range(300)]
    out, err = capfd.readouterr()
    assert out == "" and err == ""
    assert max(cmds) > 0.1  # the SVG deployed: the QPs had work to do


def test_the_messages_are_exactly_the_documented_ones():
    ctrl = MpcController(GM, SVG, ControllerSettings(horizon=0.05, preview_distance=1.0))
    with pytest.raises(RuntimeError, match=r"^predicted_outputs needs a step first$"):
        ctrl.predicted_outputs()
    with pytest.raises(ValueError, match="^" + re.escape("preview must be a 1-D array of at least 1 gust sample, "
                                                         "got shape (0,)") + "$"):
        ctrl.step(ZERO, np.zeros(0))
