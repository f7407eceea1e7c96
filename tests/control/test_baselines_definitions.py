"""The baseline controllers against control/baselines.py's docstrings, typed in here (issue 33; mutmut on
control/baselines.py): each named by its kind; open loop flush; on-off deploys while the gust at its preview
distance exceeds the threshold (strictly) and retracts otherwise, at the rate limit; the schedule replays its
commands one per period from the first, holding the last; the step timer; the preview at the leading edge by
default."""

from __future__ import annotations

import time

import numpy as np
import pytest

from svgpipe.control.baselines import OnOffController, OpenLoopController, ScheduleController, _Baseline
from svgpipe.control.mpc import preview_steps
from svgpipe.models.controller_file import ControllerSettings, Limits, OnOffSettings

U_INF = 50.0


def test_each_baseline_is_named_by_its_kind():
    assert (_Baseline.kind, OpenLoopController.kind, OnOffController.kind, ScheduleController.kind) == (
        "baseline", "open-loop", "on-off", "optimal")
    assert not any(c.uses_measurements for c in (OpenLoopController, OnOffController, ScheduleController))


def test_the_open_loop_keeps_the_svg_flush_and_sees_the_leading_edge():
    s = ControllerSettings(dt=1e-3)
    ctrl = OpenLoopController(s, U_INF)
    assert ctrl.settings is s and ctrl.preview_steps == preview_steps(0.0, U_INF, 1e-3) == 1
    assert [ctrl.step(None, [9.0]) for _ in range(5)] == [0.0] * 5


@pytest.mark.parametrize("distance", [0.0, 2.0])
def test_on_off_deploys_while_the_gust_ahead_exceeds_the_threshold_at_the_rate_limit(distance):
    limits = Limits(theta_max_deg=30.0, rate_max_deg_per_s=300.0)
    s = ControllerSettings(dt=1e-3, limits=limits, on_off=OnOffSettings(threshold=1.0, preview_distance=distance))
    ctrl = OnOffController(s, U_INF)
    n = preview_steps(distance, U_INF, 1e-3)
    assert ctrl.preview_steps == n and ctrl.threshold == 1.0
    step = limits.rate_max * 1e-3

    def preview(ahead: float) -> np.ndarray:
        p = np.full(n + 5, -7.0)  # only the sample at the preview distance counts
        p[n - 1] = ahead
        return p

    cmds = [ctrl.step(None, preview(1.5)) for _ in range(3)]
    np.testing.assert_allclose(cmds, [step, 2 * step, 3 * step], rtol=1e-12)  # deploying at the rate limit
    assert ctrl.step(None, preview(1.0)) == pytest.approx(2 * step, rel=1e-12)  # at the threshold: retract
    assert ctrl.step(None, preview(0.5)) == pytest.approx(step, rel=1e-12)
    short = ctrl.step(None, np.array([1.5]))  # a preview shorter than the distance: its last sample
    assert short == pytest.approx(2 * step, rel=1e-12)
    for _ in range(200):
        top = ctrl.step(None, preview(3.0))
    assert top == pytest.approx(limits.theta_max, rel=1e-12)


def test_the_schedule_replays_its_commands_from_the_first_and_holds_the_last():
    s = ControllerSettings(dt=1e-3, limits=Limits(theta_max_deg=90.0, rate_max_deg_per_s=1e6))
    commands = np.array([0.1, 0.3, 0.2, 0.5])
    ctrl = ScheduleController(s, U_INF, commands)
    got = [ctrl.step(None, [0.0]) for _ in range(7)]
    np.testing.assert_allclose(got, [0.1, 0.3, 0.2, 0.5, 0.5, 0.5, 0.5], rtol=1e-12)
    ctrl.reset()
    assert ctrl.step(None, [0.0]) == pytest.approx(0.1, rel=1e-12)  # from the first again


def test_the_step_timer_measures_the_step():
    ctrl = OnOffController(ControllerSettings(dt=1e-3), U_INF)
    t0 = time.perf_counter()
    for _ in range(4):
        ctrl.step(None, np.ones(ctrl.preview_steps))
    wall = time.perf_counter() - t0
    assert len(ctrl.stats.step_times) == 4 and all(0.0 <= t <= wall for t in ctrl.stats.step_times)
