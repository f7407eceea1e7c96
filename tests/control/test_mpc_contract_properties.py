"""The MPC's contract, whatever the settings and the inputs (issue 33; mutmut on control/mpc.py), each against the
module's docstrings typed in here: the command is projected onto the limits (0 <= theta <= theta_max, at most
rate_max dt from the previous command) and is the plan's theta(t + dt) when that is feasible; the preview a
controller wants covers the sensor distance (1 + round(d / (u_inf dt)) samples); the prediction grid is
h = round(prediction_step / dt) dt with N a whole number of knots covering the horizon; the counters grow by one
per step and ``reset`` clears them; a bad preview is refused with its shape named."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from svgpipe.control.mpc import MpcController, preview_steps, project_command
from svgpipe.control.svg import SvgSubsystem
from svgpipe.models.controller_file import ControllerSettings, Limits
from svgpipe.synth.truth import SVG_SCHEDULING_FILTER, resolve_truth

TRUTH = resolve_truth("paper-eq14")
GM, REF = TRUTH.gust_model, TRUTH.reference
SVG = SvgSubsystem(TRUTH.lpv, SVG_SCHEDULING_FILTER, REF)
ZERO = {"h": 0.0, "theta": 0.0, "h_dot": 0.0, "theta_dot": 0.0, "dCL": 0.0, "dCM": 0.0}


@settings(max_examples=200, deadline=None)
@given(theta=st.floats(-3.0, 3.0), previous=st.floats(0.0, 1.5), theta_max=st.floats(0.05, 1.6),
       rate_step=st.floats(1e-4, 0.5))
def test_the_command_is_the_nearest_angle_within_the_limits(theta, previous, theta_max, rate_step):
    previous = min(previous, theta_max)
    cmd = project_command(theta, previous, theta_max, rate_step)
    lo, hi = max(0.0, previous - rate_step), min(theta_max, previous + rate_step)
    assert isinstance(cmd, float)
    assert lo <= cmd <= hi
    if lo <= theta <= hi:
        assert cmd == theta  # feasible: unchanged
    else:
        assert cmd == (lo if theta < lo else hi)  # else the nearest bound


def test_the_projection_at_its_bounds():
    assert project_command(0.3, 0.2, 1.0, 0.1) == 0.3  # exactly one rate step up
    assert project_command(0.1, 0.2, 1.0, 0.1) == 0.1  # and down
    assert project_command(-0.5, 0.05, 1.0, 0.1) == 0.0  # never below zero
    assert project_command(2.0, 0.95, 1.0, 0.1) == 1.0  # never above theta_max


@settings(max_examples=100, deadline=None)
@given(distance=st.floats(0.0, 60.0), u_inf=st.floats(10.0, 250.0), dt=st.sampled_from([2.5e-4, 5e-4, 1e-3, 2e-3]))
def test_the_preview_covers_the_sensor_distance(distance, u_inf, dt):
    assert preview_steps(distance, u_inf, dt) == 1 + int(round(distance / (u_inf * dt)))


@pytest.mark.parametrize(("dt", "step", "horizon", "knots"), [
    (1e-3, 0.01, 0.5, 2), (1e-3, 0.0104, 0.2, 3), (2e-3, 0.01, 0.05, 1), (1e-3, 0.01, 0.013, 2), (5e-4, 0.004, 0.1, 4),
])
def test_the_prediction_grid_is_whole_periods_and_whole_knots_covering_the_horizon(dt, step, horizon, knots):
    s = ControllerSettings(dt=dt, prediction_step=step, horizon=horizon, knot_steps=knots, preview_distance=7.0)
    ctrl = MpcController(GM, SVG, s)
    m = int(round(step / dt))
    assert ctrl.M == m and ctrl.h == pytest.approx(m * dt, rel=1e-12)
    assert ctrl.N % knots == 0
    assert ctrl.N * ctrl.h >= horizon - 1e-12 > (ctrl.N - knots) * ctrl.h  # the fewest whole knots covering it
    assert ctrl.preview_steps == 1 + int(round(7.0 / (REF.u_inf * dt)))
    assert ctrl.plan.shape == (ctrl.N + 1,)


def test_counters_grow_per_step_and_reset_clears_them():
    s = ControllerSettings(horizon=0.1, preview_distance=5.0)
    ctrl = MpcController(GM, SVG, s)
    with pytest.raises(RuntimeError, match="needs a step first"):
        ctrl.predicted_outputs()
    gust = np.full(ctrl.preview_steps, 3.0)
    limits = Limits()
    previous = 0.0
    for n in range(6):
        cmd = ctrl.step(ZERO, gust)
        assert 0.0 <= cmd <= limits.theta_max and abs(cmd - previous) <= limits.rate_max * s.dt * (1 + 1e-12)
        previous = cmd
        st_ = ctrl.stats
        assert len(st_.iterations) == len(st_.step_times) == len(st_.cpu_times) == n + 1
        assert all(i >= 1 for i in st_.iterations) and st_.failures == 0
        assert all(t >= 0 for t in st_.step_times)
    assert ctrl.predicted_outputs().shape == (ctrl.N, 4)
    ctrl.reset()
    assert ctrl.stats.iterations == [] and ctrl.stats.failures == 0 and ctrl.stats.raw_violation == 0.0
    assert np.all(ctrl.plan == 0.0)
    with pytest.raises(RuntimeError, match="needs a step first"):
        ctrl.predicted_outputs()


@pytest.mark.parametrize("estimator", ["filters", "kalman"])
def test_the_controller_is_deterministic(estimator):
    """Deterministic: a new controller given the same inputs gives the same commands, bit for bit, and so does
    the same controller after ``reset`` (its QP is built anew: OSQP's adapted step size and duals do not carry
    one record's history into the next, which made the commands 1.5e-3 rad apart here before)."""
    s = ControllerSettings(horizon=0.1, preview_distance=5.0, estimator=estimator)
    ctrl = MpcController(GM, SVG, s)
    gusts = [np.linspace(0.0, 2.0 + n, ctrl.preview_steps) for n in range(5)]
    measured = [dict(ZERO, dCL=0.01 * n, theta=1e-3 * n) for n in range(5)]
    first = [ctrl.step(y, g) for y, g in zip(measured, gusts, strict=True)]
    fresh = MpcController(GM, SVG, s)
    assert [fresh.step(y, g) for y, g in zip(measured, gusts, strict=True)] == first  # deterministic
    ctrl.reset()
    assert [ctrl.step(y, g) for y, g in zip(measured, gusts, strict=True)] == first  # reset == new
    assert max(first) > 0.0  # an upward gust ahead: the SVG deploys


def test_the_sqp_iterations_are_counted_per_step():
    gust = np.full(1 + int(round(5.0 / (REF.u_inf * 1e-3))), 3.0)
    counts = {}
    for k in (1, 3):
        ctrl = MpcController(GM, SVG, ControllerSettings(horizon=0.1, preview_distance=5.0, sqp_iterations=k))
        ctrl.step(ZERO, gust)
        counts[k] = ctrl.stats.iterations[0]
    assert counts[3] > counts[1]  # three QPs solved, each at least one OSQP iteration


@pytest.mark.parametrize("bad", [np.zeros((3, 2)), np.zeros(0), np.float64(1.0)])
def test_a_bad_preview_is_refused_with_its_shape(bad):
    ctrl = MpcController(GM, SVG, ControllerSettings(horizon=0.05, preview_distance=1.0))
    with pytest.raises(ValueError, match=r"preview must be a 1-D array of at least 1 gust sample, got shape "
                                         + "\\" + str(np.shape(bad))[:-1] + r"\)"):
        ctrl.step(ZERO, bad)


def test_a_short_preview_is_held_and_a_longer_one_cut():
    """Past the preview's end the last value is held: a 1-sample preview of a constant gust and a full preview of
    the same constant give the same command; samples past ``preview_steps`` are not looked at."""
    s = ControllerSettings(horizon=0.1, preview_distance=5.0)
    a, b, c = (MpcController(GM, SVG, s) for _ in range(3))
    n = a.preview_steps
    for _ in range(3):
        ca = a.step(ZERO, np.full(1, 2.0))
        cb = b.step(ZERO, np.full(n, 2.0))
        cc = c.step(ZERO, np.concatenate([np.full(n, 2.0), np.full(50, -9.0)]))
        assert ca == pytest.approx(cb, abs=1e-9) and cc == cb
    assert math.isfinite(ca)


@pytest.mark.parametrize("kind", ["mpc", "on-off", "open-loop", "lqr"])
def test_every_controller_is_named_by_the_kind_it_was_built_as(kind):
    """``kind`` names a controller in the tables (``load_controller(path, kind)``, the sensed wrapper's ``kind``)."""
    from svgpipe.control.build import build_controller
    from svgpipe.models.lpv_file import LpvModelFile
    from svgpipe.synth.svg_truth import paper_like_svg_truth

    ctrl = build_controller(kind, ControllerSettings(horizon=0.05), GM, LpvModelFile(paper_like_svg_truth()))
    assert ctrl.kind == kind
    assert MpcController.kind == "mpc"


@pytest.mark.parametrize(("name", "cls"), [("filters", "FilterEstimator"), ("kalman", "KalmanEstimator")])
def test_the_estimator_is_the_one_the_settings_name(name, cls):
    """``estimator: filters`` (the default) or ``kalman`` (models/controller_file.py): the MPC's state estimate."""
    ctrl = MpcController(GM, SVG, ControllerSettings(horizon=0.05, estimator=name))
    assert type(ctrl.estimator).__name__ == cls


@pytest.mark.parametrize("rate_deg", [90.0, 300.0, 900.0])
def test_the_tabulated_step_maps_of_a_rate_scheduled_model_span_the_settings_rate_limit(rate_deg):
    """An LPV model scheduled on |theta_SVG'| alone: the prediction's frozen step maps (and the model stepper's)
    are tabulated over 0..rate_max of the controller's OWN limits (svg.signal_range) with 5 % margins
    (step_maps' docstring), not over the default 900 deg/s: a tighter limit gets the same number of table points
    over its narrower range."""
    from svgpipe.control.svg import RATE_SIGNAL
    from svgpipe.synth.svg_truth import paper_like_svg_truth

    rate_svg = SvgSubsystem(paper_like_svg_truth(), SVG_SCHEDULING_FILTER, REF, signals=(RATE_SIGNAL,),
                            input="z_K(theta_svg)")
    limits = Limits(rate_max_deg_per_s=rate_deg)
    ctrl = MpcController(GM, rate_svg, ControllerSettings(horizon=0.05, limits=limits))
    for table in (ctrl.svg_pred.frozen, ctrl.svg_model.frozen):
        hi = math.radians(rate_deg)
        assert table.p[0] == pytest.approx(-0.05 * hi, rel=1e-12)
        assert table.p[-1] == pytest.approx(1.05 * hi, rel=1e-12)
