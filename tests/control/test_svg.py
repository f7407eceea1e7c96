"""The SVG subsystem of ANY LPV model file (issue 27): stepping the closed-loop plant reproduces the batch paths
to round-off -- ``synth.truth.svg_loads`` (what ``svgpipe synth`` does for a truth of that form) and, for a model
scheduled on the wing's motion, the coupled fixed point of ``physics.svg_coupling`` -- and a model file's
``scheduling.signals`` / ``scheduling.input`` reach the subsystem.

The models are hand-made (``tests/support/lpv_kinds.py``): the paper's form, p = u = theta_SVG with 3 states,
(z_K, |theta_SVG'|), (z_K, h) and (theta_SVG^2, pitch) with u = sin(theta_SVG).
"""

from __future__ import annotations

import numpy as np
import pytest
from lpv_kinds import KINDS, frozen_stable, model, subsystem

from svgpipe.control.plant import CoupledPlant
from svgpipe.control.svg import DirectSteps, FrozenSteps, MagnusStep, SvgStepper, SvgSubsystem
from svgpipe.physics.gust import gust_1cos, gust_H_from_k
from svgpipe.physics.lpv import lpv_step_maps
from svgpipe.synth.svg_truth import SVG_SCHEDULES, svg_angle
from svgpipe.synth.truth import SVG_SCHEDULING_FILTER, Truth, resolve_truth, svg_loads

PAPER = resolve_truth("paper-eq14")
REF, DT = PAPER.reference, 1e-3


def schedule(n: int) -> tuple[np.ndarray, ...]:
    t = np.arange(n) * DT
    ug, ugd = gust_1cos(t, amplitude=7.62, H=gust_H_from_k(0.6, REF), t0=0.05, ref=REF)
    theta = 0.8 * svg_angle(t, SVG_SCHEDULES["fast_step"]) + 0.2 * svg_angle(t, SVG_SCHEDULES["slow_ramp"])
    return t, ug, ugd, theta


@pytest.mark.parametrize("kind", KINDS)
def test_the_kinds_are_frozen_stable_and_named_by_their_files(kind, tmp_path):
    svg = subsystem(kind, tmp_path, REF)
    m, signals, inp = model(kind)
    assert frozen_stable(kind)
    assert (svg.signals, svg.input, svg.paper) == (signals, inp, kind == "paper")
    assert svg.needs_motion == (kind in ("heave", "mixed"))


@pytest.mark.parametrize("kind", KINDS)
def test_the_plants_single_magnus_step_is_the_batch_step_to_the_last_bit(kind, tmp_path):
    """:class:`MagnusStep` (the stepping plant's LPV step) gives exactly lpv_step_maps' numbers for one step, on
    random ends (p = u and p != u, tiny to large), for every kind (several signals: the batch function itself)."""
    svg = subsystem(kind, tmp_path, REF)
    step = MagnusStep(svg.multi, DT)
    rng = np.random.default_rng(5)
    t = np.array([0.0, DT])
    for _ in range(300):
        s0, s1 = (rng.normal(size=svg.n_p + 1) * rng.choice([1e-4, 0.1, 2.0]) for _ in range(2))
        if rng.random() < 0.5:
            s0[-1], s1[-1] = s0[0], s1[0]
        Phi, g = step(s0, s1)
        ss = np.stack([s0, s1])
        Phi_b, g_b = lpv_step_maps(svg.multi, t, ss[:, :-1], ss[:, -1])
        assert np.array_equal(Phi, Phi_b[0]) and np.array_equal(g, g_b[0])
    assert step._one == (svg.n_p == 1)


def test_the_plants_svg_state_steps_as_with_the_batch_step_maps(tmp_path):
    """The plant's SVG stepper along a fast deployment: states identical to stepping with lpv_step_maps."""
    svg = subsystem("paper", tmp_path, REF)
    theta = schedule(300)[3]
    fast, batch = SvgStepper(svg, DT), SvgStepper(svg, DT)
    t = np.array([0.0, DT])

    def batch_step(s0, s1):
        ss = np.stack([s0, s1])
        Phi, g = lpv_step_maps(svg.multi, t, ss[:, :-1], ss[:, -1])
        return Phi[0], g[0]

    batch._magnus = batch_step
    for th in theta[1:]:
        fast.step(th)
        batch.step(th)
        assert np.array_equal(fast.x, batch.x)
    assert np.max(np.abs(fast.x)) > 1e-3


