"""Time bases: step joins, uniform detection under print jitter, resampling against closed forms."""

from __future__ import annotations

import numpy as np
import pytest

from svgpipe.io.timebase import auto_dt, join_steps, regular_time, resample


def test_join_steps():
    common, rows = join_steps([np.array([1, 2, 3, 5, 8]), np.array([2, 3, 4, 5]), np.array([0, 2, 5, 9])])
    assert common.tolist() == [2, 5]
    assert [r.tolist() for r in rows] == [[1, 3], [0, 3], [1, 2]]


def test_uniform_with_7_digit_jitter_is_rebuilt_from_steps():
    steps = np.arange(20341, 21341)
    dt = 1.0004e-3  # not a multiple of the 1e-5 print resolution near t = 20 s
    t_true = 20.34000076293945 + (steps - steps[0]) * dt
    t_printed = np.array([float(f"{v:.7g}") for v in t_true])
    assert np.ptp(np.diff(t_printed)) > 5e-6  # the 0.00099 / 0.00101 jitter is really there
    tb = regular_time(t_printed, steps)
    assert tb.uniform and tb.dt == pytest.approx(dt, rel=1e-5)
    np.testing.assert_allclose(tb.t, t_true, rtol=0, atol=2e-6)  # within the 5e-6 print rounding
    assert np.abs(tb.t - t_true).max() < np.abs(t_printed - t_true).max()


def test_non_uniform_detected_and_auto_dt_is_finest():
    t = np.concatenate([np.arange(0, 50) * 0.1, 5.0 + np.arange(1, 101) * 0.01])
    tb = regular_time(t, np.arange(len(t)))
    assert not tb.uniform
    assert auto_dt(t) == 0.01


def test_missing_steps_are_not_uniform():
    steps = np.array([1, 2, 3, 5, 6])
    assert not regular_time(steps * 0.1, steps).uniform


@pytest.mark.parametrize("method", ["cubic", "pchip", "akima", "linear"])
def test_resample_reproduces_a_line_exactly(method):
    t = np.sort(np.concatenate([np.linspace(0, 1, 7), [0.33, 0.71]]))
    y = np.column_stack([2 * t + 1, -t])
    tn, yn = resample(t, y, 0.1, method)
    np.testing.assert_allclose(tn, np.arange(11) * 0.1, atol=1e-15)
    np.testing.assert_allclose(yn, np.column_stack([2 * tn + 1, -tn]), atol=1e-12)


def test_cubic_resample_accuracy_on_smooth_signal():
    t = np.concatenate([np.arange(0, 1, 0.02), 1 + np.arange(0, 101) * 0.01])
    tn, yn = resample(t, np.sin(3 * t)[:, None], 0.01, "cubic")
    np.testing.assert_allclose(yn[:, 0], np.sin(3 * tn), atol=2e-6)
