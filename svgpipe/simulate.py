"""Simulate a saved gust model in a 1-cos gust, optionally with an SVG LPV model (``svgpipe simulate``).

The ROM starts from zero initial condition at t = 0; the gust front reaches the leading edge at
``gust_t0``. Outputs: t (s), dCL, dCM (-), h (m, positive up), theta (rad, nose-up), h_dot (m/s),
theta_dot (rad/s), h_ddot (m/s^2), theta_ddot (rad/s^2) [, theta_svg (rad) with an SVG schedule].
An LPV model's loads (driven by p = u = Kuessner-filtered theta_SVG, independent of the wing state)
are added to the gust model's loads and force the structure (``CaseForcing.extra_loads``).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from svgpipe.errors import InputError, SvgpipeError
from svgpipe.io.model_file import GustModelFile, load_gust_model
from svgpipe.physics.gust import gust_1cos, gust_H_from_k
from svgpipe.physics.indicial import kuessner_filter
from svgpipe.physics.lpv import SVG_SCHEDULES, simulate_lpv, svg_angle
from svgpipe.physics.rom import OUTPUTS, CaseForcing, coupled_rom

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
    t = _grid(duration, dt)
    u_g, u_g_dot = gust_1cos(t, amplitude=sign * amplitude, H=H, t0=gust_t0, ref=ref)
    return _simulate(model, t, u_g, u_g_dot, None)


def _grid(duration: float, dt: float) -> np.ndarray:
    n = int(np.floor(duration / dt + 1e-9)) + 1
    return np.arange(n) * dt


def _simulate(model: GustModelFile, t: np.ndarray, u_g: np.ndarray, u_g_dot: np.ndarray,
              extra: np.ndarray | None) -> pd.DataFrame:
    res = coupled_rom(model.model.terms, model.model.coefficients[None],
                      [CaseForcing(t, u_g, u_g_dot, extra_loads=extra)], structure=model.structure,
                      ref=model.reference, wagner=model.wagner, kuessner=model.kuessner,
                      mode=model.mode)  # type: ignore[arg-type]
    data = {"t": t}
    for name in OUTPUTS:
        data[name] = getattr(res, name)[0, 0]
    return pd.DataFrame(data)


SVG_ALIASES = {"ramp": "slow_ramp", "step": "fast_step"}


def _svg_schedule(svg: str) -> tuple[tuple[float, float], ...]:
    """Knots (t s, angle deg) of a named schedule (ramp, step, or a name of SVG_SCHEDULES) or a CSV file."""
    name = SVG_ALIASES.get(svg, svg)
    if name in SVG_SCHEDULES:
        return SVG_SCHEDULES[name]
    path = Path(svg)
    if not path.is_file():
        names = ", ".join(sorted(SVG_ALIASES) + sorted(SVG_SCHEDULES))
        raise InputError(f"--svg {svg!r}: neither a schedule name ({names}) nor a CSV file")
    try:
        table = pd.read_csv(path)
    except (OSError, ValueError) as exc:
        raise InputError(f"cannot read SVG schedule: {exc}", file=path) from None
    for col in ("t", "theta_svg"):
        if col not in table.columns:
            raise InputError("missing column (expected t in s, theta_svg in deg)", file=path, column=col)
    t = pd.to_numeric(table["t"], errors="coerce").to_numpy(dtype=float)
    a = pd.to_numeric(table["theta_svg"], errors="coerce").to_numpy(dtype=float)
    for col, v in (("t", t), ("theta_svg", a)):
        bad = np.flatnonzero(~np.isfinite(v))
        if bad.size:
            raise InputError("not a finite number", file=path, line=int(bad[0]) + 2, column=col)
    if t.size < 1 or np.any(np.diff(t) <= 0):
        raise InputError("t must be strictly increasing", file=path, column="t")
    return tuple(zip(t.tolist(), a.tolist(), strict=True))


def run_simulate(
    model: str | Path,
    *,
    gust_k: float | None = None,
    sign: int = 1,
    amplitude: float = 7.62,
    gust_t0: float = 0.0,
    duration: float | None = None,
    dt: float | None = None,
    lpv: str | Path | None = None,
    svg: str | None = None,
    out: str | Path | None = None,
) -> pd.DataFrame:
    """The ``svgpipe simulate`` command: load the gust model (and an LPV model), simulate, write ``out``.

    Without ``gust_k`` there is no gust (then ``lpv`` and ``svg`` are needed). ``svg``: "ramp", "step", a
    name of ``physics.lpv.SVG_SCHEDULES`` or a CSV file with columns t (s), theta_svg (deg). Default
    duration: the longer of the gust (gust_t0 + 2H/u_inf + 1 s) and the SVG schedule; default dt as
    :func:`simulate_gust`. User errors raise SvgpipeError / InputError.
    """
    if out is not None and Path(out).suffix.lower() not in (".csv", ".parquet"):
        raise InputError(f"unsupported output extension {Path(out).suffix!r} (use .csv or .parquet)", file=out)
    gm = load_gust_model(model)
    if sign not in (1, -1):
        raise SvgpipeError(f"gust sign must be +1 or -1, got {sign!r}")
    if not (amplitude > 0 and np.isfinite(amplitude)):
        raise SvgpipeError(f"--amplitude must be a positive number (m/s), got {amplitude!r}")
    if gm.mode == "prescribed":
        raise InputError("mode 'prescribed' needs a measured motion; simulate it free or clamped", file=model,
                         key="mode")
    if (lpv is None) != (svg is None):
        raise SvgpipeError("--lpv and --svg go together")
    if gust_k is None and lpv is None:
        raise SvgpipeError("nothing to simulate: give --gust-k and/or --lpv with --svg")
    if gust_k is not None and not (gust_k > 0 and np.isfinite(gust_k)):
        raise SvgpipeError(f"--gust-k must be > 0, got {gust_k!r}")
    for name, v in (("duration", duration), ("dt", dt)):
        if v is not None and not (v > 0 and np.isfinite(v)):
            raise SvgpipeError(f"--{name} must be > 0, got {v!r}")
    ref = gm.reference
    ends, steps = [], [DEFAULT_DT]
    if gust_k is not None:
        H = float(gust_H_from_k(gust_k, ref))
        ends.append(gust_t0 + 2 * H / ref.u_inf + 1.0)
        steps.append(default_dt(2 * H / ref.u_inf))
    knots = None
    if svg is not None:
        knots = _svg_schedule(svg)
        ends.append(max(k[0] for k in knots))
    t = _grid(duration if duration is not None else max(ends), dt if dt is not None else min(steps))
    if gust_k is not None:
        u_g, u_g_dot = gust_1cos(t, amplitude=sign * amplitude, H=H, t0=gust_t0, ref=ref)
    else:
        u_g = u_g_dot = np.zeros_like(t)
    extra = None
    theta_svg = None
    if lpv is not None:
        from svgpipe.api import load_model  # lazy: svgpipe.api imports this module

        loaded = load_model(lpv)
        if getattr(loaded, "kind", None) != "lpv":
            raise InputError("expected an LPV model file (schema svgpipe.lpv/1)", file=lpv, key="schema")
        theta_svg = svg_angle(t, knots)
        p, _ = kuessner_filter(t, theta_svg, loaded.reference, fn=loaded.kuessner)
        y, _ = simulate_lpv(loaded.model, t, p, p)
        if y.shape[1] != 2:
            raise InputError(f"the LPV model must have 2 outputs (dCL, dCM), has {y.shape[1]}", file=lpv)
        extra = y
    df = _simulate(gm, t, u_g, u_g_dot, extra)
    if theta_svg is not None:
        df["theta_svg"] = theta_svg
    if out is not None:
        write_table(df, out)
    return df


def write_table(df: pd.DataFrame, path: str | Path) -> None:
    """Write ``df`` as .csv or .parquet (by extension), atomically; InputError for another extension."""
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in (".csv", ".parquet"):
        raise InputError(f"unsupported output extension {p.suffix!r} (use .csv or .parquet)", file=p)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
    os.close(fd)
    try:
        if suffix == ".csv":
            df.to_csv(tmp, index=False)
        else:
            df.to_parquet(tmp, index=False)
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
