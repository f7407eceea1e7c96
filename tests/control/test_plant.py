"""The closed-loop plant steps the SAME equations as the batch paths: the coupled ROM (physics.rom) and the SVG
LPV truth (synth.truth.svg_loads); the MPC's own cheaper SVG steps and discretisations are close to them."""

from __future__ import annotations

import numpy as np
import pytest

from svgpipe.control.plant import CoupledPlant
from svgpipe.control.svg import FrozenSteps, SvgStepper, SvgSubsystem
from svgpipe.physics.discretize import foh, foh_batched
from svgpipe.physics.gust import OneMinusCosGust, gust_1cos, gust_H_from_k
from svgpipe.physics.rom import coupled_rom
from svgpipe.physics.rom_types import CaseForcing
from svgpipe.synth.svg_truth import SVG_SCHEDULES, svg_angle
from svgpipe.synth.truth import SVG_SCHEDULING_FILTER, resolve_truth, svg_loads

TRUTH = resolve_truth("paper-eq14")
REF = TRUTH.reference
SVG = SvgSubsystem(TRUTH.lpv, SVG_SCHEDULING_FILTER, REF)
DT = 1e-3


def forcing(n: int = 900):
    t = np.arange(n) * DT
    ug, ugd = gust_1cos(t, amplitude=7.62, H=gust_H_from_k(0.6, REF), t0=0.05, ref=REF)
    theta = svg_angle(t, SVG_SCHEDULES["fast_step"])
    return t, ug, ugd, theta


GUST = OneMinusCosGust(7.62, float(gust_H_from_k(0.6, REF)), 0.05, REF.u_inf)  # the gust of forcing()


@pytest.mark.parametrize("exact", [False, True], ids=["sampled gust", "exact gust"])
def test_stepping_the_plant_reproduces_coupled_rom_with_svg_loads_to_round_off(exact):
    """Stepping = coupled_rom, with the gust linear between the samples and with the analytic gust integrated
    exactly (physics.rom_gust, steps cut by the gust's start and end included)."""
    t, ug, ugd, theta = forcing()
    extra = svg_loads(TRUTH, t, np.degrees(theta), np.gradient(np.degrees(theta), t))
    gm = TRUTH.gust_model
    gust = GUST if exact else None
    ref = coupled_rom(gm.model.terms, gm.model.coefficients[None],
                      [CaseForcing(t, ug, ugd, extra_loads=extra, gust=gust)], structure=gm.structure, ref=REF)
    plant = CoupledPlant(gm, SVG, DT)
    plant.reset(ug[0], ugd[0], gust=gust, n_steps=len(t) - 1)
    got = {k: [] for k in ("dCL", "dCM", "h", "theta")}
    for n in range(len(t)):
        y = plant.measure()
        for k in got:
            got[k].append(y[k])
        if n + 1 < len(t):
            plant.step(theta[n + 1], ug[n + 1], ugd[n + 1])
    for k, values in got.items():
        expected = getattr(ref, k)[0, 0]
        assert np.max(np.abs(np.array(values) - expected)) <= 1e-12 * np.max(np.abs(expected)), k
    assert np.max(np.abs(extra[:, 0])) > 0.3  # the SVG did act


@pytest.mark.parametrize("exact", [False, True], ids=["sampled gust", "exact gust"])
def test_batch_schedule_equals_stepping(exact):
    t, ug, ugd, theta = forcing(600)
    gust = GUST if exact else None
    plant = CoupledPlant(TRUTH.gust_model, SVG, DT)
    batch = plant.simulate_schedule(theta, ug, ugd, gust)
    plant.reset(ug[0], ugd[0], gust=gust, n_steps=len(t) - 1)
    for n in range(len(t) - 1):
        plant.step(theta[n + 1], ug[n + 1], ugd[n + 1])
    last = plant.measure()
    for k, v in last.items():
        assert v == pytest.approx(batch[k][-1], rel=1e-11, abs=1e-15), k


def test_the_exact_gust_is_not_the_sampled_one():
    """The two differ by the sampled gust's second-order error (~1e-5 of the peak at k = 0.6, dt = 1 ms), so the
    tests above can tell whether the analytic gust reached the plant."""
    t, ug, ugd, theta = forcing(600)
    plant = CoupledPlant(TRUTH.gust_model, SVG, DT)
    exact, sampled = plant.simulate_schedule(theta, ug, ugd, GUST), plant.simulate_schedule(theta, ug, ugd)
    rel = np.max(np.abs(exact["dCL"] - sampled["dCL"])) / np.max(np.abs(exact["dCL"]))
    assert 1e-7 < rel < 1e-4


def test_frozen_midpoint_svg_steps_are_close_to_the_magnus_steps():
    _, _, _, theta = forcing()
    exact = SvgStepper(SVG, DT)
    fast = SvgStepper(SVG, DT, FrozenSteps(SVG.lpv, DT, -0.1, 1.7))
    worst, peak = 0.0, 0.0
    for th in theta[1:]:
        exact.step(th)
        fast.step(th)
        worst = max(worst, float(np.max(np.abs(exact.loads() - fast.loads()))))
        peak = max(peak, float(np.max(np.abs(exact.loads()))))
    assert peak > 0.3 and worst < 1e-5 * peak


def test_batched_foh_equals_the_scipy_foh():
    rng = np.random.default_rng(0)
    A = rng.normal(size=(5, 3, 3)) * 20 - 30 * np.eye(3)
    b = rng.normal(size=(5, 3))
    Phi, g0, g1 = foh_batched(A, b, 0.01)
    for i in range(5):
        P, G0, G1 = foh(A[i], b[i][:, None], 0.01)
        np.testing.assert_allclose(Phi[i], P, rtol=0, atol=1e-13)
        np.testing.assert_allclose(g0[i], G0[:, 0], rtol=0, atol=1e-15)
        np.testing.assert_allclose(g1[i], G1[:, 0], rtol=0, atol=1e-15)


def test_prescribed_mode_is_refused():
    import dataclasses

    with pytest.raises(ValueError, match="prescribed"):
        CoupledPlant(dataclasses.replace(TRUTH.gust_model, mode="prescribed"), SVG, DT)
