"""The control stage's ``turbulence`` defaults are the ones the README states (its "A key left out takes its
default" paragraph, typed in here from the README, not from the code): a user reads them there."""

from __future__ import annotations

from svgpipe.stages.control import TurbulenceParams

PERFECT = {"distance": None, "noise_std": 0.0, "delay": 0.0, "bandwidth": None, "seed": 0}


def test_the_turbulence_defaults_are_the_readmes():
    t = TurbulenceParams()
    assert t.spectrum == "von-karman"
    assert t.intensities == ["moderate"]
    assert t.altitude == 150.0 and t.scale_length is None
    assert t.duration == 10.0
    assert t.seeds == [0]
    assert t.controllers == ["open-loop", "lqr", "mpc"]
    assert t.dt is None
    sensors = [p.model_dump() for p in t.preview_study]
    assert sensors == [{**PERFECT, "noise_std": 0.5, "delay": 0.05, "bandwidth": 10.0},
                       {**PERFECT, "noise_std": 1.0}, {**PERFECT, "delay": 0.2}, {**PERFECT, "delay": 0.5}]


def test_a_sensor_key_left_out_is_the_perfect_sensors():
    (only_delay,) = TurbulenceParams(preview_study=[{"delay": 0.3}]).preview_study
    assert only_delay.model_dump() == {**PERFECT, "delay": 0.3}
