"""The preview sensor (control/preview.py) against its module docstring typed in as a loop, whatever the gust,
the distance, the delay, the low-pass and the length of the run (issue 33; mutmut on control/preview.py): at
level n the sensor takes m_n = LP[u_g(t_n + d / u_inf) + noise_n]; the preview of t_n + j dt is the sample of
t_n + j dt - d / u_inf if it has arrived (``delay`` s after it was taken), else the newest that has; a sample
that shows a gust not after t_n gives the leading-edge measurement u_g(t_n) instead; before the first sample,
the steady state (0). Runs longer than the sensor's first buffer (1,024 samples) included. And metamorphically:
the noise is additive (the same seed on two different gusts gives the same difference), seeded and restarted by
``reset``."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from svgpipe.control.preview import PreviewSensor, SensedController, with_sensor
from svgpipe.models.controller_file import PreviewSettings


def typed_in(u: np.ndarray, lead: int, lag: int, a: float, n_out: int, noise: np.ndarray) -> list[np.ndarray]:
    """The docstring's previews at every level for the true leading-edge gust u (one sample per level, held
    past its end) and the noise samples ``noise`` (already scaled)."""
    def true(i: int) -> float:
        return float(u[min(i, len(u) - 1)])

    samples: list[float] = []
    out = []
    for n in range(len(u)):
        raw = true(n + lead) + noise[n]
        samples.append(raw if not samples else a * samples[-1] + (1 - a) * raw)
        prev = np.empty(n_out)
        for j in range(n_out):
            k = min(n + j - lead, n - lag)  # wanted sample, or the newest that has arrived
            if k + lead <= n:
                prev[j] = true(n)  # not ahead of now: the leading-edge measurement
            elif k < 0:
                prev[j] = 0.0  # before the sensor's first sample: steady state
            else:
                prev[j] = samples[k]
        out.append(prev)
    return out


def flown(sensor: PreviewSensor, u: np.ndarray, n_out: int) -> list[np.ndarray]:
    """The sensor over the gust u: at level n it is given the true gust from t_n on (its window)."""
    w = sensor.window
    padded = np.concatenate([u, np.full(w, u[-1])])
    return [sensor.preview(padded[n:n + w], n_out) for n in range(len(u))]


@settings(max_examples=25, deadline=None)
@given(lead=st.integers(0, 40), lag=st.integers(0, 50), bandwidth=st.one_of(st.none(), st.floats(1.0, 200.0)),
       n_levels=st.integers(1, 90), n_out=st.integers(1, 60), seed=st.integers(0, 2**16))
def test_the_preview_is_the_docstring_at_every_level(lead, lag, bandwidth, n_levels, n_out, seed):
    dt, u_inf = 1e-3, 50.0
    rng = np.random.default_rng(seed)
    u = np.cumsum(rng.normal(size=n_levels)) + 1.0  # a random walk: every sample different, non-zero
    p = PreviewSettings(delay=lag * dt, bandwidth=bandwidth)
    sensor = PreviewSensor(p, lead * u_inf * dt, u_inf, dt)
    assert (sensor.lead, sensor.lag, sensor.window) == (lead, lag, lead + 1)
    a = 0.0 if bandwidth is None else math.exp(-2 * math.pi * bandwidth * dt)
    want = typed_in(u, lead, lag, a, n_out, np.zeros(n_levels))
    got = flown(sensor, u, n_out)
    for n in range(n_levels):
        np.testing.assert_allclose(got[n], want[n], rtol=1e-12, atol=1e-12, err_msg=f"level {n}")


def test_a_run_longer_than_the_first_buffer_keeps_every_sample():
    """2,500 levels (the buffer grows twice), 700 steps of lead: the last previews are still the true gust."""
    dt, u_inf, lead = 1e-3, 50.0, 700
    u = np.sin(np.arange(2500) * 0.01) + 0.001 * np.arange(2500)
    sensor = PreviewSensor(PreviewSettings(delay=3 * dt), lead * u_inf * dt, u_inf, dt)
    got = flown(sensor, u, lead + 5)
    want = typed_in(u, lead, 3, 0.0, lead + 5, np.zeros(len(u)))
    for n in (0, 1, 5, 699, 700, 1023, 1024, 1025, 2047, 2048, 2300, 2499):
        np.testing.assert_allclose(got[n], want[n], rtol=1e-12, atol=1e-12, err_msg=f"level {n}")


def test_the_first_sensor_sample_is_in_the_preview_before_the_gust_reaches_the_wing():
    """With a lead of 10 steps, at level 3 the preview of t_10 .. t_13 is the sensor's samples 0..3 (the gust of
    t_10 .. t_13 as the sensor saw it), the preview of t_4 .. t_9 is the steady state."""
    dt, u_inf = 1e-3, 50.0
    u = np.arange(1.0, 40.0)
    sensor = PreviewSensor(PreviewSettings(), 10 * u_inf * dt, u_inf, dt)
    prev = flown(sensor, u, 15)[3]
    assert prev[0] == u[3]
    assert np.all(prev[1:7] == 0.0)
    assert np.array_equal(prev[7:11], u[10:14])
    assert np.all(prev[11:] == u[13])  # past the newest sample: held


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**16), noise_std=st.floats(0.05, 2.0), lag=st.integers(0, 8),
       bandwidth=st.one_of(st.none(), st.floats(5.0, 100.0)))
def test_the_noise_is_additive_seeded_and_restarted_by_reset(seed, noise_std, lag, bandwidth):
    dt, u_inf, lead, n_levels = 1e-3, 50.0, 12, 60
    p = PreviewSettings(noise_std=noise_std, delay=lag * dt, bandwidth=bandwidth, seed=seed)
    quiet = PreviewSettings(delay=lag * dt, bandwidth=bandwidth)
    u1 = np.linspace(0.0, 3.0, n_levels)
    u2 = np.cos(np.arange(n_levels) * 0.3) * 2.0
    runs = {}
    for name, settings_, u in (("n1", p, u1), ("n2", p, u2), ("q1", quiet, u1), ("q2", quiet, u2)):
        runs[name] = np.array(flown(PreviewSensor(settings_, lead * u_inf * dt, u_inf, dt), u, 20))
    d1, d2 = runs["n1"] - runs["q1"], runs["n2"] - runs["q2"]
    np.testing.assert_allclose(d1, d2, rtol=0, atol=1e-12)  # the same noise on any gust (the filter is linear)
    sensed = np.abs(d1) > 0
    assert sensed.any() and np.all(d1[:, 0] == 0.0)  # now is measured at the leading edge, noise-free
    # the noise before the filter is the seed's standard normal sequence times noise_std
    a = 0.0 if bandwidth is None else math.exp(-2 * math.pi * bandwidth * dt)
    noise = noise_std * np.random.default_rng(seed).standard_normal(n_levels)
    want = typed_in(u1, lead, lag, a, 20, noise)
    np.testing.assert_allclose(runs["n1"], np.array(want), rtol=1e-12, atol=1e-12)
    sensor = PreviewSensor(p, lead * u_inf * dt, u_inf, dt)
    first = np.array(flown(sensor, u1, 20))
    sensor.reset()
    np.testing.assert_array_equal(np.array(flown(sensor, u1, 20)), first)
    other = PreviewSensor(PreviewSettings(noise_std=noise_std, delay=lag * dt, bandwidth=bandwidth, seed=seed + 1),
                          lead * u_inf * dt, u_inf, dt)
    assert not np.array_equal(np.array(flown(other, u1, 20)), first)


def test_a_window_shorter_than_the_lead_holds_its_last_sample():
    """``true_window``: at least :attr:`window` samples, the last held if shorter."""
    dt, u_inf, lead = 1e-3, 50.0, 30
    sensor = PreviewSensor(PreviewSettings(), lead * u_inf * dt, u_inf, dt)
    full = PreviewSensor(PreviewSettings(), lead * u_inf * dt, u_inf, dt)
    for n in range(40):
        short = np.array([1.0 + n, 2.0 + n, 7.0 + n])  # three samples: the last one stands for t_n+2 .. t_n+lead
        held = np.concatenate([short, np.full(lead + 1 - len(short), short[-1])])
        np.testing.assert_array_equal(sensor.preview(short, lead + 3), full.preview(held, lead + 3))


class _Inner:
    """A controller that records the previews it is handed."""

    def __init__(self, kind: str | None) -> None:
        self.dt, self.preview_steps, self.stats = 2e-3, 7, object()
        if kind is not None:
            self.kind = kind

    def reset(self) -> None:
        self.seen: list[np.ndarray] = []

    def step(self, y, preview):
        self.seen.append(np.asarray(preview))
        return 0.25


@pytest.mark.parametrize(("kind", "want"), [("lqr", "lqr"), ("on-off", "on-off"), (None, "mpc")])
def test_a_sensed_controller_is_its_controller_behind_the_sensor(kind, want):
    """The same ``dt``, ``kind`` (an MPC when the controller names none), ``stats`` and command; the preview it
    asks for covers the sensor's window and its controller's own; ``reset`` restarts both."""
    inner = _Inner(kind)
    dt, u_inf, lead = inner.dt, 50.0, 20
    sensed = with_sensor(inner, PreviewSettings(noise_std=0.1, seed=2), lead * u_inf * dt, u_inf)
    assert isinstance(sensed, SensedController)
    assert sensed.dt == inner.dt and sensed.kind == want and sensed.stats is inner.stats
    assert sensed.preview_steps == max(inner.preview_steps, lead + 1)
    sensed.reset()
    u = np.arange(60.0)
    for n in range(30):
        assert sensed.step({}, u[n:n + lead + 1]) == 0.25
    first = [s.copy() for s in inner.seen]
    assert all(len(s) == inner.preview_steps for s in first)
    sensed.reset()
    for n in range(30):
        sensed.step({}, u[n:n + lead + 1])
    assert all(np.array_equal(a, b) for a, b in zip(first, inner.seen, strict=True))
    assert with_sensor(inner, PreviewSettings(), lead * u_inf * dt, u_inf) is inner
