"""Closed-loop metrics in continuous turbulence (after the warm-up of a
:class:`~svgpipe.control.disturbance.TurbulenceSpec`).

Per run: RMS, 99.9th percentile and peak of |dC_L| and |dC_M| (and RMS of h and theta), the 99.9th percentile of
dC_L itself (``p999_dCL_up``: the upward loads, the only ones the SVG can reduce: deployed it cuts lift), the
largest upward and downward dC_L (``peak_dCL_up``, ``peak_dCL_down``, both >= 0 for a load that takes both signs;
``peak_dCL`` is the larger of the two), SVG
travel (deg swept per second), RMS SVG angle (deg) and rate (deg/s). :func:`exceedances` counts level crossings:
the number of times per
second the load crosses +a upward or -a downward (the load-exceedance curve of fatigue and gust-load work,
N(a) = N0 exp(-a^2 / (2 sigma^2)) for a Gaussian load). :func:`turbulence_ratios` divides each by the open loop's
run on the same turbulence and counts the exceedances at the open loop's 1, 2, 3 and 4 RMS.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

LEVELS_RMS: tuple[float, ...] = (1.0, 2.0, 3.0, 4.0)
"""exceedance levels in multiples of the open loop's RMS"""
RATIO_KEYS: tuple[str, ...] = ("rms_dCL", "p999_dCL", "p999_dCL_up", "peak_dCL", "peak_dCL_up", "peak_dCL_down",
                               "rms_dCM", "p999_dCM", "peak_dCM", "rms_h", "rms_theta")


def exceedances(x: NDArray, levels: NDArray, dt: float) -> NDArray:
    """Crossings per second of +a upward plus of -a downward, for each a of ``levels`` (>= 0)."""
    x = np.asarray(x, dtype=float)
    a = np.asarray(levels, dtype=float)[:, None]
    up = (x[None, :-1] < a) & (x[None, 1:] >= a)
    down = (x[None, :-1] > -a) & (x[None, 1:] <= -a)
    return (up.sum(axis=1) + down.sum(axis=1)) / (dt * max(len(x) - 1, 1))


def signal_metrics(t: NDArray, signals: dict[str, NDArray], theta_svg: NDArray, warmup: float) -> dict[str, float]:
    """The per-run turbulence metrics (module docstring) over t >= ``warmup`` s."""
    sel = t >= warmup
    dt = float(t[1] - t[0])
    out: dict[str, float] = {}
    for k in ("dCL", "dCM"):
        a = np.abs(signals[k][sel])
        out[f"rms_{k}"] = float(np.sqrt(np.mean(a**2)))
        out[f"p999_{k}"] = float(np.percentile(a, 99.9))
        out[f"peak_{k}"] = float(np.max(a))
    out["p999_dCL_up"] = float(np.percentile(signals["dCL"][sel], 99.9))
    out["peak_dCL_up"] = float(np.max(signals["dCL"][sel]))
    out["peak_dCL_down"] = float(-np.min(signals["dCL"][sel]))
    out["rms_h"] = float(np.sqrt(np.mean(signals["h"][sel] ** 2)))
    out["rms_theta"] = float(np.sqrt(np.mean(signals["theta"][sel] ** 2)))
    th = theta_svg[sel]
    duration = dt * max(len(th) - 1, 1)
    out["svg_travel_deg_per_s"] = float(np.degrees(np.sum(np.abs(np.diff(th)))) / duration)
    out["svg_rms_deg"] = float(np.degrees(np.sqrt(np.mean(th**2))))
    out["svg_rate_rms_deg_per_s"] = float(np.degrees(np.sqrt(np.mean((np.diff(th) / dt) ** 2))))
    return out


def turbulence_ratios(runs: list[tuple[dict[str, Any], dict[str, NDArray], NDArray]], dt: float,
                      warmup: float) -> list[dict[str, Any]]:
    """Per run (metrics, signals, t): each :data:`RATIO_KEYS` metric over the open loop's (the run named
    ``open-loop``; NaN without it) and the dC_L exceedances per second at the open loop's :data:`LEVELS_RMS`,
    with their ratio."""
    ref = next((r for r in runs if r[0]["controller"] == "open-loop"), None)
    out: list[dict[str, Any]] = []
    for m, s, t in runs:
        if ref is None:
            out.append({})
            continue
        row: dict[str, Any] = {f"{k}_ratio": (m[k] / ref[0][k] if ref[0][k] > 0 else float("nan"))
                               for k in RATIO_KEYS}
        levels = np.asarray(LEVELS_RMS) * ref[0]["rms_dCL"]
        sel, sel_ref = t >= warmup, ref[2] >= warmup
        n = exceedances(s["dCL"][sel], levels, dt)
        n_ref = exceedances(ref[1]["dCL"][sel_ref], levels, dt)
        row["exceedance_levels_dCL"] = levels.tolist()
        row["exceedances_per_s_dCL"] = n.tolist()
        row["exceedance_ratio_dCL"] = [float(a / b) if b > 0 else float("nan") for a, b in zip(n, n_ref, strict=True)]
        out.append(row)
    return out


def load_psd(x: NDArray, dt: float, nperseg: int = 2048) -> tuple[NDArray, NDArray]:
    """(omega [rad/s], one-sided PSD per rad/s) of a load history by Welch's method (Hann, 50 % overlap)."""
    from scipy.signal import welch

    f, p = welch(np.asarray(x, dtype=float), fs=1.0 / dt, nperseg=min(nperseg, len(x)))
    return 2 * np.pi * f, p / (2 * np.pi)


def exceedance_curve(x: NDArray, dt: float, rms_ref: float, n: int = 25, top: float = 5.0) -> tuple[NDArray, NDArray]:
    """(levels a / rms_ref, crossings per second of |x| = a) on ``n`` levels from 0 to ``top`` reference RMS
    (default: 25 levels, 0 to 5 RMS: the report's exceedance figure)."""
    levels = np.linspace(0.0, top, n)
    return levels, exceedances(x, levels * rms_ref, dt)
