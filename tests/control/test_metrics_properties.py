"""The closed-loop metrics recomputed from the time histories (issue 33): for random histories (hypothesis), every
figure of ``closed_loop_metrics`` equals its definition (svgpipe.control.metrics' module docstring) evaluated here
by loops over the samples; the run cost and the constraint violations likewise."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from svgpipe.control.closed_loop import ClosedLoopResult, GustSpec
from svgpipe.control.metrics import closed_loop_metrics, constraint_violations, run_cost
from svgpipe.control.mpc import SolveStats
from svgpipe.models.controller_file import Limits, Weights
from svgpipe.physics.reference import Reference

REF = Reference()
FAST = settings(max_examples=25, deadline=None)


def _history(seed: int, n: int, dt: float):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * dt
    sig = {k: rng.normal(scale=s, size=n) + rng.normal(scale=s) for k, s in
           (("dCL", 0.3), ("dCM", 0.05), ("h", 0.01), ("theta", 0.02))}
    theta = np.abs(np.cumsum(rng.normal(scale=0.01, size=n)))
    return t, sig, theta


@FAST
@given(seed=st.integers(0, 10_000), sign=st.sampled_from([1, -1]), k=st.floats(0.5, 3.0), t0=st.floats(0.0, 0.2),
       n_steps=st.integers(2, 40), stepped=st.booleans())
def test_every_gust_metric_is_its_definition_on_the_history(seed, sign, k, t0, n_steps, stepped):
    dt = 1e-3
    gust = GustSpec(k, sign, t0=t0)
    t_end = gust.t_end(REF)
    n = int((t_end + 1.5) / dt)
    t, sig, theta = _history(seed, n, dt)
    rng = np.random.default_rng(seed + 1)
    times = list(rng.uniform(1e-5, 1e-3, n_steps)) if stepped else []
    iters = [int(i) for i in rng.integers(1, 50, n_steps)] if stepped else []
    stats = SolveStats(iterations=iters, failures=int(rng.integers(0, 3)), step_times=times, raw_violation=0.01)
    res = ClosedLoopResult(t, sig, theta, np.zeros(n), stats)
    limits = Limits(theta_max_deg=3.0, rate_max_deg_per_s=300.0)
    w = Weights(dCL=1.3, dCM=0.7, h=11.0, theta=2.0, svg=1e-2, svg_rate=3e-5)
    m = closed_loop_metrics(res, gust, REF, limits, w)

    post = [i for i in range(n) if t_end <= t[i] < t_end + 1.0]  # the second after the gust has passed
    assert post and len(post) < n  # the post window is a strict part of the run
    want = {
        "peak_dCL": max(abs(v) for v in sig["dCL"]),
        "peak_dCL_gust_direction": max(sign * v for v in sig["dCL"]),
        "peak_dCM": max(abs(v) for v in sig["dCM"]),
        "peak_h": max(abs(v) for v in sig["h"]),
        "peak_theta": max(abs(v) for v in sig["theta"]),
        "rms_h_post": math.sqrt(sum(sig["h"][i] ** 2 for i in post) / len(post)),
        "rms_dCL_post": math.sqrt(sum(sig["dCL"][i] ** 2 for i in post) / len(post)),
        "svg_travel_deg": math.degrees(sum(abs(theta[i + 1] - theta[i]) for i in range(n - 1))),
        "svg_max_deg": math.degrees(max(theta)),
        "qp_failures": stats.failures,
        "qp_raw_violation_deg": math.degrees(0.01),
        "violations": _violations(theta, dt, limits),
        "cost": _cost(t, sig, theta, w),
    }
    us = sorted(x * 1e6 for x in times) if times else [0.0]
    want |= {"step_time_max_us": max(us), "step_time_median_us": float(np.median(us)),
             "step_time_p99_us": float(np.percentile(us, 99)),
             "qp_iterations_mean": sum(iters) / len(iters) if iters else 0.0,
             "qp_iterations_max": max(iters) if iters else 0}
    for key, value in want.items():
        assert m[key] == pytest.approx(value, rel=1e-12, abs=1e-15), key
    assert isinstance(m["qp_iterations_max"], int) and isinstance(m["violations"], int)
    assert "cost" not in closed_loop_metrics(res, gust, REF, limits)


def test_the_median_step_time_is_a_median():
    t, sig, theta = _history(0, 2000, 1e-3)
    stats = SolveStats(step_times=[1e-6, 2e-6, 9e-6, 1e-3, 4e-6])
    m = closed_loop_metrics(ClosedLoopResult(t, sig, theta, np.zeros(2000), stats), GustSpec(1.0, 1, t0=0.1), REF,
                            Limits())
    assert m["step_time_median_us"] == pytest.approx(4.0)
    assert m["step_time_max_us"] == pytest.approx(1000.0)
    assert m["step_time_p99_us"] == pytest.approx(9.0 + 0.96 * (1000.0 - 9.0), rel=1e-9)  # linear between ranks 3 and 4


def _violations(theta, dt, limits):
    """Time levels where theta leaves [0, theta_max] or the rate from the previous level exceeds the limit (1e-9
    relative slack)."""
    count = 0
    for i in range(len(theta)):
        bad = theta[i] < -1e-9 * limits.theta_max or theta[i] > limits.theta_max * (1 + 1e-9)
        if i > 0 and abs(theta[i] - theta[i - 1]) / dt > limits.rate_max * (1 + 1e-9) + 1e-12:
            bad = True
        count += bad
    return count


def _cost(t, sig, theta, w):
    """dt * sum over the levels after the first of the weighted squares, plus the SVG rate between levels."""
    dt = t[1] - t[0]
    total = 0.0
    for i in range(1, len(t)):
        total += (w.dCL * sig["dCL"][i] ** 2 + w.dCM * sig["dCM"][i] ** 2 + w.h * sig["h"][i] ** 2
                  + w.theta * sig["theta"][i] ** 2 + w.svg * theta[i] ** 2
                  + w.svg_rate * ((theta[i] - theta[i - 1]) / dt) ** 2)
    return dt * total


@FAST
@given(seed=st.integers(0, 10_000), n=st.integers(2, 200))
def test_run_cost_and_violations_are_their_definitions(seed, n):
    t, sig, theta = _history(seed, n, 2e-3)
    theta = theta * 5.0 - 0.01  # some below 0, some fast
    w = Weights(dCL=0.9, dCM=2.1, h=7.0, theta=0.3, svg=5e-3, svg_rate=2e-5)
    res = ClosedLoopResult(t, sig, theta, np.zeros(n), SolveStats())
    assert run_cost(res, w) == pytest.approx(_cost(t, sig, theta, w), rel=1e-12)
    limits = Limits(theta_max_deg=2.0, rate_max_deg_per_s=200.0)
    assert constraint_violations(theta, 2e-3, limits) == _violations(theta, 2e-3, limits)


def test_violations_at_the_limits_themselves_do_not_count():
    limits = Limits(theta_max_deg=10.0, rate_max_deg_per_s=100.0)
    dt = 1e-3
    ramp = np.minimum(np.arange(200) * limits.rate_max * dt, limits.theta_max)  # at the rate limit, then the stop
    assert constraint_violations(ramp, dt, limits) == 0
    assert constraint_violations(ramp * (1 + 1e-6), dt, limits) > 0
    assert constraint_violations(np.array([0.0, -1e-6]), dt, limits) == 1


def test_the_limit_slack_is_1e_9_relative():
    limits = Limits(theta_max_deg=10.0, rate_max_deg_per_s=1e6)  # the rate limit out of the way
    top = limits.theta_max
    assert constraint_violations(np.array([0.0, top * (1 + 0.5e-9)]), 1e-3, limits) == 0
    assert constraint_violations(np.array([0.0, top * (1 + 1.5e-9)]), 1e-3, limits) == 1
    assert constraint_violations(np.array([0.0, -0.5e-9 * top]), 1e-3, limits) == 0
    assert constraint_violations(np.array([0.0, -1.5e-9 * top]), 1e-3, limits) == 1
    slow = Limits(theta_max_deg=1e3, rate_max_deg_per_s=100.0)
    step = slow.rate_max * 1e-3
    assert constraint_violations(np.array([0.0, step * (1 + 0.5e-9)]), 1e-3, slow) == 0
    assert constraint_violations(np.array([0.0, step * (1 + 1.5e-9)]), 1e-3, slow) == 1


@pytest.mark.parametrize("edge", ["start", "end"])
def test_the_post_window_is_half_open_from_the_gust_end(edge):
    """[t_end, t_end + 1 s): a sample exactly at t_end counts, one exactly at t_end + 1 s does not."""
    gust = GustSpec(1.0, 1, t0=0.05)
    t_end = gust.t_end(REF)
    at = t_end if edge == "start" else t_end + 1.0
    n, m = 3000, 1500
    t = at + (np.arange(n) - m) * 1e-3
    assert t[m] == at
    h = np.zeros(n)
    h[m] = 0.02
    sig = {"dCL": np.zeros(n), "dCM": np.zeros(n), "h": h, "theta": np.zeros(n)}
    res = ClosedLoopResult(t, sig, np.zeros(n), np.zeros(n), SolveStats())
    m_out = closed_loop_metrics(res, gust, REF, Limits())
    post = (t >= t_end) & (t < t_end + 1.0)
    assert m_out["rms_h_post"] == pytest.approx(np.sqrt(np.mean(h[post] ** 2)))
    assert (m_out["rms_h_post"] > 0) == (edge == "start")


def test_the_limits_plus_their_slack_are_still_allowed():
    """Exactly at the slackened limits is no violation (strict comparisons); dt a power of 2 keeps rates exact."""
    dt = 2.0**-10
    limits = Limits(theta_max_deg=10.0, rate_max_deg_per_s=1e6)
    top, tol = limits.theta_max, 1e-9
    assert constraint_violations(np.array([0.0, top * (1 + tol)]), dt, limits) == 0
    assert constraint_violations(np.array([0.0, -tol * top]), dt, limits) == 0
    slow = Limits(theta_max_deg=1e3, rate_max_deg_per_s=100.0)
    bound = slow.rate_max * (1 + tol) + 1e-12
    for rate, bad in ((bound, 0), (bound - 0.5e-12, 0), (bound + 0.5e-12, 1), (bound + 1.5e-12, 1)):
        theta = np.array([0.0, rate * dt])
        assert np.abs(np.diff(theta)) / dt == rate
        assert constraint_violations(theta, dt, slow) == bad, rate


def test_the_run_cost_does_not_depend_on_the_time_origin():
    t, sig, theta = _history(5, 300, 1e-3)
    w = Weights()
    costs = [run_cost(ClosedLoopResult(t + t0, sig, theta, np.zeros(300), SolveStats()), w) for t0 in (0.0, 0.7, 12.0)]
    assert costs[1] == pytest.approx(costs[0], rel=1e-9) and costs[2] == pytest.approx(costs[0], rel=1e-9)


def test_the_violations_do_not_depend_on_the_time_origin():
    """A run that starts at t0 != 0 counts the same violations (the time step is t[1] - t[0], whatever t[0])."""
    dt, n = 1e-3, 3000  # the gust's post window inside the run, wherever it starts
    t, sig, theta = _history(7, n, dt)
    limits = Limits(theta_max_deg=3.0, rate_max_deg_per_s=300.0)
    gust = GustSpec(1.0, 1)
    base = closed_loop_metrics(ClosedLoopResult(t, sig, theta, np.zeros(n), SolveStats()), gust, REF, limits)
    assert base["violations"] > 0  # the history breaks the limits somewhere
    for t0 in (0.3, 12.0):
        shifted = closed_loop_metrics(ClosedLoopResult(t + t0, sig, theta, np.zeros(n), SolveStats()),
                                      GustSpec(1.0, 1, t0=t0), REF, limits)
        assert shifted["violations"] == base["violations"] == _violations(theta, dt, limits)


def test_the_turbulence_metrics_carry_the_solver_figures_and_the_cost_when_weighted():
    from svgpipe.control.disturbance import TurbulenceSpec
    from svgpipe.control.turbulence_metrics import signal_metrics

    dt, n = 5e-3, 1200
    t, sig, theta = _history(11, n, dt)
    stats = SolveStats(iterations=[3, 9, 4], failures=1, step_times=[2e-4, 5e-4, 3e-4], raw_violation=0.0)
    res = ClosedLoopResult(t, sig, theta, np.zeros(n), stats)
    spec = TurbulenceSpec("von-karman", 1.0, 762.0, duration=t[-1], ramp=0.5, warmup=1.0)
    limits, w = Limits(theta_max_deg=3.0, rate_max_deg_per_s=300.0), Weights(dCL=2.0, svg=1e-2)
    m = closed_loop_metrics(res, spec, REF, limits, w)
    for key, value in signal_metrics(t, sig, theta, spec.warmup).items():
        assert m[key] == value, key
    assert m["cost"] == pytest.approx(_cost(t, sig, theta, w), rel=1e-12)
    assert m["violations"] == _violations(theta, dt, limits) and m["qp_failures"] == 1
    assert m["qp_iterations_max"] == 9 and m["step_time_max_us"] == pytest.approx(500.0)
    assert "cost" not in closed_loop_metrics(res, spec, REF, limits)
