"""The controller objects: the API the issue fixes, the QP built once and updated in place, the limits always
kept, the estimator reproducing the plant's own state, the baselines, the optimum and the metrics."""

from __future__ import annotations

import numpy as np
import pytest

from svgpipe.control.baselines import OnOffController, OpenLoopController, ScheduleController
from svgpipe.control.closed_loop import GustSpec, simulate_closed_loop
from svgpipe.control.estimation import FilterEstimator
from svgpipe.control.kalman import KalmanEstimator
from svgpipe.control.metrics import closed_loop_metrics, constraint_violations, run_cost
from svgpipe.control.mpc import MpcController, preview_steps
from svgpipe.control.optimal import offline_optimum
from svgpipe.control.plant import CoupledPlant
from svgpipe.control.svg import SvgStepper, SvgSubsystem
from svgpipe.models.controller_file import ControllerSettings, Limits
from svgpipe.synth.truth import SVG_SCHEDULING_FILTER, resolve_truth

TRUTH = resolve_truth("paper-eq14")
GM, REF = TRUTH.gust_model, TRUTH.reference
SVG = SvgSubsystem(TRUTH.lpv, SVG_SCHEDULING_FILTER, REF)
S = ControllerSettings()
ZERO = {"h": 0.0, "theta": 0.0, "h_dot": 0.0, "theta_dot": 0.0, "dCL": 0.0, "dCM": 0.0}


def test_the_controller_api_of_the_issue():
    ctrl = MpcController(GM, SVG, S)
    assert ctrl.dt == 1e-3
    assert ctrl.preview_steps == preview_steps(30.0, 70.0, 1e-3) == 430  # t .. t + 429 dt: 30 m at 70 m/s
    ctrl.reset()
    gust = np.full(ctrl.preview_steps, 5.0)  # a strong up gust all over the preview
    commands = [ctrl.step(ZERO, gust) for _ in range(50)]
    assert all(isinstance(c, float) for c in commands)
    steps = np.diff([0.0, *commands])
    assert commands[-1] > 0.3 and np.all(steps <= S.limits.rate_max * S.dt * (1 + 1e-12))
    ctrl.reset()
    assert ctrl.step(ZERO, np.zeros(1)) == pytest.approx(0.0, abs=1e-12)  # a short preview is held; calm: flush
    with pytest.raises(ValueError, match="preview"):
        ctrl.step(ZERO, np.zeros((2, 2)))


class _CountedSolver:
    """OSQP's solver object (the MPC's direct path) with its matrix updates and solves counted."""

    def __init__(self, inner, calls: dict) -> None:
        self._inner, self._calls = inner, calls

    def update_data_mat(self, **k):
        self._calls["update"] += 1
        return self._inner.update_data_mat(**k)

    def solve(self):
        self._calls["solve"] += 1
        return self._inner.solve()

    def __getattr__(self, name):
        return getattr(self._inner, name)


@pytest.mark.parametrize("path", ["direct", "public"])
def test_the_qp_is_built_once_and_updated_in_place(monkeypatch, path):
    import osqp

    calls = {"setup": 0, "update": 0, "solve": 0}
    setup, update, solve = osqp.OSQP.setup, osqp.OSQP.update, osqp.OSQP.solve

    def counted(name, func):
        def wrapper(self, *a, **k):
            calls[name] += 1
            return func(self, *a, **k)
        return wrapper

    monkeypatch.setattr(osqp.OSQP, "setup", counted("setup", setup))
    monkeypatch.setattr(osqp.OSQP, "update", counted("update", update))
    monkeypatch.setattr(osqp.OSQP, "solve", counted("solve", solve))
    ctrl = MpcController(GM, SVG, S)
    assert calls == {"setup": 1, "update": 0, "solve": 0}
    if path == "direct":
        assert ctrl._direct is not None, "the installed osqp lacks the solver calls of the direct path"
        ctrl._direct = _CountedSolver(ctrl._direct, calls)
    else:
        ctrl._direct = None
    for _ in range(20):
        ctrl.step(ZERO, np.full(ctrl.preview_steps, 3.0))
    assert calls == {"setup": 1, "update": 20, "solve": 20}
    assert ctrl.stats.failures == 0


def test_commands_keep_the_limits_even_when_asked_for_more():
    limits = Limits(theta_max_deg=40.0, rate_max_deg_per_s=200.0)
    s = ControllerSettings(limits=limits)
    gust = GustSpec(0.4, 1)
    plant = CoupledPlant(GM, SVG, s.dt)
    res = simulate_closed_loop(MpcController(GM, SVG, s), plant, gust)
    assert np.degrees(res.theta_svg.max()) == pytest.approx(40.0, abs=1e-6)  # it wants more, gets the limit
    assert constraint_violations(res.theta_svg, s.dt, limits) == 0
    assert res.stats.failures == 0
    bad = res.theta_svg.copy()
    bad[100] += np.radians(1.0)  # 1 deg in 1 ms: far over 200 deg/s
    assert constraint_violations(bad, s.dt, limits) == 2


