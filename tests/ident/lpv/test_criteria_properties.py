"""Properties of the LPV selection's criteria (issue 33), each against its formula typed in here by loops:
``weight ln(E + floor) + penalty d`` (weight N_eff and the floor for the effective-sample criteria, 2 and no
floor for Eq. 11's forms; penalty ln N_eff for BIC, 2 otherwise; E_cv for the cross-validated ones), the
relative errors e_ko and N_eff = sum n_t / tau."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from svgpipe.ident.lpv.criteria import (
    RATE_SIGNALS,
    case_errors,
    criterion,
    effective_sample_count,
    in_sample_companion,
    integrated_autocorrelation_time,
    residual_series,
    rom_loso_criterion,
)
from svgpipe.ident.lpv.criterion_registry import CRITERIA, CROSS_VALIDATED
from svgpipe.physics.lpv import LpvModel

FAST = settings(max_examples=30, deadline=None)
FORMULAS = {
    "bic-eff": lambda e, cv, d, n, f: n * math.log(e + f) + d * math.log(max(n, 1.0)),
    "aic-eff": lambda e, cv, d, n, f: n * math.log(e + f) + 2 * d,
    "cv": lambda e, cv, d, n, f: n * math.log(cv + f) + 2 * d,
    "eq11": lambda e, cv, d, n, f: 2 * math.log(e) + 2 * d,
    "eq11-cv": lambda e, cv, d, n, f: 2 * math.log(cv) + 2 * d,
}


def test_every_criterion_has_its_formula_here():
    assert set(CRITERIA) == set(FORMULAS)
    assert set(CROSS_VALIDATED) == {"cv", "eq11-cv"}
    assert RATE_SIGNALS == ("|theta_svg'|",)


@FAST
@given(name=st.sampled_from(sorted(FORMULAS)), e=st.floats(1e-9, 1.0), cv=st.floats(1e-9, 1.0),
       d=st.integers(0, 60), n=st.floats(0.2, 1e5), f=st.floats(0.0, 1e-3))
def test_each_criterion_is_its_formula(name, e, cv, d, n, f):
    assert criterion(name, e, cv, d, n, f) == pytest.approx(FORMULAS[name](e, cv, d, n, f), rel=1e-12, abs=1e-9)
    # one more free parameter costs exactly the formula's penalty
    step = criterion(name, e, cv, d + 1, n, f) - criterion(name, e, cv, d, n, f)
    assert step == pytest.approx(math.log(max(n, 1.0)) if name == "bic-eff" else 2.0, rel=1e-9, abs=1e-9)


@FAST
@given(name=st.sampled_from(sorted(FORMULAS)), e=st.floats(1e-9, 1.0), d=st.integers(0, 60))
def test_the_error_a_criterion_does_not_use_never_matters(name, e, d):
    """Metamorphic: an in-sample criterion ignores E_cv (even when it is infinite), a cross-validated one E."""
    if name in CROSS_VALIDATED:
        assert criterion(name, np.inf, e, d, 300.0, 1e-6) == criterion(name, 0.5, e, d, 300.0, 1e-6)
        assert criterion(name, e, np.inf, d, 300.0, 1e-6) == np.inf
    else:
        assert criterion(name, e, np.inf, d, 300.0, 1e-6) == criterion(name, e, 0.5, d, 300.0, 1e-6)
        assert criterion(name, np.inf, e, d, 300.0, 1e-6) == np.inf
    assert criterion(name, np.nan, np.nan, d, 300.0, 1e-6) == np.inf


@FAST
@given(e=st.floats(1e-9, 1.0), d=st.integers(0, 60), n=st.floats(0.2, 1e5), f=st.floats(0.0, 1e-3))
def test_rom_loso_criterion_is_bic_eff_of_the_held_out_error(e, d, n, f):
    assert rom_loso_criterion(e, d, n, f) == pytest.approx(FORMULAS["bic-eff"](e, None, d, n, f), rel=1e-12, abs=1e-9)
    assert rom_loso_criterion(e, d, n, f) == pytest.approx(criterion("bic-eff", e, np.nan, d, n, f), rel=1e-12,
                                                           abs=1e-9)


def test_the_floor_defaults_to_none():
    assert criterion("bic-eff", 1e-3, np.nan, 4, 300.0) == criterion("bic-eff", 1e-3, np.nan, 4, 300.0, 0.0)


def test_in_sample_companions():
    assert [in_sample_companion(c) for c in CRITERIA] == ["bic-eff", "aic-eff", "aic-eff", "eq11", "eq11"]


def _static_model(d0, d1):
    """y = (D0 + p D1) u at every sample: a one-state model whose state never reaches the output."""
    return LpvModel([[-1.0]], [[0.0]], [[0.0]], [[0.0]], [[0.0], [0.0]], [[0.0], [0.0]],
                    np.reshape(d0, (2, 1)), np.reshape(d1, (2, 1)))


@FAST
@given(seed=st.integers(0, 10_000), n_cases=st.integers(1, 3), with_offset=st.booleans())
def test_case_errors_are_the_recomputed_relative_errors_per_case_and_output(seed, n_cases, with_offset):
    rng = np.random.default_rng(seed)
    d0, d1 = rng.normal(size=2), rng.normal(size=2)
    model = _static_model(d0, d1)
    offset = rng.normal(size=2) * 0.1 if with_offset else None
    cases, want = [], []
    for _ in range(n_cases):
        n = int(rng.integers(10, 40))
        t = np.cumsum(rng.uniform(1e-3, 2e-3, n)) - 1e-3
        p, u = rng.uniform(0, 1, n), rng.normal(size=n)
        y = rng.normal(size=(n, 2))
        cases.append((t, p, u, y))
        row = []
        for o in range(2):
            c = 0.0 if offset is None else offset[o]
            yh = [(d0[o] + p[k] * d1[o]) * u[k] + c for k in range(n)]
            row.append(sum((yh[k] - y[k, o]) ** 2 for k in range(n)) / sum(y[k, o] ** 2 for k in range(n)))
        want.append(row)
    got = case_errors(model, cases, offset)
    np.testing.assert_allclose(got, want, rtol=1e-9)
    res = residual_series(model, cases, offset)
    for (_, p, u, y), r in zip(cases, res, strict=True):
        c = 0.0 if offset is None else offset
        np.testing.assert_allclose(r, y - (d0[None, :] + p[:, None] * d1[None, :]) * u[:, None] - c, atol=1e-12)


def test_a_diverging_candidate_has_an_infinite_error():
    model = LpvModel([[1e4]], [[0.0]], [[1.0]], [[0.0]], [[1.0], [1.0]], [[0.0], [0.0]], [[0.0], [0.0]],
                     [[0.0], [0.0]])
    t = np.linspace(0, 1.0, 200)
    err = case_errors(model, [(t, np.zeros(200), np.ones(200), np.ones((200, 2)))])
    assert np.all(np.isinf(err))


def _tau(e, window=5.0):
    """tau = 1 + 2 sum_{k=1..M} rho_k (about the mean), M the smallest lag with M >= window tau(M); >= 1."""
    n = len(e)
    m = sum(e) / n
    c = [v - m for v in e]
    var = sum(v * v for v in c)
    acc, tau = 0.0, None
    for k in range(1, n):
        acc += sum(c[j] * c[j + k] for j in range(n - k)) / var
        tau_k = 1 + 2 * acc
        if k >= window * tau_k:
            tau = tau_k
            break
    tau = tau_k if tau is None else tau
    return max(tau, 1.0)


@FAST
@given(seed=st.integers(0, 10_000), n=st.integers(5, 100), corr=st.floats(0.0, 0.95),
       scale=st.sampled_from([1e-4, 1.0, 30.0]))
def test_integrated_autocorrelation_time_is_the_typed_in_formula(seed, n, corr, scale):
    """Any amplitude (residuals of relative size 1e-4 are the rule): tau does not depend on it."""
    rng = np.random.default_rng(seed)
    e = scale * rng.normal(size=n)
    for k in range(1, n):
        e[k] += corr * e[k - 1]
    assert integrated_autocorrelation_time(e) == pytest.approx(_tau(list(e)), rel=1e-9)
    # the sample count sums n_t / tau over cases and outputs
    r = np.column_stack([e, e[::-1] ** 2])
    want = n / _tau(list(e)) + n / _tau(list(e[::-1] ** 2)) + n / _tau(list(e))
    assert effective_sample_count([r, e]) == pytest.approx(want, rel=1e-9)


def test_white_noise_counts_every_sample_and_a_constant_counts_once_per_sample():
    rng = np.random.default_rng(1)
    assert effective_sample_count([rng.normal(size=(3000, 2))]) == pytest.approx(6000, rel=0.1)
    assert integrated_autocorrelation_time(np.ones(50)) == 1.0
    assert integrated_autocorrelation_time(np.array([1.0, 2.0])) == 1.0
    # a small smooth residual is as correlated as a large one
    smooth = np.sin(np.linspace(0, 3 * np.pi, 400))
    assert integrated_autocorrelation_time(1e-3 * smooth) == pytest.approx(integrated_autocorrelation_time(smooth))
    assert integrated_autocorrelation_time(1e-3 * smooth) > 10
    assert effective_sample_count([np.sin(np.linspace(0, 2 * np.pi, 3000))]) < 300
