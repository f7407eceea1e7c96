"""The turbulence metrics against control/turbulence_metrics.py's docstrings, typed in here as loops (issue 33;
mutmut on control/turbulence_metrics.py): level crossings (+a upward: from below a to a or above; -a downward:
from above -a to -a or below) per second of record; the per-run metrics over t >= warm-up (inclusive) on a time
axis that does not start at 0; the ratios to the open loop's run wherever it is in the list, NaN over a zero;
the PSD per rad/s on rad/s (Parseval), Welch's segments; the exceedance curve in reference RMS."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from svgpipe.control.turbulence_metrics import (
    LEVELS_RMS,
    RATIO_KEYS,
    exceedance_curve,
    exceedances,
    load_psd,
    signal_metrics,
    turbulence_ratios,
)


def crossings_typed_in(x, a, dt):
    n = 0
    for i in range(len(x) - 1):
        n += (x[i] < a <= x[i + 1]) + (x[i] > -a >= x[i + 1])
    return n / (dt * max(len(x) - 1, 1))


@settings(max_examples=150, deadline=None)
@given(x=st.lists(st.integers(-3, 3), min_size=1, max_size=40), dt=st.sampled_from([1e-3, 5e-3, 0.25]))
def test_exceedances_count_each_crossing_once_per_second_of_record(x, dt):
    """Integer samples, so that samples land exactly on the levels 0..3."""
    levels = np.array([0.0, 1.0, 2.0, 3.0])
    got = exceedances(np.array(x, dtype=float), levels, dt)
    want = [crossings_typed_in(x, a, dt) for a in levels]
    np.testing.assert_allclose(got, want, rtol=1e-12)


def _record(t0: float = 3.0, n: int = 400, dt: float = 0.01, seed: int = 4):
    rng = np.random.default_rng(seed)
    t = t0 + np.arange(n) * dt
    sig = {"dCL": rng.normal(0.05, 0.2, n), "dCM": rng.normal(0.0, 0.05, n), "h": rng.normal(0.0, 0.01, n),
           "theta": rng.normal(0.0, 0.02, n)}
    theta = np.clip(np.cumsum(rng.normal(0.0, 0.02, n)), 0.0, None)
    return t, sig, theta


def test_the_run_metrics_are_their_definitions_over_the_kept_samples():
    t, sig, theta = _record()
    dt = 0.01
    warmup = float(t[57])  # a sample time: kept (t >= warm-up)
    m = signal_metrics(t, sig, theta, warmup)
    keep = np.arange(len(t)) >= 57
    rms = lambda v: math.sqrt(float(np.mean(np.asarray(v) ** 2)))  # noqa: E731
    for k in ("dCL", "dCM"):
        a = np.abs(sig[k][keep])
        assert m[f"rms_{k}"] == pytest.approx(rms(a), rel=1e-12)
        assert m[f"p999_{k}"] == pytest.approx(float(np.percentile(a, 99.9)), rel=1e-12)
        assert m[f"peak_{k}"] == float(a.max())
    assert m["p999_dCL_up"] == pytest.approx(float(np.percentile(sig["dCL"][keep], 99.9)), rel=1e-12)
    assert (m["peak_dCL_up"], m["peak_dCL_down"]) == (float(sig["dCL"][keep].max()), float(-sig["dCL"][keep].min()))
    assert m["rms_h"] == pytest.approx(rms(sig["h"][keep]), rel=1e-12)
    assert m["rms_theta"] == pytest.approx(rms(sig["theta"][keep]), rel=1e-12)
    th = theta[keep]
    duration = dt * (len(th) - 1)
    assert m["svg_travel_deg_per_s"] == pytest.approx(math.degrees(float(np.sum(np.abs(np.diff(th))))) / duration,
                                                      rel=1e-9)
    assert m["svg_rms_deg"] == pytest.approx(math.degrees(rms(th)), rel=1e-12)
    assert m["svg_rate_rms_deg_per_s"] == pytest.approx(math.degrees(rms(np.diff(th) / dt)), rel=1e-9)
    assert set(m) == {"rms_dCL", "p999_dCL", "peak_dCL", "rms_dCM", "p999_dCM", "peak_dCM", "p999_dCL_up",
                      "peak_dCL_up", "peak_dCL_down", "rms_h", "rms_theta", "svg_travel_deg_per_s", "svg_rms_deg",
                      "svg_rate_rms_deg_per_s"}


def test_two_kept_samples_travel_over_one_step():
    t, sig, theta = _record(n=20)
    theta[-2:] = (0.1, 0.3)
    m = signal_metrics(t, sig, theta, float(t[-2]))
    assert m["svg_travel_deg_per_s"] == pytest.approx(math.degrees(0.2) / 0.01, rel=1e-9)
    assert m["svg_rate_rms_deg_per_s"] == pytest.approx(math.degrees(0.2) / 0.01, rel=1e-9)


def test_the_ratios_are_over_the_open_loops_run_wherever_it_is():
    dt, t0 = 0.01, 2.0
    t, sig, theta = _record(t0=t0, dt=dt)
    warmup = float(t[40])
    open_m = {"controller": "open-loop", **signal_metrics(t, sig, theta, warmup)}
    open_m["rms_h"] = 0.0  # a metric that is zero open loop: its ratio is NaN
    half = {k: 0.5 * v for k, v in sig.items()}
    mpc_m = {"controller": "mpc", **signal_metrics(t, half, theta, warmup)}
    rows = turbulence_ratios([(mpc_m, half, t), (open_m, sig, t)], dt, warmup)
    assert len(rows) == 2
    for k in RATIO_KEYS:
        if k == "rms_h":
            assert math.isnan(rows[0][f"{k}_ratio"])
        else:
            assert rows[0][f"{k}_ratio"] == pytest.approx(mpc_m[k] / open_m[k], rel=1e-12)
            assert rows[1][f"{k}_ratio"] == 1.0
    levels = np.asarray(LEVELS_RMS) * open_m["rms_dCL"]
    keep = t >= warmup
    n = exceedances(half["dCL"][keep], levels, dt)
    n_ref = exceedances(sig["dCL"][keep], levels, dt)
    assert rows[0]["exceedance_levels_dCL"] == pytest.approx(levels.tolist(), rel=1e-12)
    assert rows[0]["exceedances_per_s_dCL"] == pytest.approx(n.tolist(), rel=1e-12)
    want = [a / b if b > 0 else float("nan") for a, b in zip(n, n_ref, strict=True)]
    np.testing.assert_allclose(rows[0]["exceedance_ratio_dCL"], want, rtol=1e-12)
    assert n_ref[-1] == 0.0 and math.isnan(rows[0]["exceedance_ratio_dCL"][-1])  # 4 RMS: never crossed


def test_without_an_open_loop_run_every_row_is_empty():
    t, sig, theta = _record()
    m = {"controller": "mpc", **signal_metrics(t, sig, theta, 3.5)}
    assert turbulence_ratios([(m, sig, t), (dict(m), sig, t)], 0.01, 3.5) == [{}, {}]


@pytest.mark.parametrize(("n", "dt"), [(20_000, 2e-3), (1000, 1e-3)])
def test_the_psd_is_per_rad_per_s_on_rad_per_s(n, dt):
    """Parseval: the integral of the PSD over omega is the variance (white noise, sigma 0.3); Welch's segments
    of 2048 samples (fewer on a shorter record) set the frequency grid; a sine's peak sits at its omega."""
    rng = np.random.default_rng(2)
    x = rng.normal(0.0, 0.3, n)
    omega, p = load_psd(x, dt)
    seg = min(2048, n)
    assert len(omega) == seg // 2 + 1
    np.testing.assert_allclose(omega, 2 * np.pi * np.fft.rfftfreq(seg, dt), rtol=1e-12)
    d_omega = omega[1] - omega[0]
    assert float(np.sum(p) * d_omega) == pytest.approx(0.09, rel=0.08)
    t = np.arange(n) * dt
    w0 = 2 * np.pi * 20.0
    omega, p = load_psd(np.sin(w0 * t), dt)
    assert abs(omega[int(np.argmax(p))] - w0) <= d_omega


