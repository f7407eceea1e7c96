"""Simulate a saved gust model in a 1-cos gust, optionally with an SVG LPV model (``svgpipe simulate``).

The ROM starts from zero initial condition at t = 0; the gust front reaches the leading edge at
``gust_t0``. The 1-cos gust is integrated as the continuous signal it is (exact response of the ROM's linear
part, :mod:`svgpipe.physics.rom_gust`), not as a piecewise-linear interpolation of its samples.
Outputs: t (s), dCL, dCM (-), h (m, positive up), theta (rad, nose-up), h_dot (m/s), theta_dot (rad/s),
h_ddot (m/s^2), theta_ddot (rad/s^2) [, theta_svg (rad) with an SVG schedule].
An LPV model's loads (driven by p = u = Kuessner-filtered theta_SVG, independent of the wing state)
are added to the gust model's loads and force the structure (``CaseForcing.extra_loads``).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from svgpipe.models.gust_file import GustModelFile
from svgpipe.physics.gust import OneMinusCosGust, gust_H_from_k
from svgpipe.physics.rom import coupled_rom
from svgpipe.physics.rom_types import OUTPUTS, CaseForcing

DEFAULT_DT = 1e-3
STEPS_PER_GUST = 200


def default_dt(gust_length_time: float) -> float:
    """1 ms, or finer so that the gust (duration 2H/u_inf) spans at least STEPS_PER_GUST steps."""
    return min(DEFAULT_DT, gust_length_time / STEPS_PER_GUST)


def simulate_gust(
    model: GustModelFile,
    *,
    k: float,
    sign: int,
    amplitude: float = 7.62,
    gust_t0: float = 0.0,
    duration: float | None = None,
    dt: float | None = None,
) -> pd.DataFrame:
    """Simulate ``model`` (in its own mode) in a 1-cos gust of reduced frequency k and sign +1 (up) / -1.

    amplitude: peak gust speed (m/s, > 0; the sign is given by ``sign``). Default duration:
    ``gust_t0 + 2H/u_inf + 1 s``; default dt: :func:`default_dt` (1 ms or finer for short gusts).
    Mode "prescribed" needs a measured motion and is refused here (ValueError).
    """
    if sign not in (1, -1):
        raise ValueError(f"sign must be +1 or -1, got {sign!r}")
    if not (amplitude > 0 and np.isfinite(amplitude)):
        raise ValueError(f"amplitude must be a positive number (m/s), got {amplitude!r}")
    if model.mode == "prescribed":
        raise ValueError("a model in mode 'prescribed' needs a measured motion; simulate it free or clamped")
    ref = model.reference
    H = float(gust_H_from_k(k, ref))
    gust_time = 2 * H / ref.u_inf
    if duration is None:
        duration = gust_t0 + gust_time + 1.0
    if dt is None:
        dt = default_dt(gust_time)
    if not (dt > 0 and duration > 0):
        raise ValueError("dt and duration must be > 0")
    t = time_grid(duration, dt)
    gust = OneMinusCosGust(sign * amplitude, H, gust_t0, ref.u_inf)
    u_g, u_g_dot = gust.velocity(t)
    return simulate_forcing(model, t, u_g, u_g_dot, None, gust=gust)


def time_grid(duration: float, dt: float) -> np.ndarray:
    n = int(np.floor(duration / dt + 1e-9)) + 1
    return np.arange(n) * dt


def simulate_forcing(model: GustModelFile, t: np.ndarray, u_g: np.ndarray, u_g_dot: np.ndarray,
                     extra: np.ndarray | None, motion: dict[str, np.ndarray] | None = None,
                     gust: OneMinusCosGust | None = None) -> pd.DataFrame:
    """The coupled ROM of ``model`` in its own mode on one forcing (``motion`` for mode prescribed; ``gust``: the
    analytic gust whose samples u_g, u_g_dot are, integrated exactly instead of piecewise linearly)."""
    res = coupled_rom(model.model.terms, model.model.coefficients[None],
                      [CaseForcing(t, u_g, u_g_dot, extra_loads=extra, motion=motion, gust=gust)],
                      structure=model.structure,
                      ref=model.reference, wagner=model.wagner, kuessner=model.kuessner,
                      mode=model.mode)  # type: ignore[arg-type]
    data = {"t": t}
    for name in OUTPUTS:
        data[name] = getattr(res, name)[0, 0]
    return pd.DataFrame(data)
