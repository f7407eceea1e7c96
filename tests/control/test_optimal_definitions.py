"""control/optimal.py against its docstrings (issue 33), on a gust model whose u_g' and bias terms act.

The grid (N a multiple of the knots, covering the run; knots every ``knot_steps`` steps, at least 1); the whole-
gust prediction replayed on the closed-loop plant; the linearisation exact at its point and its slope the
outputs' one; the SQP from rest (theta_0 = 0) with its documented QP settings, a backtracking line search that
halves the step from 1 down to 1e-3 and stops the iteration when no step lowers the cost or a QP fails, the
stopping rule ``decrease <= rtol x cost`` and its defaults; the commands as the optimum sampled one period on.
The QP solver is wrapped (OSQP's own, answers changed where a test needs a bad one) to see what it is asked.
"""

from __future__ import annotations

import dataclasses
import inspect
import math

import numpy as np
import osqp
import pytest
from acting_terms import with_acting_rate_and_bias

from svgpipe.control.baselines import ScheduleController
from svgpipe.control.closed_loop import GustSpec, simulate_closed_loop, time_grid
from svgpipe.control.optimal import OptimumResult, _Problem, offline_optimum
from svgpipe.control.plant import CoupledPlant
from svgpipe.control.qp import CondensedQp
from svgpipe.control.svg import SvgSubsystem
from svgpipe.models.controller_file import ControllerSettings
from svgpipe.synth.truth import SVG_SCHEDULING_FILTER, resolve_truth

TRUTH = resolve_truth("paper-eq14")
REF = TRUTH.reference
SVG = SvgSubsystem(TRUTH.lpv, SVG_SCHEDULING_FILTER, REF)
S = ControllerSettings()
GUST = GustSpec(1.0, 1, t0=0.05, tail=0.2)
LONG_GUST = GustSpec(0.2, 1, t0=0.05, tail=0.2)  # resolved by the 10 ms prediction grid


GM = with_acting_rate_and_bias(TRUTH.gust_model)  # u_g' and bias terms that act


def test_the_result_is_frozen_and_counts_its_qps():
    r = OptimumResult(np.zeros(3), np.zeros(4), (2.0, 1.0), (7, 9))
    assert r.sqp_iterations == 2
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.costs = ()  # type: ignore[misc]


@pytest.mark.parametrize("knot_steps", [0, 1, 2, 3])
def test_the_grid_covers_the_run_with_whole_knot_intervals(knot_steps):
    s = dataclasses.replace(S, knot_steps=knot_steps)
    pb = _Problem(GM, SVG, s, GUST)
    B = max(1, knot_steps)
    h = s.prediction_step
    t_end = time_grid(GUST, REF, s.dt)[-1]
    assert pb.h == h and pb.cqp.B == B and pb.cqp.N == pb.N
    assert pb.N == B * math.ceil(t_end / (B * h) - 1e-9)
    assert pb.N % B == 0 and pb.N * h >= t_end - 1e-12 and (pb.N - B) * h < t_end - 1e-12


def test_a_run_of_whole_knot_intervals_gets_no_extra_interval():
    h = S.prediction_step
    tail = 0.2
    for B in (1, 2):
        # a run lasting exactly 40 B prediction steps (and one time step more): t0 such that t_end + tail = 40 B h
        t_end = GUST.t_end(REF) - GUST.t0
        gust = dataclasses.replace(GUST, t0=40 * B * h - tail - t_end, tail=tail)
        pb = _Problem(GM, SVG, dataclasses.replace(S, knot_steps=B), gust)
        assert pb.N == 40 * B, B
        one_more = _Problem(GM, SVG, dataclasses.replace(S, knot_steps=B),
                            dataclasses.replace(gust, t0=gust.t0 + S.dt))  # one time step past: one more interval
        assert one_more.t_fine[-1] == pytest.approx(40 * B * h + S.dt) and one_more.N == 41 * B, B