def test_the_documented_levels():
    assert LEVELS_RMS == (1.0, 2.0, 3.0, 4.0)  # the open loop's 1, 2, 3 and 4 RMS
    x = np.sin(np.linspace(0.0, 30.0, 3000))
    levels, curve = exceedance_curve(x, 1e-3, rms_ref=0.5)
    np.testing.assert_allclose(levels, np.linspace(0.0, 5.0, 25), rtol=1e-12)  # 25 levels, 0 to 5 RMS


def test_an_exceedance_ratio_is_nan_only_where_the_open_loop_never_crosses():
    """One spike in a quiet open-loop record crosses every level once (0.25 per second over 4 s: a ratio below
    one crossing per second is a ratio too); the other run, twice as large, crosses where the open loop does
    not reach: NaN there, not infinity."""
    dt, n = 0.01, 401
    t = np.arange(n) * dt
    quiet = np.where(np.arange(n) % 2 == 0, 0.01, -0.01)
    spike = quiet.copy()
    spike[200] = 1.0
    zeros = np.zeros(n)
    signals = {"dCL": spike, "dCM": quiet, "h": quiet, "theta": quiet}
    m_open = {"controller": "open-loop", **signal_metrics(t, signals, zeros, 0.0)}
    big = dict(signals, dCL=2.0 * spike)
    m_big = {"controller": "mpc", **signal_metrics(t, big, zeros, 0.0)}
    rows = turbulence_ratios([(m_open, signals, t), (m_big, big, t)], dt, 0.0)
    levels = np.asarray(LEVELS_RMS) * m_open["rms_dCL"]
    n_ref = exceedances(spike, levels, dt)
    assert np.all((n_ref > 0) & (n_ref < 1.0))  # every level crossed once in 4 s
    np.testing.assert_allclose(rows[1]["exceedance_ratio_dCL"], exceedances(2.0 * spike, levels, dt) / n_ref,
                               rtol=1e-12)
    top = {"controller": "open-loop", **m_open, "rms_dCL": 0.6}  # levels 0.6 .. 2.4: the open loop's 1.0 misses
    rows = turbulence_ratios([(top, signals, t), (m_big, big, t)], dt, 0.0)
    ratio = rows[1]["exceedance_ratio_dCL"]
    assert exceedances(2.0 * spike, [2.4], dt)[0] == 0.0 and exceedances(2.0 * spike, [1.8], dt)[0] > 0
    assert math.isnan(ratio[2]) and math.isnan(ratio[3])  # 1.8 and 2.4: the open loop never crosses


def test_the_exceedance_curve_is_in_reference_rms():
    t = np.arange(0.0, 10.0, 1e-3)
    x = 2.0 * np.sin(2 * np.pi * 3.0 * t + 0.1)
    levels, curve = exceedance_curve(x, 1e-3, rms_ref=0.8, n=11, top=5.0)
    np.testing.assert_allclose(levels, np.linspace(0.0, 5.0, 11), rtol=1e-12)
    np.testing.assert_allclose(curve, exceedances(x, levels * 0.8, 1e-3), rtol=1e-12)
    assert curve[4] > 0 and curve[6] == 0.0  # levels 0.4 k: 1.6 < 2 (the amplitude) < 2.4
