"""What several stages share: physics objects from the config's global sections, and per-case arrays."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from typing import Any, TypeVar

import numpy as np
import pandas as pd
from pydantic import BaseModel

from svgpipe.ident.sindy.simulator import EvalCase
from svgpipe.physics.rom_types import CaseForcing

T = TypeVar("T")

MOTION_SIGNALS = ("h", "theta", "h_dot", "theta_dot", "h_ddot", "theta_ddot")


def iter_cases(frame: pd.DataFrame, case_ids: list[str] | None = None) -> Iterator[tuple[str, pd.DataFrame]]:
    """``(case_id, rows sorted by t)`` in sorted case-id order (or the order of ``case_ids``); only the cases
    yielded are sorted."""
    groups = {str(cid): g for cid, g in frame.groupby("case_id", sort=True)}
    for cid in case_ids if case_ids is not None else sorted(groups):
        yield cid, groups[cid].sort_values("t", kind="stable")


def eval_case(case_id: str, rows: pd.DataFrame, mode: str, states: tuple[str, ...] = ("dCL", "dCM")) -> EvalCase:
    """A gust case as the grid scores it: its measured ``states`` (dC_L, dC_M; dC_L alone for lift-only data)
    and its ROM forcing (t from 0)."""
    forcing = case_forcing(rows, mode=mode)
    return EvalCase(case_id, forcing.t, rows[list(states)].to_numpy(dtype=float), forcing)


def case_forcing(rows: pd.DataFrame, *, mode: str, extra_loads: np.ndarray | None = None) -> CaseForcing:
    """The ROM forcing of one case: time from 0 at the first sample (zero initial condition there),
    the measured gust, and for ``prescribed`` mode the measured motion."""
    t = rows["t"].to_numpy(dtype=float)
    motion = None
    if mode == "prescribed":
        motion = {k: rows[k].to_numpy(dtype=float) for k in MOTION_SIGNALS}
    return CaseForcing(t=t - t[0], u_g=rows["u_g"].to_numpy(dtype=float),
                       u_g_dot=rows["u_g_dot"].to_numpy(dtype=float), extra_loads=extra_loads, motion=motion)




def settings_of(params: BaseModel, cls: type[T]) -> T:
    """The domain's settings dataclass ``cls`` from the stage's params of the same names (lists as tuples).

    The defaults are declared once, in ``cls``; the stage's params reuse them and add the config's validation
    and documentation. A field of ``cls`` that the params do not have keeps its default."""
    names = {f.name for f in dataclasses.fields(cls)} & set(type(params).model_fields)
    values = {n: getattr(params, n) for n in names}
    return cls(**{n: tuple(v) if isinstance(v, list) else v for n, v in values.items()})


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


def residual_cases(frame: pd.DataFrame, gust_model: str) -> list[tuple[str, np.ndarray, np.ndarray, np.ndarray]]:
    """(case_id, t from 0, p = u (rad), y = residual [dC_L, dC_M]) per SVG case, sorted by case id."""
    rows = frame[frame["gust_model"] == gust_model]
    out = []
    for cid, g in iter_cases(rows):
        t = g["t"].to_numpy(dtype=float)
        # y is a column-major view of the frame's block; a Fortran-ordered copy keeps that layout when the case is
        # pickled to a worker (pickling makes a strided view row-major, and numpy then sums in another order)
        y = np.asfortranarray(g[["dCL_res", "dCM_res"]].to_numpy(dtype=float))
        out.append((cid, t - t[0], g["p"].to_numpy(dtype=float), y))
    return out
