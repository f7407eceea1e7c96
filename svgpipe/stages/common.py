"""What several stages share: physics objects from the config's global sections, and per-case arrays."""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from typing import Any

import numpy as np
import pandas as pd

from svgpipe.physics.reference import Reference
from svgpipe.physics.rom_types import CaseForcing
from svgpipe.physics.structure import Structure

MOTION_SIGNALS = ("h", "theta", "h_dot", "theta_dot", "h_ddot", "theta_ddot")


def reference_from(section: Mapping[str, Any] | None) -> Reference:
    """:class:`Reference` from the config's ``reference`` section (other keys are ignored here)."""
    section = section or {}
    return Reference(**{k: float(section[k]) for k in ("chord", "span", "u_inf", "rho") if k in section})


def structure_from(section: Mapping[str, Any] | None) -> Structure:
    """The decoupled structure solved from the config's coupled eigenvalues (Table 3 by default)."""
    section = dict(section or {})
    eig = section.get("eigenvalues") or {"heave": (-0.619, 31.3), "pitch": (-2.95, 134.0)}
    return Structure.from_eigenvalues(
        complex(*eig["heave"]), complex(*eig["pitch"]),
        x_theta=float(section.get("x_theta", 0.2)), r2=float(section.get("r2", 0.333)),
        mass=float(section.get("mass", 50.0)), g=float(section.get("g", 9.81)),
    )


def structure_mode(section: Mapping[str, Any] | None) -> str:
    return str((section or {}).get("mode", "free"))


def iter_cases(frame: pd.DataFrame, case_ids: list[str] | None = None) -> Iterator[tuple[str, pd.DataFrame]]:
    """``(case_id, rows sorted by t)`` in sorted case-id order (or the order of ``case_ids``)."""
    groups = {str(cid): g.sort_values("t", kind="stable") for cid, g in frame.groupby("case_id", sort=True)}
    for cid in case_ids if case_ids is not None else sorted(groups):
        yield cid, groups[cid]


def case_forcing(rows: pd.DataFrame, *, mode: str, extra_loads: np.ndarray | None = None) -> CaseForcing:
    """The ROM forcing of one case: time from 0 at the first sample (zero initial condition there),
    the measured gust, and for ``prescribed`` mode the measured motion."""
    t = rows["t"].to_numpy(dtype=float)
    motion = None
    if mode == "prescribed":
        motion = {k: rows[k].to_numpy(dtype=float) for k in MOTION_SIGNALS}
    return CaseForcing(t=t - t[0], u_g=rows["u_g"].to_numpy(dtype=float),
                       u_g_dot=rows["u_g_dot"].to_numpy(dtype=float), extra_loads=extra_loads, motion=motion)




def jsonable(obj: Any) -> Any:
    """Plain JSON types (numpy scalars and arrays converted); non-finite floats become null."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, bool | np.bool_):
        return bool(obj)
    if isinstance(obj, int | np.integer):
        return int(obj)
    if isinstance(obj, float | np.floating):
        return float(obj) if np.isfinite(obj) else None
    if isinstance(obj, complex | np.complexfloating):
        return [jsonable(obj.real), jsonable(obj.imag)]
    return obj
