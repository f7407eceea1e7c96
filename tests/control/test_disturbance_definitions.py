"""The turbulence disturbance against control/disturbance.py's docstrings, typed in here (issue 33; mutmut on
control/disturbance.py): the documented defaults and limits, the label, the gust-spec interface, the record on
duration + PAD s (ceil(length / dt) + 1 samples, read-only in its cache) whatever length is asked, the time step
from the grid, one- and two-sample grids, and the refusal of a grid longer than the record."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from svgpipe.control.disturbance import PAD, TurbulenceSpec, _record, ramp_window
from svgpipe.synth.truth import resolve_truth

REF = resolve_truth("paper-eq14").reference


def test_the_documented_defaults():
    spec = TurbulenceSpec("dryden", 1.5, 150.0)
    assert (spec.duration, spec.seed, spec.ramp, spec.warmup, spec.name, spec.sign, spec.tail) == (
        60.0, 0, 1.0, 2.0, "", 1, 0.0)
    assert math.isnan(spec.k)
    assert spec.amplitude == 1.5 and spec.t_end(REF) == 60.0 and spec.exact(REF) is None
    assert spec.label == "dryden-1.5-s0"
    assert TurbulenceSpec("von-karman", 0.912345, 762.0, seed=4, name="moderate").label == "moderate-0.912-s4"


@pytest.mark.parametrize(("duration", "warmup", "ramp"), [(5.0, 2.0, 2.0), (5.0, 0.0, 0.0), (2.0001, 2.0, 1.0)])
def test_the_limits_accept_their_boundaries(duration, warmup, ramp):
    TurbulenceSpec("dryden", 1.0, 150.0, duration=duration, warmup=warmup, ramp=ramp)


@pytest.mark.parametrize(("duration", "warmup", "ramp"), [(2.0, 2.0, 1.0), (5.0, 1.0, 1.5), (5.0, 2.0, -0.1)])
def test_the_limits_refuse_what_breaks_them_naming_the_three(duration, warmup, ramp):
    want = f"turbulence needs duration > warmup >= ramp >= 0, got {duration}, {warmup}, {ramp}"
    with pytest.raises(ValueError, match="^" + re.escape(want) + "$"):
        TurbulenceSpec("dryden", 1.0, 150.0, duration=duration, warmup=warmup, ramp=ramp)


def test_a_spec_is_a_value_and_its_record_is_made_once_per_time_step():
    import dataclasses

    spec = TurbulenceSpec("dryden", 1.5, 150.0, duration=3.0, seed=2)
    with pytest.raises(dataclasses.FrozenInstanceError):
        spec.sigma = 2.0  # type: ignore[misc]
    assert PAD == 10.0
    a = _record(spec.model(REF), 2, 5e-3, 3.0 + PAD)
    assert _record(spec.model(REF), 2, 5e-3, 3.0 + PAD) is a  # cached: every controller sees the same samples


def test_the_record_covers_duration_plus_pad_and_is_read_only():
    spec = TurbulenceSpec("dryden", 1.5, 150.0, duration=3.0, ramp=0.5, warmup=1.0, seed=2)
    dt = 5e-3
    record = _record(spec.model(REF), 2, dt, 3.0 + PAD)
    assert len(record) == math.ceil((3.0 + PAD) / dt) + 1
    assert not record.flags.writeable
    with pytest.raises(ValueError):
        record[0] = 1.0
    n = len(record)
    t = np.arange(n) * dt
    u, du = spec.signal(t, REF)  # the whole record may be asked for
    np.testing.assert_array_equal(u, record * ramp_window(t, 0.5))
    np.testing.assert_allclose(du, np.gradient(u, dt))
    longer = np.arange(n + 1) * dt
    want = f"turbulence asked for {(n + 1) * dt:.3g} s, generated {n * dt:.3g} s"
    with pytest.raises(ValueError, match="^" + re.escape(want) + "$"):
        spec.signal(longer, REF)


def test_short_grids_take_their_time_step_from_the_grid():
    """Two samples: dt = t[1] - t[0] (the record of that step), u' their difference; one sample: u_g and u_g'
    one zero each (the fade-in starts at zero)."""
    spec = TurbulenceSpec("dryden", 1.5, 150.0, duration=3.0, ramp=0.0, warmup=1.0, seed=5)
    dt = 5e-3
    full_u, _ = spec.signal(np.arange(100) * dt, REF)
    u2, du2 = spec.signal(np.array([0.0, dt]), REF)
    np.testing.assert_array_equal(u2, full_u[:2])
    np.testing.assert_allclose(du2, [(u2[1] - u2[0]) / dt] * 2, rtol=1e-12)
    u1, du1 = TurbulenceSpec("dryden", 1.5, 150.0, duration=3.0, seed=5).signal(np.array([0.0]), REF)
    assert u1.shape == du1.shape == (1,) and u1[0] == 0.0 and du1[0] == 0.0