@pytest.mark.parametrize("kind", KINDS)
def test_stepping_the_plant_is_the_truths_batch_path_to_round_off(kind, tmp_path):
    """The stepped plant's SVG loads equal ``synth.truth.svg_loads`` (a Truth of the same LPV model) for the
    plant's own angle, rate (backward differences of the piecewise-linear angle) and motion; the measured
    signals equal the batch simulation (``simulate_schedule``: for the motion-scheduled kinds the fixed point)."""
    svg = subsystem(kind, tmp_path, REF)
    t, ug, ugd, theta = schedule(400)
    plant = CoupledPlant(PAPER.gust_model, svg, DT)
    batch = plant.simulate_schedule(theta, ug, ugd)
    plant.reset(ug[0], ugd[0])
    got = {k: [plant.measure()[k]] for k in ("dCL", "dCM", "h", "theta")}
    loads = [plant.svg.loads()]
    for n in range(len(t) - 1):
        plant.step(theta[n + 1], ug[n + 1], ugd[n + 1])
        y = plant.measure()
        for k in got:
            got[k].append(y[k])
        loads.append(plant.svg.loads())
    for k, values in got.items():
        assert np.max(np.abs(np.array(values) - batch[k])) <= 1e-12 * np.max(np.abs(batch[k])), k
    rate = np.zeros_like(theta)
    rate[1:] = np.diff(theta) / DT
    truth = Truth("hand-made", PAPER.gust_model, None, svg.lpv, REF, PAPER.structure, svg.signals, svg.input)
    expected = svg_loads(truth, t, np.degrees(theta), np.degrees(np.abs(rate)), np.array(got["h"]),
                         np.array(got["theta"]))
    assert np.max(np.abs(np.array(loads) - expected)) <= 1e-12 * np.max(np.abs(expected))
    assert np.max(np.abs(expected[:, 0])) > 0.15  # the SVG did act


def test_a_motion_scheduled_model_moves_the_loads_through_the_motion(tmp_path):
    """The heave-coupled kind's loads differ from those of the same model flown with zero heave by more than
    the round-off of the test above (so that test can tell whether the motion reached the SVG model)."""
    svg = subsystem("heave", tmp_path, REF)
    t, ug, ugd, theta = schedule(400)
    out = CoupledPlant(PAPER.gust_model, svg, DT).simulate_schedule(theta, ug, ugd)
    still = svg.batch_loads(t, theta)
    moving = svg.batch_loads(t, theta, out["h"], out["theta"])
    assert np.max(np.abs(moving - still)) > 1e-4


@pytest.mark.parametrize("kind", ["paper", "angle3", "rate2", "mixed"])
def test_step_maps_derivatives_are_those_of_the_maps(kind, tmp_path):
    """d[Phi, Gam0, Gam1]/dp_i of the tabulated and the directly computed maps against central differences."""
    svg = subsystem(kind, tmp_path, REF)
    m = svg.multi
    P = np.array([[0.3] * m.n_p, [1.1] * m.n_p])
    eps = 1e-6
    steps = [DirectSteps(m, 0.01)] + ([FrozenSteps(m, 0.01, -0.1, 1.7)] if m.n_p == 1 else [])
    for maps in steps:
        d = maps.derivative(P)
        for i in range(m.n_p):
            e = np.zeros(m.n_p)
            e[i] = eps
            fd = (maps(P + e) - maps(P - e)) / (2 * eps)
            tol = 1e-7 if isinstance(maps, DirectSteps) else 1e-4  # the table's slope: its segment's
            assert np.max(np.abs(d[:, i] - fd)) <= tol * np.max(np.abs(fd)), (type(maps).__name__, i)
        np.testing.assert_allclose(maps.derivative_rows(P).reshape(2, m.n_p, m.n_x, 3, m.n_x),
                                   d.transpose(0, 1, 3, 2, 4), rtol=0, atol=1e-14)


def test_bad_subsystems_are_refused():
    with pytest.raises(ValueError, match="unknown scheduling signal"):
        SvgSubsystem(PAPER.lpv, SVG_SCHEDULING_FILTER, REF, ("alpha",), "theta_svg")
    with pytest.raises(ValueError, match="2 scheduling signals named"):
        SvgSubsystem(PAPER.lpv, SVG_SCHEDULING_FILTER, REF, ("theta_svg", "h"), "theta_svg")
