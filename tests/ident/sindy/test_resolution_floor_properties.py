"""The resolution floor, the per-state helpers and the effective sample count of the grid's criteria at their edges
(issue 33; the mutmut survivors of ``svgpipe.ident.sindy.criteria`` left by test_criteria_properties.py).

``resolution_floor``: per state, the mean over cases of ``delta^2``, ``delta = dt^2 / 12 RMS(x'') / RMS(x)``, x''
the 11-sample cubic Savitzky-Golay second derivative (the module docstring). The derivative is typed in here as
what a Savitzky-Golay filter is -- at each sample the least-squares cubic through the 11 samples around it (the
first / last 11 at the ends, scipy's ``mode="interp"``), differentiated twice -- by ``np.polyfit`` per window.
Cases shorter than 11 samples, or whose time does not advance, count as 0; a state identically zero has floor 0.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import Phase, given, settings
from hypothesis import strategies as st

from svgpipe.ident.sindy.criteria import (
    effective_sample_count,
    resolution_floor,
    state_energies,
    state_relative_errors,
    state_squared_errors,
)
from tests.support.typed_in import rho2_count

NO_SHRINK = (Phase.explicit, Phase.reuse, Phase.generate)  # a failure reported at once: mutmut runs these per mutant
FAST = settings(max_examples=20, deadline=None, phases=NO_SHRINK)


def _cubic_window_second_derivative(x: np.ndarray, dt: float) -> np.ndarray:
    n = len(x)
    s = np.arange(n) * dt
    out = np.empty(n)
    for k in range(n):
        lo = min(max(k - 5, 0), n - 11)
        c = np.polyfit(s[lo : lo + 11] - s[k], x[lo : lo + 11], 3)  # c[0] s^3 + c[1] s^2 + ...
        out[k] = 2.0 * c[1]
    return out


def _typed_in_floor(cases: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    per_case = []
    for t, x in cases:
        x = x.reshape(len(t), -1)
        dt = (t[-1] - t[0]) / (len(t) - 1) if len(t) > 1 else 0.0
        if len(t) < 11 or not dt > 0:
            per_case.append(np.zeros(x.shape[1]))
            continue
        row = []
        for s in range(x.shape[1]):
            rms = np.sqrt(np.mean(x[:, s] ** 2))
            xdd = _cubic_window_second_derivative(x[:, s], dt)
            row.append((dt**2 / 12 * np.sqrt(np.mean(xdd**2)) / rms) ** 2 if rms > 0 else 0.0)
        per_case.append(np.array(row))
    return np.mean(per_case, axis=0)


def _coarse_case(seed: int, n: int, t0: float = 0.0):
    """A coarsely sampled signal (omega dt 0.3-0.6), where a cubic and a quartic fit differ, on a jittered grid."""
    rng = np.random.default_rng(seed)
    dt = 0.01
    t = t0 + np.arange(n) * dt + rng.uniform(-0.2, 0.2, n) * dt
    t.sort()
    w = rng.uniform(30, 60, 2)
    x = np.column_stack([np.sin(w[0] * t) + 0.3 * np.cos(2.1 * w[0] * t), 0.2 * np.sin(w[1] * t + 1.0) + 0.05])
    return t, x


@FAST
@given(seed=st.integers(0, 10_000), lengths=st.lists(st.integers(5, 60), min_size=1, max_size=4),
       t0=st.floats(-5.0, 5.0))
def test_the_floor_is_its_formula_typed_in_for_any_cases(seed, lengths, t0):
    """Cases of any length (11 samples the shortest that counts), on jittered grids, at any time origin (also
    negative: only the step matters)."""
    cases = [_coarse_case(seed + k, n, t0 + k) for k, n in enumerate(lengths)]
    got = resolution_floor([t for t, _ in cases], [x for _, x in cases])
    np.testing.assert_allclose(got, _typed_in_floor(cases), rtol=1e-7, atol=1e-300)


def test_an_11_sample_case_counts_and_a_10_sample_case_does_not():
    t, x = _coarse_case(3, 11)
    assert np.all(resolution_floor(t, [x]) > 0)
    np.testing.assert_allclose(resolution_floor(t, [x]), _typed_in_floor([(t, x)]), rtol=1e-7)
    np.testing.assert_array_equal(resolution_floor(t[:10], [x[:10]]), [0.0, 0.0])


def test_a_short_case_counts_as_zero_and_the_later_cases_still_count():
    short, long1, long2 = _coarse_case(1, 6), _coarse_case(2, 40), _coarse_case(4, 30)
    got = resolution_floor([short[0], long1[0], long2[0]], [short[1], long1[1], long2[1]])
    want = (resolution_floor(long1[0], [long1[1]]) + resolution_floor(long2[0], [long2[1]])) / 3
    np.testing.assert_allclose(got, want, rtol=1e-12)
    assert np.all(got > 0)


def test_a_grid_that_does_not_advance_and_a_zero_state_give_floor_zero():
    t, x = _coarse_case(5, 30)
    frozen = np.full(30, 2.0)  # every sample at the same time: no step to resolve
    np.testing.assert_array_equal(resolution_floor(frozen, [x]), [0.0, 0.0])
    z = x.copy()
    z[:, 1] = 0.0
    got = resolution_floor(t, [z])
    assert got[1] == 0.0 and np.isfinite(got).all()
    assert got[0] == pytest.approx(resolution_floor(t, [x])[0], rel=1e-12)


# ------------------------------------------------------------------ the per-state helpers' input checks


def test_the_per_state_helpers_refuse_bad_input_with_their_own_messages():
    t, x = _coarse_case(7, 30)
    xh = x + 0.01
    for fn, args in ((state_squared_errors, ([], [], [])), (state_relative_errors, ([], [], []))):
        with pytest.raises(ValueError, match=r"^need as many simulations as measurements \(>= 1\): 0 vs 0$"):
            fn(*args)
    with pytest.raises(ValueError, match=r"^need as many simulations as measurements \(>= 1\): 2 vs 1$"):
        state_squared_errors([t, t], [x, x], [xh])
    with pytest.raises(ValueError, match=r"^need as many simulations as measurements \(>= 1\): 0 vs 0$"):
        state_energies(t, [])
    z = x.copy()
    z[:, 0] = 0.0
    msg = r"^case 1: a measured state is identically zero, the criterion is undefined$"
    with pytest.raises(ValueError, match=msg):
        state_energies([t, t], [x, z])
    with pytest.raises(ValueError, match=msg):
        state_relative_errors([t, t], [x, z], [xh, xh])
    e = state_energies([t, t], [x, x])
    np.testing.assert_allclose(e[0], np.trapezoid(x**2, t, axis=0), rtol=1e-12)


# ------------------------------------------------------------------ effective sample count: any size, any scale


@pytest.mark.parametrize("r", [[1.0, 1.0], [3.0, -1.0], [0.2, 0.1], [1.0, 2.0, 3.0], [5e-3, -2e-3, 4e-3, 1e-3]])
def test_two_and_three_samples_are_counted_by_the_formula(r):
    """n = 2: rho_1 = x0 x1 / (x0^2 + x1^2), no lag meets Sokal's window, so N = 2 / (1 + 2 rho_1^2)."""
    assert effective_sample_count(np.array(r)) == pytest.approx(rho2_count(r), rel=1e-12)
    if len(r) == 2:
        rho1 = r[0] * r[1] / (r[0] ** 2 + r[1] ** 2)
        assert effective_sample_count(np.array(r)) == pytest.approx(2 / (1 + 2 * rho1**2), rel=1e-12)