def test_the_whole_gust_prediction_is_what_the_plant_does_with_the_commands():
    """outputs(theta) of a made-up angle history is what the closed-loop plant (nonlinear Eq. 1, 1 ms steps,
    the exact gust) produces when the history is replayed, on the coarse grid; the bias and u_g' terms act."""
    pb = _Problem(GM, SVG, S, LONG_GUST)
    tau = np.arange(pb.N + 1) * pb.h
    theta = np.clip(0.9 * np.sin(np.pi * tau / tau[-1]) ** 2, 0.0, S.limits.theta_max)
    theta = pb.cqp.grid_angles(np.clip(theta[pb.cqp.B::pb.cqp.B], 0, S.limits.theta_max), 0.0)
    t_fine = pb.t_fine
    commands = np.interp(t_fine[1:], tau, theta)
    plant = CoupledPlant(GM, SVG, S.dt)
    r = simulate_closed_loop(ScheduleController(S, REF.u_inf, commands), plant, LONG_GUST)
    z = pb.outputs(theta).reshape(pb.N, 4)
    M = int(round(pb.h / S.dt))
    idx = np.arange(1, pb.N + 1) * M
    keep = idx < len(r.t)
    for j, name in enumerate(("dCL", "dCM", "h", "theta")):
        ref_signal = r.signals[name][idx[keep]]
        scale = np.max(np.abs(ref_signal))
        assert scale > 0, name
        # 3e-4 here; the bias term's response alone is 5e-3
        assert np.max(np.abs(z[keep, j] - ref_signal)) <= 1e-3 * scale, name
    free = pb.outputs(np.zeros(pb.N + 1)).reshape(pb.N, 4)
    assert np.max(np.abs(free - z)) > 0.05 * np.max(np.abs(z[:, 0]))  # the SVG's part is visible


def test_the_linearisation_is_exact_at_its_point_and_has_the_outputs_slope():
    pb = _Problem(GM, SVG, S, GUST)
    rng = np.random.default_rng(4)
    v = rng.uniform(0.1, 0.8, pb.cqp.K)
    theta = pb.cqp.grid_angles(v, 0.0)
    S_, c = pb.condensed(theta)
    z = pb.outputs(theta)
    np.testing.assert_allclose(c + S_ @ v, z, rtol=0, atol=1e-9 * np.max(np.abs(z)))
    dv = rng.normal(size=pb.cqp.K)
    eps = 1e-6
    fd = (pb.outputs(pb.cqp.grid_angles(v + eps * dv, 0.0)) - pb.outputs(pb.cqp.grid_angles(v - eps * dv, 0.0)))
    np.testing.assert_allclose(S_ @ dv, fd / (2 * eps), rtol=0, atol=1e-5 * np.max(np.abs(S_ @ dv)))
    assert pb.cost(theta) == pytest.approx(pb.cqp.cost(z, theta), rel=1e-15)


class Recorder:
    """OSQP's solver with its set-up settings, solve arguments and answers recorded; ``answer`` may replace the
    solution x (given x and the warm start)."""

    log: dict = {}
    answer = None

    def __init__(self) -> None:
        self._inner = REAL_OSQP()

    def setup(self, P, q, A, l, u, **settings):
        Recorder.log.setdefault("settings", []).append(settings)
        self._inner.setup(P, q, A, l, u, **settings)

    def warm_start(self, x):
        self._warm = np.array(x)
        Recorder.log.setdefault("warm", []).append(self._warm)
        self._inner.warm_start(x=x)

    def solve(self, **kwargs):
        Recorder.log.setdefault("solve_kwargs", []).append(kwargs)
        res = self._inner.solve(**kwargs)
        if Recorder.answer is not None:
            res = _Answer(Recorder.answer(res.x, self._warm), res.info)
        Recorder.log.setdefault("x", []).append(res.x)
        return res


REAL_OSQP = osqp.OSQP


@dataclasses.dataclass
class _Answer:
    x: np.ndarray | None
    info: object


@pytest.fixture
def recorder(monkeypatch):
    Recorder.log, Recorder.answer = {}, None
    monkeypatch.setattr(osqp, "OSQP", Recorder)
    trials: list = []
    real = CondensedQp.grid_angles

    def grid_angles(self, v, theta0):
        trials.append((np.array(v), theta0))
        return real(self, v, theta0)

    monkeypatch.setattr(CondensedQp, "grid_angles", grid_angles)
    pq_theta0: list = []
    real_pq = CondensedQp.pq

    def pq(self, S_, c, theta0):
        pq_theta0.append(theta0)
        return real_pq(self, S_, c, theta0)

    monkeypatch.setattr(CondensedQp, "pq", pq)
    Recorder.log["trials"], Recorder.log["pq_theta0"] = trials, pq_theta0
    return Recorder


