"""Properties of the grid's criteria (issue 33): every figure recomputed from the formulas typed in here, by loops
over samples, independently of ``svgpipe.ident.sindy.criteria``'s vectorized code; hypothesis varies the data.

Formulas (the module docstring): Eq. 11 ``AIC-hat = w ln(mean_i e_i) + 2 d`` with ``e_i`` the trapezoidal
``int |x - x_hat|^2 dt / int |x|^2 dt``; the effective-sample criteria ``sum_s n_s ln(eps_s + f_s) + P(d_s, n_s)``
with P = 2 d (AIC), 2 d + 2 d (d + 1) / max(n - d - 1, 1) (AICc), d ln n (BIC).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from svgpipe.ident.sindy.criteria import (
    aic_from_errors,
    aic_hat,
    criterion_score,
    criterion_scores,
    delta_aic,
    effective_sample_count,
    reference_samples,
    relative_errors,
    residual_samples,
    resolution_floor,
    state_energies,
    state_relative_errors,
    state_squared_errors,
)
from tests.support.typed_in import rho2_count

FAST = settings(max_examples=25, deadline=None)


def _trapz(y, t):
    """The trapezoidal rule by a loop over the samples."""
    return sum(0.5 * (y[k] + y[k + 1]) * (t[k + 1] - t[k]) for k in range(len(t) - 1))


def _case(seed: int, n: int = 40, n_states: int = 2, uniform: bool = False):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.01 if uniform else np.cumsum(rng.uniform(0.005, 0.02, n))
    x = rng.normal(size=(n, n_states)) + np.linspace(0.5, 1.5, n_states)[None, :]
    xh = x + rng.normal(scale=rng.uniform(0.01, 0.5), size=(n, n_states))
    return t, x, xh


def _joint_error(t, x, xh):
    num = _trapz([sum((x[k, s] - xh[k, s]) ** 2 for s in range(x.shape[1])) for k in range(len(t))], t)
    den = _trapz([sum(x[k, s] ** 2 for s in range(x.shape[1])) for k in range(len(t))], t)
    return num / den


def _state_error(t, x, xh, s):
    num = _trapz([(x[k, s] - xh[k, s]) ** 2 for k in range(len(t))], t)
    return num / _trapz([x[k, s] ** 2 for k in range(len(t))], t)


@FAST
@given(seeds=st.lists(st.integers(0, 10_000), min_size=1, max_size=4), n_states=st.integers(1, 3))
def test_relative_errors_are_the_trapezoidal_energy_ratios_per_case(seeds, n_states):
    cases = [_case(s, n=20 + s % 17, n_states=n_states) for s in seeds]
    ts, xs, xhs = zip(*cases, strict=True)
    got = relative_errors(list(ts), list(xs), list(xhs))
    want = [_joint_error(*c) for c in cases]
    np.testing.assert_allclose(got, want, rtol=1e-12)
    per = relative_errors(list(ts), list(xs), list(xhs), per_state=True)
    want_per = [np.mean([_state_error(*c, s) for s in range(n_states)]) for c in cases]
    np.testing.assert_allclose(per, want_per, rtol=1e-12)
    # the per-state means over cases (the effective-sample criteria's eps_s)
    np.testing.assert_allclose(state_relative_errors(list(ts), list(xs), list(xhs)),
                               [np.mean([_state_error(*c, s) for c in cases]) for s in range(n_states)], rtol=1e-12)
    np.testing.assert_allclose(state_energies(list(ts), list(xs)),
                               [[_trapz(c[1][:, s] ** 2, c[0]) for s in range(n_states)] for c in cases], rtol=1e-12)
    np.testing.assert_allclose(state_squared_errors(list(ts), list(xs), list(xhs)),
                               [[_trapz((c[1][:, s] - c[2][:, s]) ** 2, c[0]) for s in range(n_states)]
                                for c in cases], rtol=1e-12)


def test_a_shared_time_vector_is_used_for_every_case():
    t, x, xh = _case(1)
    _, x2, xh2 = _case(2)
    np.testing.assert_allclose(relative_errors(t, [x, x2], [xh, xh2]),
                               [_joint_error(t, x, xh), _joint_error(t, x2, xh2)])


@FAST
@given(seed=st.integers(0, 10_000), scale=st.floats(1e-3, 1e3), shift=st.floats(-5.0, 5.0))
def test_relative_errors_do_not_change_with_the_load_scale_or_the_time_origin(seed, scale, shift):
    """Metamorphic: the criterion is dimensionless in the loads and the unit of t cancels."""
    t, x, xh = _case(seed)
    e = relative_errors([t], [x], [xh])
    np.testing.assert_allclose(relative_errors([t + shift], [scale * x], [scale * xh]), e, rtol=1e-9)
    np.testing.assert_allclose(relative_errors([t * scale], [x], [xh]), e, rtol=1e-9)


@FAST
@given(errors=st.lists(st.floats(1e-9, 10.0), min_size=1, max_size=6), d=st.integers(0, 30),
       w=st.floats(0.5, 1e4))
def test_eq11_is_w_ln_mean_error_plus_two_d(errors, d, w):
    assert aic_from_errors(errors, d, w) == pytest.approx(w * math.log(sum(errors) / len(errors)) + 2 * d,
                                                          rel=1e-12, abs=1e-9)
    assert aic_from_errors(errors, d) == pytest.approx(2 * math.log(sum(errors) / len(errors)) + 2 * d,
                                                       rel=1e-12, abs=1e-9)
    # one more coefficient costs exactly 2 whatever the weight of the log term
    assert aic_from_errors(errors, d + 1, w) - aic_from_errors(errors, d, w) == pytest.approx(2.0, abs=1e-9)
    assert aic_from_errors([*errors[:-1], np.inf], d, w) == np.inf


def test_aic_hat_and_the_eq11_score_are_eq11_of_the_recomputed_errors():
    cases = [_case(s) for s in (3, 4, 5)]
    ts, xs, xhs = (list(v) for v in zip(*cases, strict=True))
    e = [_joint_error(*c) for c in cases]
    want = 2 * math.log(sum(e) / 3) + 2 * 7
    assert aic_hat(ts, xs, xhs, 7) == pytest.approx(want, rel=1e-12)
    assert criterion_score("eq11", ts, xs, xhs, [3, 4]) == pytest.approx(want, rel=1e-12)
    e_per = [np.mean([_state_error(*c, s) for s in range(2)]) for c in cases]
    assert criterion_score("eq11", ts, xs, xhs, 7, per_state=True, log_weight=50.0) == pytest.approx(
        50.0 * math.log(sum(e_per) / 3) + 14, rel=1e-12)
    diverged = [xhs[0], np.full_like(xhs[1], np.nan), xhs[2]]
    assert aic_hat(ts, xs, diverged, 7) == np.inf


def _penalty(name, d, n):
    if name == "aic-eff":
        return 2 * d
    if name == "aicc-eff":
        return 2 * d + 2 * d * (d + 1) / max(n - d - 1, 1)
    return d * math.log(n)


@FAST
@given(name=st.sampled_from(["aic-eff", "aicc-eff", "bic-eff"]), n_models=st.integers(1, 4),
       n_states=st.integers(1, 2), data=st.data())
def test_effective_sample_criteria_are_the_typed_in_formulas(name, n_models, n_states, data):
    eps = data.draw(st.lists(st.lists(st.floats(1e-8, 1.0), min_size=n_states, max_size=n_states),
                             min_size=n_models, max_size=n_models))
    nn = data.draw(st.lists(st.floats(1.0, 5000.0), min_size=n_states, max_size=n_states))
    floor = data.draw(st.lists(st.floats(0.0, 1e-3), min_size=n_states, max_size=n_states))
    d = data.draw(st.lists(st.lists(st.integers(0, 12), min_size=n_states, max_size=n_states),
                           min_size=n_models, max_size=n_models))
    ref = data.draw(st.lists(st.floats(1.0, 3000.0), min_size=n_states, max_size=n_states))
    stats = np.array([[e, nn, floor] for e in eps])
    got = criterion_scores(name, stats, d, ref)
    want = [sum(ref[s] * math.log(eps[m][s] + floor[s]) + _penalty(name, d[m][s], ref[s]) for s in range(n_states))
            for m in range(n_models)]
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-9)
    # default reference: the sample count of the model with the smallest error in each state (at least 1)
    counts = data.draw(st.lists(st.lists(st.floats(0.5, 5000.0), min_size=n_states, max_size=n_states),
                                min_size=n_models, max_size=n_models))
    stats = np.array([[e, c, floor] for e, c in zip(eps, counts, strict=True)])
    best = [min(range(n_models), key=lambda m, s=s: eps[m][s]) for s in range(n_states)]
    n_ref = [max(1.0, counts[best[s]][s]) for s in range(n_states)]
    np.testing.assert_allclose(criterion_scores(name, stats, d),
                               [sum(n_ref[s] * math.log(eps[m][s] + floor[s]) + _penalty(name, d[m][s], n_ref[s])
                                    for s in range(n_states)) for m in range(n_models)], rtol=1e-10, atol=1e-9)


def test_aicc_penalty_room_is_clipped_at_one_sample():
    stats = np.array([[[0.1], [3.0], [0.0]]])
    # n = 3, d = 5: n - d - 1 = -3 -> 1: 2*5 + 2*5*6/1
    assert criterion_scores("aicc-eff", stats, [[5]], [3.0])[0] == pytest.approx(3 * math.log(0.1) + 10 + 60)
    # n = 10, d = 5: 2*5 + 60/4
    assert criterion_scores("aicc-eff", stats, [[5]], [10.0])[0] == pytest.approx(10 * math.log(0.1) + 10 + 15)


def test_reference_samples_follow_the_best_model_of_each_state():
    stats = np.array([
        [[0.5, 0.01], [100.0, 7.0], [0, 0]],
        [[0.1, 0.20], [30.0, 900.0], [0, 0]],
        [[np.inf, np.inf], [5.0, 5.0], [0, 0]],
    ])
    np.testing.assert_array_equal(reference_samples(stats), [30.0, 7.0])
    np.testing.assert_array_equal(reference_samples(np.array([[[0.1], [0.2], [0.0]]])), [1.0])  # at least 1
    np.testing.assert_array_equal(reference_samples(np.array([[[np.inf], [50.0], [0.0]]])), [1.0])  # none finite
    # a model that diverged scores +inf, the others are finite and keep their order
    scores = criterion_scores("bic-eff", stats, [[1, 1], [2, 2], [0, 0]])
    assert np.isinf(scores[2]) and np.all(np.isfinite(scores[:2]))


def test_terms_of_an_unscored_state_are_refused_and_an_unknown_criterion_named():
    stats = np.array([[[0.1], [50.0], [0.0]]])
    assert np.isfinite(criterion_scores("bic-eff", stats, [[2, 0]])[0])
    with pytest.raises(ValueError, match="not scored"):
        criterion_scores("bic-eff", stats, [[2, 1]])
    with pytest.raises(ValueError, match="unknown criterion 'eq11'"):
        criterion_scores("eq11", stats, [[2]])


def test_one_model_score_uses_its_own_statistics():
    t, x, xh = _case(11, n=200, uniform=True)
    eps = [_state_error(t, x, xh, s) for s in range(2)]
    n = residual_samples([t], [x], [xh])
    f = resolution_floor([t], [x])
    want = sum(n[s] * math.log(eps[s] + f[s]) + 2 * [3, 1][s] for s in range(2))
    assert criterion_score("aic-eff", [t], [x], [xh], [3, 1]) == pytest.approx(want, rel=1e-10)
    ref = [40.0, 60.0]
    want_ref = sum(ref[s] * math.log(eps[s] + f[s]) + [3, 1][s] * math.log(ref[s]) for s in range(2))
    assert criterion_score("bic-eff", [t], [x], [xh], [3, 1], reference=ref) == pytest.approx(want_ref, rel=1e-10)


@FAST
@given(values=st.lists(st.one_of(st.floats(-1e3, 1e3), st.just(np.inf), st.just(np.nan)), min_size=1, max_size=8))
def test_delta_aic_is_the_distance_to_the_smallest_usable_value(values):
    got = delta_aic(values)
    usable = [v for v in values if np.isfinite(v)]
    for v, g in zip(values, got, strict=True):
        if np.isfinite(v):
            assert g == pytest.approx(v - min(usable), abs=1e-9) and g >= 0
        else:
            assert g == np.inf
    if usable:
        assert min(got) == 0.0
    assert list(delta_aic([-np.inf, 3.0, np.inf])) == [0.0, np.inf, np.inf]


@FAST
@given(seed=st.integers(0, 10_000), n=st.integers(8, 120), corr=st.floats(0.0, 0.95))
def test_effective_sample_count_is_the_typed_in_formula(seed, n, corr):
    rng = np.random.default_rng(seed)
    e = rng.normal(size=n)
    r = np.empty(n)
    r[0] = e[0]
    for k in range(1, n):
        r[k] = corr * r[k - 1] + e[k]
    assert effective_sample_count(r) == pytest.approx(rho2_count(list(r)), rel=1e-9)
    assert 1.0 <= effective_sample_count(r) <= n


def test_effective_sample_count_of_white_noise_a_sinusoid_and_zeros():
    rng = np.random.default_rng(0)
    assert effective_sample_count(rng.normal(size=4000)) == pytest.approx(4000, rel=0.1)
    assert effective_sample_count(np.sin(np.linspace(0, 40 * np.pi, 4000))) < 10
    assert effective_sample_count(np.zeros(50)) == 50.0
    # residual_samples sums the counts over cases, per state
    t = np.arange(4000) * 1e-3
    x = np.ones((4000, 2))
    xh = x - np.column_stack([rng.normal(size=4000), np.sin(np.linspace(0, 40 * np.pi, 4000))])
    two = residual_samples([t, t], [x, x], [xh, xh])
    assert two[0] == pytest.approx(2 * effective_sample_count(x[:, 0] - xh[:, 0]))
    assert two[1] == pytest.approx(2 * effective_sample_count(x[:, 1] - xh[:, 1]))
    assert list(residual_samples([t], [x], [np.full_like(x, np.nan)])) == [0.0, 0.0]


def test_resolution_floor_is_the_first_order_hold_error_of_a_sinusoid():
    """f = (dt^2 / 12 RMS(x'') / RMS(x))^2 = (dt^2 omega^2 / 12)^2 for a sinusoid of angular frequency omega."""
    dt, omega = 1e-3, 2 * np.pi * 5.0
    t = np.arange(0, 1.0, dt)
    x = np.column_stack([np.sin(omega * t), 0.3 * np.sin(2 * omega * t)])
    f = resolution_floor(t, [x])
    np.testing.assert_allclose(f, [(dt**2 * omega**2 / 12) ** 2, (dt**2 * (2 * omega) ** 2 / 12) ** 2], rtol=0.02)
    # the mean over cases; a case too short to differentiate counts as 0
    f2 = resolution_floor([t, t[:5]], [x, x[:5]])
    np.testing.assert_allclose(f2, f / 2, rtol=1e-12)


# ----------------------------------------------------------------------------- killing tests of mutmut survivors


def test_bad_input_is_refused_with_its_own_message():
    t, x, xh = _case(1)
    with pytest.raises(ValueError, match=r"^need as many simulations as measurements \(>= 1\): 0 vs 0$"):
        relative_errors([], [], [])
    with pytest.raises(ValueError, match=r"^need as many simulations as measurements \(>= 1\): 2 vs 1$"):
        relative_errors([t, t], [x, x], [xh])
    zero = x.copy()
    zero[:, 1] = 0.0
    with pytest.raises(ValueError, match=r"^case 0: a measured state is identically zero, per-state AIC-hat is "
                                         r"undefined$"):
        relative_errors([t], [zero], [xh], per_state=True)
    with pytest.raises(ValueError, match=r"^case 1: the measured state is identically zero, AIC-hat is undefined$"):
        relative_errors([t, t], [x, np.zeros_like(x)], [xh, xh])
    assert np.isfinite(relative_errors([t], [zero], [xh])[0])  # the joint form needs only some energy


def test_a_diverged_case_is_infinite_and_the_other_cases_still_count():
    cases = [_case(s) for s in (1, 2, 3)]
    ts, xs, xhs = (list(v) for v in zip(*cases, strict=True))
    xhs[0] = np.full_like(xhs[0], np.inf)
    for per_state in (False, True):
        got = relative_errors(ts, xs, xhs, per_state=per_state)
        assert got[0] == np.inf
        want = [_joint_error(*c) if not per_state else np.mean([_state_error(*c, s) for s in range(2)])
                for c in cases[1:]]
        np.testing.assert_allclose(got[1:], want, rtol=1e-12)
