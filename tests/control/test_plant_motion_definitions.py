"""The closed-loop plant with an SVG model scheduled on the wing's motion, against control/plant.py's docstrings
(issue 33; mutmut on control/plant.py): stepped, each step repeated until the motion it produces is the motion
it was given (a fixed point per step, 2-4 passes), it is the batch path's fixed point over the whole history;
the first step extrapolates from rest; a reset starts it again."""

from __future__ import annotations

import numpy as np
import pytest
from acting_terms import with_acting_rate_and_bias

from svgpipe.control.plant import MAX_STEP_PASSES, CoupledPlant
from svgpipe.control.svg import SvgSubsystem
from svgpipe.physics.gust import gust_1cos, gust_H_from_k
from svgpipe.synth.svg_truth import SVG_SCHEDULES, heave_coupled_svg_truth, svg_angle
from svgpipe.synth.truth import SVG_SCHEDULING_FILTER, resolve_truth

TRUTH = resolve_truth("paper-eq14")
REF = TRUTH.reference
DT = 1e-3
HEAVE = heave_coupled_svg_truth()


def _svg(motion: str) -> SvgSubsystem:
    """The heave-coupled truth: p = (z_K, h); ``theta``: the same matrices scheduled on the pitch."""
    return SvgSubsystem(HEAVE.model, SVG_SCHEDULING_FILTER, REF, signals=("z_K(theta_svg)", motion),
                        input=HEAVE.input)


def _forcing(n: int = 400):
    t = np.arange(n) * DT
    ug, ugd = gust_1cos(t, amplitude=7.62, H=gust_H_from_k(0.6, REF), t0=0.02, ref=REF)
    return t, ug, ugd, svg_angle(t, SVG_SCHEDULES["fast_step"])


def _step_all(plant: CoupledPlant, theta, ug, ugd) -> dict[str, list[float]]:
    plant.reset(ug[0], ugd[0])
    out = {k: [v] for k, v in plant.measure().items()}
    for n in range(len(theta) - 1):
        plant.step(theta[n + 1], ug[n + 1], ugd[n + 1])
        for k, v in plant.measure().items():
            out[k].append(v)
    return out


@pytest.mark.parametrize("motion", ["h", "theta"])
def test_stepping_a_motion_scheduled_svg_is_the_batch_fixed_point(motion):
    t, ug, ugd, theta = _forcing()
    plant = CoupledPlant(TRUTH.gust_model, _svg(motion), DT)
    batch = plant.simulate_schedule(theta, ug, ugd)
    stepped = _step_all(plant, theta, ug, ugd)
    for k in ("dCL", "dCM", "h", "theta", "h_dot", "theta_dot"):
        scale = np.max(np.abs(batch[k]))
        assert scale > 0, k
        assert np.max(np.abs(np.array(stepped[k]) - batch[k])) <= 1e-9 * scale, k
    assert plant.svg.motion == pytest.approx((stepped["h"][-1], stepped["theta"][-1]), rel=1e-12, abs=1e-18)
    # the motion matters: the same angles with the model scheduled on nothing but z_K give other loads
    uncoupled = CoupledPlant(TRUTH.gust_model, SvgSubsystem(TRUTH.lpv, SVG_SCHEDULING_FILTER, REF), DT)
    other = uncoupled.simulate_schedule(theta, ug, ugd)
    assert np.max(np.abs(other["dCL"] - batch["dCL"])) > 1e-4


def test_each_step_takes_a_few_passes_and_a_reset_starts_again(monkeypatch):
    t, ug, ugd, theta = _forcing(200)
    plant = CoupledPlant(TRUTH.gust_model, _svg("h"), DT)
    passes = []
    step = plant.svg.step
    monkeypatch.setattr(plant.svg, "step", lambda *a: passes.append(1) or step(*a))
    first = _step_all(plant, theta, ug, ugd)
    assert len(passes) <= 4 * (len(t) - 1)  # 2-4 passes a step
    assert len(passes) >= len(t) - 1 and MAX_STEP_PASSES == 50
    again = _step_all(plant, theta, ug, ugd)  # reset: at rest, the extrapolation from rest again
    for k in first:
        np.testing.assert_array_equal(first[k], again[k])