def test_the_sqp_from_rest_its_qp_settings_and_its_stopping_rule(recorder, capfd):
    opt = offline_optimum(GM, SVG, S, GUST)
    log = recorder.log
    assert capfd.readouterr().out == ""  # OSQP set up quietly
    n = opt.sqp_iterations
    assert len(log["settings"]) == n and all(
        s == {"verbose": False, "eps_abs": 1e-9, "eps_rel": 1e-9, "max_iter": 20000, "polishing": False}
        for s in log["settings"])
    assert log["solve_kwargs"] == [{"raise_error": False}] * n
    assert log["pq_theta0"] == [0.0] * n and all(th0 == 0.0 for _, th0 in log["trials"])
    assert opt.grid_angles[0] == 0.0 and not log["warm"][0].any()
    costs = np.array(opt.costs)
    assert len(costs) == n + 1 and np.all(np.diff(costs) < 0)
    decrease = -np.diff(costs)
    assert np.all(decrease[:-1] > 1e-6 * costs[:-2]) and decrease[-1] <= 1e-6 * costs[-2]
    t_fine = time_grid(GUST, REF, S.dt)
    np.testing.assert_array_equal(opt.commands, np.interp(t_fine[1:], np.arange(len(opt.grid_angles)) * 0.01,
                                                          opt.grid_angles))


def test_the_defaults_and_a_coarse_tolerance(recorder):
    p = inspect.signature(offline_optimum).parameters
    assert (p["max_iterations"].default, p["rtol"].default) == (20, 1e-6)
    opt = offline_optimum(GM, SVG, S, GUST, rtol=0.05)
    costs = np.array(opt.costs)
    decrease = -np.diff(costs)
    assert np.all(decrease[:-1] > 0.05 * costs[:-2]) and 0 < decrease[-1] <= 0.05 * costs[-2]
    assert offline_optimum(GM, SVG, S, GUST, max_iterations=1).sqp_iterations == 1


def test_an_overshooting_qp_answer_is_halved_until_the_cost_falls(recorder):
    """The QP's answer 4x too far: each iteration tries v + s (x - v), clipped, for s = 1, 1/2, 1/4, ... and
    takes the first that lowers the cost."""
    recorder.answer = lambda x, v: v + 4.0 * (x - v)
    opt = offline_optimum(GM, SVG, S, GUST, max_iterations=3)
    trials = recorder.log["trials"]
    xs, warm = recorder.log["x"], recorder.log["warm"]
    theta_max = S.limits.theta_max
    k = 0
    halvings = 0
    for it in range(opt.sqp_iterations):
        v, x = warm[it], xs[it]
        step = 1.0
        while True:
            np.testing.assert_array_equal(trials[k][0], np.clip(v + step * (x - v), 0.0, theta_max))
            k += 1
            if k == len(trials) or (it + 1 < len(warm) and np.array_equal(trials[k - 1][0], warm[it + 1])):
                break
            step *= 0.5
            halvings += 1
    assert halvings >= 1 and np.all(np.diff(opt.costs) < 0)


def test_a_failed_qp_or_no_lower_cost_ends_the_iteration(recorder):
    recorder.answer = lambda x, v: None
    failed = offline_optimum(GM, SVG, S, GUST)
    assert failed.sqp_iterations == 1 and len(failed.costs) == 1 and not failed.commands.any()
    n_before = len(recorder.log["trials"])
    recorder.answer = lambda x, v: np.full_like(x, np.nan)
    assert offline_optimum(GM, SVG, S, GUST).sqp_iterations == 1
    assert len(recorder.log["trials"]) == n_before  # no line search on a non-finite answer
    recorder.answer = lambda x, v: v.copy()  # no step lowers the cost
    stuck = offline_optimum(GM, SVG, S, GUST)
    assert stuck.sqp_iterations == 1 and len(stuck.costs) == 1
    steps = [2.0**-i for i in range(10)]  # 1 .. 2^-9 > 1e-3 >= 2^-10
    assert len(recorder.log["trials"]) - n_before == len(steps)