@FAST
@given(seed=st.integers(0, 10_000), n=st.integers(4, 80), log_scale=st.floats(-6, 6))
def test_the_count_does_not_depend_on_the_residual_scale(seed, n, log_scale):
    """Metamorphic: a residual of amplitude 1e-6 (a clean fit) is as correlated as the same curve at 1e6."""
    r = np.cumsum(np.random.default_rng(seed).normal(size=n))
    r -= 0.5 * r.mean()
    assert effective_sample_count(10.0**log_scale * r) == pytest.approx(rho2_count(list(r)), rel=1e-9)


def test_a_one_sample_case_counts_as_zero_without_a_numerical_warning():
    """The grid turns numerical RuntimeWarnings into run warnings (ident.numerical_warnings): a case too short to
    have a time step must not divide by zero to find out."""
    import warnings

    t, x = _coarse_case(8, 30)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        got = resolution_floor([t[:1], t], [x[:1], x])
    np.testing.assert_allclose(got, resolution_floor(t, [x]) / 2, rtol=1e-12)


def test_a_diverged_case_has_infinite_squared_errors_in_every_state():
    t, x = _coarse_case(9, 30)
    got = state_squared_errors([t, t], [x, x], [x + 0.1, np.full_like(x, np.nan)])
    assert got.shape == (2, 2) and np.isposinf(got[1]).all()
    np.testing.assert_allclose(got[0], np.trapezoid(np.full_like(x, 0.01), t, axis=0), rtol=1e-12)


def test_the_reference_samples_are_those_of_the_smallest_finite_error():
    """A NaN or infinite error is never the smallest; the samples of the model that has it are not used."""
    from svgpipe.ident.sindy.criteria import reference_samples

    stats = np.array([[[np.nan, 0.5], [90.0, 80.0], [0.0, 0.0]],
                      [[0.2, np.inf], [40.0, 70.0], [0.0, 0.0]],
                      [[0.3, 0.4], [30.0, 20.0], [0.0, 0.0]]])
    np.testing.assert_array_equal(reference_samples(stats), [40.0, 20.0])
    stats[:, 0] = np.inf
    np.testing.assert_array_equal(reference_samples(stats), [1.0, 1.0])