def test_the_rom_inputs_at_one_level():
    """rom_inputs: [u_g / u_inf, u_g' / u_inf, dCL_svg, dCM_svg, 0 ..., bias 1] (physics.rom_equations' order)."""
    from svgpipe.control.plant import rom_inputs
    from svgpipe.physics.rom_equations import N_INPUTS

    u = rom_inputs(50.0, 5.0, -20.0, np.array([0.1, -0.02]))
    want = np.zeros(N_INPUTS)
    want[:4] = 0.1, -0.4, 0.1, -0.02
    want[9] = 1.0
    np.testing.assert_array_equal(u, want)


@pytest.mark.parametrize("sharp", [False, True], ids=["Eq.-14 truth", "u_g' and bias terms acting"])
def test_the_plant_resets_to_rest_without_a_gust_by_default(sharp):
    gm = with_acting_rate_and_bias(TRUTH.gust_model) if sharp else TRUTH.gust_model
    svg = SvgSubsystem(TRUTH.lpv, SVG_SCHEDULING_FILTER, REF)
    a, b = CoupledPlant(gm, svg, DT), CoupledPlant(gm, svg, DT)
    a.reset()
    b.reset(0.0, 0.0, gust=None, n_steps=0)
    for plant in (a, b):
        for _ in range(5):
            plant.step(0.3, 2.0, 10.0)
    assert a.measure() == b.measure()
    assert np.array_equal(a.rom.u, b.rom.u) and a.rom.u[0, 0, 9] == 1.0  # the bias input set


def test_the_refusals_name_the_plant():
    import dataclasses

    from svgpipe.control.plant import RomStepper

    with pytest.raises(ValueError, match=r"^a closed-loop plant needs a gust model in mode 'free' or 'clamped', "
                                         r"not 'prescribed'$"):
        RomStepper(dataclasses.replace(TRUTH.gust_model, mode="prescribed"), DT)


@pytest.mark.parametrize("exact", [False, True], ids=["sampled gust", "exact gust"])
def test_stepping_a_model_with_u_g_rate_and_bias_terms_is_coupled_rom_mid_gust(exact):
    """RomStepper against coupled_rom on a record that ends in the middle of the gust, on a model whose u_g' and
    bias terms act: the inputs at reset (bias set), the exact gust's increments over every step of the record."""
    from svgpipe.physics.gust import OneMinusCosGust
    from svgpipe.physics.rom import coupled_rom
    from svgpipe.physics.rom_types import CaseForcing

    gm = with_acting_rate_and_bias(TRUTH.gust_model)
    n = 120
    t = np.arange(n) * DT
    H = float(gust_H_from_k(0.6, REF))
    gust = OneMinusCosGust(7.62, H, 0.02, REF.u_inf)
    assert gust.t_end > t[-1]  # cut mid-gust
    ug, ugd = gust.velocity(t)
    ref = coupled_rom(gm.model.terms, gm.model.coefficients[None],
                      [CaseForcing(t, ug, ugd, gust=gust if exact else None)], structure=gm.structure, ref=REF)
    plant = CoupledPlant(gm, SvgSubsystem(TRUTH.lpv, SVG_SCHEDULING_FILTER, REF), DT)
    plant.reset(ug[0], ugd[0], gust=gust if exact else None, n_steps=n - 1)
    got = {k: [plant.measure()[k]] for k in ("dCL", "dCM", "h", "theta")}
    for i in range(n - 1):
        plant.step(0.0, ug[i + 1], ugd[i + 1])
        for k in got:
            got[k].append(plant.measure()[k])
    for k, values in got.items():
        expected = getattr(ref, k)[0, 0]
        assert np.max(np.abs(np.array(values) - expected)) <= 1e-11 * np.max(np.abs(expected)), k


def test_an_exact_gust_over_no_steps_is_the_sampled_one_and_over_one_step_the_exact_one():
    from svgpipe.physics.gust import OneMinusCosGust

    gm = with_acting_rate_and_bias(TRUTH.gust_model)
    svg = SvgSubsystem(TRUTH.lpv, SVG_SCHEDULING_FILTER, REF)
    gust = OneMinusCosGust(7.62, float(gust_H_from_k(0.6, REF)), 0.0, REF.u_inf)
    ug, ugd = gust.velocity(np.arange(3) * DT)

    def first_step(g, n_steps):
        plant = CoupledPlant(gm, svg, DT)
        plant.reset(ug[0], ugd[0], gust=g, n_steps=n_steps)
        plant.step(0.0, ug[1], ugd[1])
        return plant.measure()

    assert first_step(gust, 0) == first_step(None, 0)
    assert first_step(gust, 1) == first_step(gust, 50)
    assert first_step(gust, 1) != first_step(None, 0)
