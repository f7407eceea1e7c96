"""The ``window: auto`` steady loads of :mod:`svgpipe.ident.signals.steady_loads`, whatever the time grid and
the gust front (issue 33, blind mutant set 2 no. 14: counting the sample AT the gust front t0 in the pre-gust
window -- ``t <= t0`` for ``t < t0`` -- passed every test, because no test put t0 on a sample).

The definition, typed in from the module docstring: "the mean over the samples before its gust front
(t < gust_t0)". The loads are drawn so that every sample at or after the front differs from the pre-gust ones
(a gust load jumps there), and t0 is often exactly one of the samples (the demo's grids start the gust on a
sample)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from svgpipe.ident.signals.steady_loads import CaseLoads, SteadyRule, steady_values


@settings(max_examples=60, deadline=None)
@given(n=st.integers(6, 80), dt=st.floats(1e-4, 1e-2), jitter=st.booleans(), front=st.integers(2, 5),
       on_sample=st.booleans(), offset=st.floats(0.05, 0.95), seed=st.integers(0, 10_000))
def test_the_auto_window_is_exactly_the_samples_before_the_gust_front(n, dt, jitter, front, on_sample, offset,
                                                                      seed):
    rng = np.random.default_rng(seed)
    steps = dt * (1.0 + (rng.uniform(-0.4, 0.4, n - 1) if jitter else np.zeros(n - 1)))
    t = np.concatenate([[0.0], np.cumsum(steps)])
    k = min(front, n - 2)  # index of the first sample at or after the front
    t0 = float(t[k]) if on_sample else float(t[k - 1] + offset * (t[k] - t[k - 1]))
    pre = t < t0  # the definition
    CL = np.where(pre, 0.3 + 1e-3 * rng.standard_normal(n), 5.0 + rng.standard_normal(n))
    CM = np.where(pre, -0.05 + 1e-3 * rng.standard_normal(n), -2.0 + rng.standard_normal(n))
    case = CaseLoads("g1", "gust", t, CL, CM, gust_amplitude=1.0, gust_t0=t0)
    v = steady_values([case], SteadyRule(source="window", window="auto", min_samples=2))["g1"]
    assert v["n"] == int(pre.sum()) == k
    assert v["CL0"] == np.mean(CL[pre]) and v["CM0"] == np.mean(CM[pre])
    assert v["t_range"] == [float(t[0]), float(t[pre][-1])]
    assert v["t_range"][1] < t0  # the gust front sample is never a steady sample
