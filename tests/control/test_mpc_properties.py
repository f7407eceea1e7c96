"""The MPC's receding horizon, against its definition (issue 33, blind mutant 26: the previous plan used
unshifted as the next QP's nominal passed every closed-loop test).

Typed in from the module docstring of :mod:`svgpipe.control.mpc`: step 3 "linearises the SVG LPV model along the
previous period's plan shifted by one period", step 4 "warm-starts it with the shifted plan". The plan lives on
the grid t_j = j h (h the prediction step, N + 1 points, relative to the step's own time); one period dt later
the same plan, read on the new step's grid, is plan(t_j + dt) -- linear interpolation between its grid points,
held past the horizon -- except at t_0, which is the SVG angle now."""

from __future__ import annotations

import numpy as np
import pytest

from svgpipe.control.mpc import MpcController
from svgpipe.control.svg import SvgSubsystem
from svgpipe.models.controller_file import ControllerSettings
from svgpipe.synth.truth import SVG_SCHEDULING_FILTER, resolve_truth

TRUTH = resolve_truth("paper-eq14")
GM, REF = TRUTH.gust_model, TRUTH.reference
SVG = SvgSubsystem(TRUTH.lpv, SVG_SCHEDULING_FILTER, REF)
S = ControllerSettings(horizon=0.2)
ZERO = {"h": 0.0, "theta": 0.0, "h_dot": 0.0, "theta_dot": 0.0, "dCL": 0.0, "dCM": 0.0}


def _shifted(plan: np.ndarray, h: float, dt: float, theta_now: float) -> np.ndarray:
    """The plan one period on, written out: between grid points j and j + 1 the plan is linear."""
    n = len(plan)
    out = np.empty(n)
    for j in range(n):
        t = j * h + dt
        k = int(np.floor(t / h + 1e-12))
        if k >= n - 1:
            out[j] = plan[-1]
        else:
            frac = (t - k * h) / h
            out[j] = (1 - frac) * plan[k] + frac * plan[k + 1]
    out[0] = theta_now
    return out


class _RecordingSolver:
    """OSQP's solver object with its warm starts recorded (the MPC's direct path calls it)."""

    def __init__(self, inner, warm: list) -> None:
        self._inner, self._warm = inner, warm

    def warm_start(self, x, y):
        self._warm.append(np.array(x))
        return self._inner.warm_start(x, y)

    def __getattr__(self, name):
        return getattr(self._inner, name)


@pytest.mark.parametrize("path", ["direct", "public"])
def test_each_qp_is_linearised_and_warm_started_along_the_previous_plan_one_period_on(monkeypatch, path):
    ctrl = MpcController(GM, SVG, S)
    ctrl.reset()  # before the recorders: a reset builds the QP anew (a reset controller equals a new one)
    seen: list[np.ndarray] = []
    warm: list[np.ndarray] = []
    inner_qp = ctrl._qp

    def recording_qp(z0, w0, x0, nominal):
        seen.append(np.array(nominal))
        return inner_qp(z0, w0, x0, nominal)

    monkeypatch.setattr(ctrl, "_qp", recording_qp)
    if path == "direct":
        assert ctrl._direct is not None, "the installed osqp lacks the solver calls of the direct path"
        monkeypatch.setattr(ctrl, "_direct", _RecordingSolver(ctrl._direct, warm))
    else:
        monkeypatch.setattr(ctrl, "_direct", None)
        inner_warm = ctrl.qp.warm_start

        def recording_warm(*a, **k):
            warm.append(np.array(k["x"]))
            return inner_warm(*a, **k)

        monkeypatch.setattr(ctrl.qp, "warm_start", recording_warm)
    ramp = np.linspace(0.0, 6.0, ctrl.preview_steps)  # a growing up gust: the plan is far from constant
    plans, angles = [], []
    for _ in range(12):
        ctrl.step(ZERO, ramp)
        plans.append(ctrl.plan.copy())
        angles.append(ctrl.svg_model.theta)
    assert len(seen) == 12 * S.sqp_iterations
    # the SVG angle at step k + 1 is where the command of step k took it: the first grid angle of step k + 1's nominal
    checked = 0
    for k in range(1, 12):
        before = plans[k - 1]
        assert np.ptp(before[1:]) > 1e-3, "the test needs a plan that is not flat"
        nominal = seen[k * S.sqp_iterations]
        want = _shifted(before, ctrl.h, ctrl.dt, nominal[0])
        np.testing.assert_allclose(nominal, want, rtol=1e-12, atol=1e-14)
        assert np.abs(nominal[1:] - before[1:]).max() > 1e-5  # shifted is not the same plan
        np.testing.assert_allclose(warm[k * S.sqp_iterations],
                                   np.clip(want[ctrl.B::ctrl.B], 0.0, S.limits.theta_max), rtol=1e-12, atol=1e-14)
        checked += 1
    assert checked == 11