def test_filter_estimator_reproduces_the_plants_own_rom_state():
    plant = CoupledPlant(GM, SVG, S.dt)
    gust = GustSpec(1.0, 1, t0=0.05)
    t = np.arange(600) * S.dt
    ug, ugd = gust.signal(t, REF)
    theta = np.radians(np.clip((t - 0.1) * 300.0, 0.0, 60.0))
    est, model = FilterEstimator(GM, S.dt), SvgStepper(SVG, S.dt)
    kal, model_k = KalmanEstimator(GM, S.dt), SvgStepper(SVG, S.dt)
    plant.reset(ug[0], ugd[0])
    worst = np.zeros(3)
    for n in range(len(t)):
        x = est.update(plant.measure(), ug[n], model)
        xk = kal.update(plant.measure(), ug[n], model_k, ugd[n])
        truth = plant.rom.x[0, 0]
        err = np.abs(x - truth)
        worst = np.maximum(worst, [err[:6].max(), err[6:].max() / np.abs(truth[6:]).max(initial=1e-9),
                                   np.abs(xk[4:6] - truth[4:6]).max()])
        if n + 1 < len(t):
            plant.step(theta[n + 1], ug[n + 1], ugd[n + 1])
            model.step(theta[n + 1])
            model_k.step(theta[n + 1])
    assert worst[0] < 1e-12  # motion and load states: measured (minus the same SVG model's loads)
    assert worst[1] < 1e-3  # lag states: the same filters on the sampled motion (the ROM integrates it exactly)
    assert worst[2] < 1e-7  # the Kalman filter tracks the load states (noise-free: to its model's error, ~4e-9)


def test_on_off_deploys_at_the_rate_limit_while_the_gust_exceeds_the_threshold():
    ctrl = OnOffController(S, REF.u_inf)
    assert ctrl.uses_measurements is False and ctrl.preview_steps == 1
    ups = [ctrl.step(None, [1.0]) for _ in range(120)]
    assert ups[0] == pytest.approx(S.limits.rate_max * S.dt) and ups[-1] == pytest.approx(S.limits.theta_max)
    assert ctrl.step(None, [0.5]) == pytest.approx(S.limits.theta_max - S.limits.rate_max * S.dt)  # below: retract
    assert OpenLoopController(S, REF.u_inf).step(None, [7.0]) == 0.0


def test_the_offline_optimum_is_no_worse_than_the_mpc_on_its_own_model():
    gust = GustSpec(1.0, 1)
    plant = CoupledPlant(GM, SVG, S.dt)
    opt = offline_optimum(GM, SVG, S, gust)
    assert opt.costs[-1] < 0.5 * opt.costs[0] and np.all(np.diff(opt.costs) < 0)
    r_opt = simulate_closed_loop(ScheduleController(S, REF.u_inf, opt.commands), plant, gust)
    r_mpc = simulate_closed_loop(MpcController(GM, SVG, S), plant, gust)
    assert run_cost(r_opt, S.weights) <= run_cost(r_mpc, S.weights) * 1.01
    m = closed_loop_metrics(r_opt, gust, REF, S.limits, S.weights)
    assert m["violations"] == 0 and m["cost"] == pytest.approx(run_cost(r_opt, S.weights))


def test_metrics_of_a_known_history():
    from svgpipe.control.closed_loop import ClosedLoopResult
    from svgpipe.control.mpc import SolveStats

    gust = GustSpec(2.0, 1, t0=0.1, tail=1.0)
    t = np.arange(1200) * 1e-3
    t_end = gust.t_end(REF)
    h = np.where(t >= t_end, 0.01, 0.0)
    sig = {"dCL": -0.5 * np.sin(t), "dCM": np.zeros_like(t), "h": h, "theta": np.zeros_like(t)}
    theta = np.zeros_like(t)
    theta[10:20] = np.radians(0.5)
    res = ClosedLoopResult(t, sig, theta, np.zeros_like(t), SolveStats(step_times=[1e-4, 3e-4]))
    m = closed_loop_metrics(res, gust, REF, S.limits)
    assert m["peak_dCL"] == pytest.approx(0.5 * np.sin(t[-1]))
    assert m["peak_dCL_gust_direction"] == 0.0  # dC_L never went up
    assert m["rms_h_post"] == pytest.approx(0.01)
    assert m["svg_travel_deg"] == pytest.approx(1.0)
    assert m["step_time_median_us"] == pytest.approx(200.0)
