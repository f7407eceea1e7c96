"""The robustness study's plants against control/robustness.py's docstring, typed in here (issue 33; mutmut on
control/robustness.py): the ten plant changes by name and factor, the sensor noise per signal, and ``perturbed``
scaling exactly what it says -- both modes' frequencies, both damping ratios, every output matrix of the SVG
model -- and nothing else."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from svgpipe.control.robustness import PERTURBATIONS, SENSOR_NOISE, Perturbation, perturbed
from svgpipe.control.svg import SvgSubsystem
from svgpipe.synth.truth import SVG_SCHEDULING_FILTER, resolve_truth

TRUTH = resolve_truth("paper-eq14")
SVG = SvgSubsystem(TRUTH.lpv, SVG_SCHEDULING_FILTER, TRUTH.reference)

DOCUMENTED = {  # name: (frequency, damping, svg_gain, noise)
    "nominal": (1.0, 1.0, 1.0, False),
    "freq-10%": (0.9, 1.0, 1.0, False), "freq+10%": (1.1, 1.0, 1.0, False),
    "damping-10%": (1.0, 0.9, 1.0, False), "damping+10%": (1.0, 1.1, 1.0, False),
    "svg-gain-20%": (1.0, 1.0, 0.8, False), "svg-gain+20%": (1.0, 1.0, 1.2, False),
    "noise": (1.0, 1.0, 1.0, True),
    "all-low": (0.9, 0.9, 0.8, True), "all-high": (1.1, 1.1, 1.2, True),
}


def test_the_ten_plant_changes_are_the_documented_ones():
    got = {p.name: (p.frequency, p.damping, p.svg_gain, p.noise) for p in PERTURBATIONS}
    assert got == DOCUMENTED
    assert [p.name for p in PERTURBATIONS][0] == "nominal"
    assert Perturbation("x") == Perturbation("x", 1.0, 1.0, 1.0, False)  # the defaults change nothing
    with pytest.raises(dataclasses.FrozenInstanceError):  # a value: a study's case cannot be changed under it
        PERTURBATIONS[0].frequency = 2.0  # type: ignore[misc]


def test_the_sensor_noise_is_the_documented_one():
    assert SENSOR_NOISE == {"dCL": 0.005, "dCM": 0.002, "h": 1e-3, "theta": 1e-3, "h_dot": 0.01, "theta_dot": 0.01}


@pytest.mark.parametrize("p", [Perturbation("x", frequency=1.1, damping=0.9, svg_gain=0.8, noise=True),
                               Perturbation("y", frequency=0.7, damping=1.3, svg_gain=1.5)])
def test_perturbed_scales_exactly_what_it_says(p):
    gust, svg, noise = perturbed(TRUTH.gust_model, SVG, p)
    st0, st = TRUTH.gust_model.structure, gust.structure
    assert st.omega_h == st0.omega_h * p.frequency and st.omega_theta == st0.omega_theta * p.frequency
    assert st.zeta_h == st0.zeta_h * p.damping and st.zeta_theta == st0.zeta_theta * p.damping
    untouched = {"omega_h", "omega_theta", "zeta_h", "zeta_theta"}
    for f in dataclasses.fields(st0):
        if f.name not in untouched:
            assert getattr(st, f.name) == getattr(st0, f.name), f.name
    assert gust.model is TRUTH.gust_model.model and gust.reference == TRUTH.gust_model.reference
    m0, m = SVG.multi, svg.multi
    for name in ("C0", "Cp", "D0", "Dp"):
        np.testing.assert_array_equal(getattr(m, name), p.svg_gain * getattr(m0, name))
    for name in ("A0", "Ap", "B0", "Bp"):
        np.testing.assert_array_equal(getattr(m, name), getattr(m0, name))
    assert (svg.kuessner, svg.ref, svg.signals, svg.input) == (SVG.kuessner, SVG.ref, SVG.signals, SVG.input)
    if p.noise:
        assert noise == SENSOR_NOISE and noise is not SENSOR_NOISE  # a copy: the caller may change it
    else:
        assert noise is None
