"""Stage ``ingest``: read every file of every case into one long table in SI units and radians.

Per case (a row of ``cases.csv``, see :mod:`svgpipe.io.cases`):

1. read each file (report ``.out``, legacy history, ``.xy``, motion CSV/whitespace; sniffed), with
   the clean-ups of :mod:`svgpipe.io.fluent_read` (junk step 0, restarts, truncated last line);
2. find each configured column (``ingest.columns``: canonical signal -> column name) in the files;
   files with a step index are joined on it (inner join, never on float time); a file without one
   (legacy history, xy) is interpolated on its own flow time onto the joined time base;
3. keep the analysed window (``ingest.window`` or the case's ``window_start``/``window_end``);
   a non-finite value there is an error naming file, line and column;
4. convert units (``ingest.units``) and signs (``ingest.signs``) to the canonical ones
   (:mod:`svgpipe.io.signals`); forces/moments become coefficients with the reference values;
5. time base (``ingest.resample_dt``): ``auto`` keeps a uniform step (time rebuilt from the step
   index to remove print jitter) and resamples a non-uniform one onto a uniform grid with the finest
   step, using ``resample_method`` (default C2 cubic spline); a number forces that step; ``null``
   keeps the time as read;
6. the gust ``u_g`` is reconstructed from the case row with Eq. 4 (``u_g_dot`` exact), unless a
   column is mapped to ``u_g`` (then ``u_g_dot`` is NaN here and computed by ``differentiate``).

7. the moment reference: when ``reference.moment_point`` (where the data's C_M is taken) differs from
   ``reference.elastic_axis`` (the model's), C_M is transferred with C_L (and ``CD`` when mapped) and the
   pitch angle, :func:`svgpipe.io.signals.transfer_moment`; recorded in ``ingest.json``.

Files are read by :func:`svgpipe.io.tables.read_table`, Fluent or OpenFOAM ``forceCoeffs`` (a folder
``postProcessing/<name>`` with start-time folders after restarts), per file by folder/name/header or by
the case table's ``format`` column. With ``structure: clamped`` the motion signals ``h`` and ``theta`` may
be absent from the files (they are 0; non-zero motion there gives a warning).

A ``kind: steady`` case without a flow-time column (a RANS run indexed by ``Iteration``) gets
``t`` = the iteration index.

Signals not mapped to a column (``h``, ``theta``, ``theta_svg``; ``u_g`` without a gust) are 0 (a
fixed wing, no SVG); a signal mapped but absent from a case's files is an error, unless it is listed
in ``ingest.optional`` (default ``[theta_svg]``) or the case is ``kind: steady``; it is then 0 too.
``ingest.json`` lists, per case, which signals were filled with 0.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pandas as pd
from pydantic import Field, PositiveFloat, field_validator

from svgpipe.errors import InputError
from svgpipe.io.cases import CaseRow, read_cases
from svgpipe.io.fluent_read import RawTable, columns_listing
from svgpipe.io.signals import CANONICAL, MOTION, transfer_moment, unit_factor
from svgpipe.io.tables import read_table
from svgpipe.io.timebase import auto_dt, interpolator, join_steps, regular_time, resample
from svgpipe.physics.gust import gust_1cos, gust_k_from_H
from svgpipe.physics.reference import Reference
from svgpipe.pipeline.registry import Params, StageContext, stage
from svgpipe.stages.settings import reference_of, reference_settings, structure_of

__all__ = ["IngestParams", "ingest", "ingest_case"]

K_SPLIT = 0.4  # CV strata: k <= 0.4 "low", k > 0.4 "high" (PHYSICS.md)


class IngestParams(Params):
    """Config section ``ingest``."""

    cases: str = "cases.csv"
    columns: dict[str, str] = Field(default_factory=lambda: {"CL": "cl", "CM": "cm"})
    """canonical signal (CL, CM, h, theta, theta_svg, u_g, t, or an extra name) -> column name"""
    units: dict[str, str] = Field(default_factory=dict)
    """canonical signal -> unit of its column (see svgpipe.io.signals); default: canonical unit"""
    signs: dict[str, Literal[1, -1]] = Field(default_factory=dict)
    """canonical signal -> -1 to flip it (e.g. h given positive DOWN)"""
    optional: list[str] = Field(default_factory=lambda: ["theta_svg"])
    dt: PositiveFloat | None = None
    """time step (s) when no file has a flow-time column: t = step * dt"""
    resample_dt: Literal["auto"] | PositiveFloat | None = "auto"
    resample_method: Literal["cubic", "pchip", "akima", "linear"] = "cubic"
    window: tuple[float | None, float | None] | None = None
    drop_step0: bool = True

    @field_validator("columns")
    @classmethod
    def _need_loads(cls, v: dict[str, str]) -> dict[str, str]:
        for sig in ("CL", "CM"):
            if sig not in v:
                raise ValueError(f"columns must map {sig} to a column name")
        if len(set(v.values())) != len(v):
            raise ValueError("two signals are mapped to the same column")
        return v


@dataclass
class CaseResult:
    """One ingested case: its columns (canonical order), its case-table row and manifest facts."""

    frame: dict[str, np.ndarray]
    row: dict[str, Any]
    info: dict[str, Any]
    warnings: list[str] = field(default_factory=list)


def _missing(sig: str, col: str, row: CaseRow, tables: list[RawTable], folder_file: Path) -> InputError:
    have = [c for t in tables for c in t.columns]
    # same report definition on another zone (cl vs cl(wing)) first, then a near spelling
    close = [c for c in have if c.split("(")[0] == col.split("(")[0]] or difflib.get_close_matches(
        col, have, n=1
    )
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    where = columns_listing(tables)
    msg = f"column {col!r} (ingest.columns.{sig}) is not in the file{hint}; columns there: {where}"
    if len(tables) == 1:
        return InputError(msg, file=tables[0].file, column=col)
    return InputError(f"case {row.case_id!r}: {msg}", file=folder_file, line=row.line, column="files")


@dataclass(frozen=True)
class MomentPoints:
    """Where the data's C_M is taken (``moment_point``) and where the model's is (``elastic_axis``),
    fractions of chord from the leading edge (config ``reference``)."""

    moment_point: float = 0.5
    elastic_axis: float = 0.5

    @property
    def transfer(self) -> bool:
        return self.moment_point != self.elastic_axis


def ingest_case(row: CaseRow, params: IngestParams, ref: Reference, cases_file: Path, mode: str = "free",
                points: MomentPoints = MomentPoints()) -> CaseResult:
    """Ingest one case (steps 1-7 of the module doc). Raises :class:`InputError` for bad input.

    ``mode`` is the config's ``structure.mode``: with ``clamped`` the motion signals may be absent
    (they are 0). ``points``: C_M is transferred from the moment point to the elastic axis.
    """
    tables = [read_table(f, fmt=row.format_of(i), drop_step0=params.drop_step0) for i, f in enumerate(row.files)]
    warnings = [f"case {row.case_id}: {w}" for tb in tables for w in tb.warnings]
    mapping = dict(params.columns)
    time_col = mapping.pop("t", None)
    optional = set(params.optional) | (set(MOTION) if row.kind == "steady" else set())
    if mode == "clamped":
        optional |= {"h", "theta"}

    def locate(col: str) -> int | None:
        return next((i for i, tb in enumerate(tables) if col in tb.columns), None)

    where: dict[str, tuple[int, str]] = {}
    filled: list[str] = [s for s in MOTION if s not in mapping and s != "u_g"]
    for sig, col in mapping.items():
        i = locate(col)
        if i is None:
            if sig in optional:
                filled.append(sig)
                continue
            raise _missing(sig, col, row, tables, cases_file)
        where[sig] = (i, col)

    # flow time: the mapped column, else the first stepped file with a time column, else any file
    if time_col is not None:
        ti = locate(time_col)
        if ti is None:
            raise _missing("t", time_col, row, tables, cases_file)
    else:
        cands = [i for i, tb in enumerate(tables) if tb.time_column() is not None]
        cands.sort(key=lambda i: tables[i].steps is None)
        ti = cands[0] if cands else None
        time_col = tables[ti].time_column() if ti is not None else None
    used = sorted({i for i, _ in where.values()} | ({ti} if ti is not None else set()))
    stepped = [i for i in used if tables[i].steps is not None]

    # base rows: join stepped files on the step index
    picks: dict[int, np.ndarray] = {}
    base_steps: np.ndarray | None = None
    if stepped:
        base_steps, rows_of = join_steps([tables[i].steps for i in stepped])
        for i, r in zip(stepped, rows_of, strict=True):
            picks[i] = r
            lost = tables[i].n_rows - len(r)
            if lost and len(stepped) > 1:
                warnings.append(
                    f"case {row.case_id}: {tables[i].file.name}: {lost} time steps not present in "
                    "every file of the case were dropped by the join on the step index"
                )
        if len(base_steps) == 0:
            raise InputError(
                f"case {row.case_id!r}: the files have no time step in common",
                file=cases_file,
                line=row.line,
                column="files",
            )
    if ti is not None and tables[ti].steps is None and stepped:
        raise InputError(
            f"case {row.case_id!r}: flow time comes from {tables[ti].file.name}, which has no step index, "
            "but other files are joined on the step index; map ingest.columns.t to a column of a "
            "stepped file",
            file=cases_file,
            line=row.line,
            column="files",
        )
    if ti is not None:
        tb = tables[ti]
        t_rows = picks.get(ti, np.arange(tb.n_rows))
        t = tb.column(time_col)[t_rows]
        bad = ~np.isfinite(t)
        if bad.any():
            k = int(np.argmax(bad))
            file, line = tb.where(int(t_rows[k]))
            raise InputError(f"non-finite flow time {float(t[k])!r}", file=file, line=line, column=time_col)
    elif params.dt is not None and base_steps is not None:
        t = base_steps * float(params.dt)
    elif row.kind == "steady" and base_steps is not None:
        # a steady (RANS) run has iterations, not flow time: its index stands in for t
        t = base_steps.astype(float)
        warnings.append(f"case {row.case_id}: no flow-time column in a steady case; t = iteration index")
    else:
        raise InputError(
            f"case {row.case_id!r}: no flow-time column in the case files ({columns_listing(tables)}); "
            "map one with ingest.columns.t, or give ingest.dt for t = step * dt",
            file=cases_file,
            line=row.line,
            column="files",
        )
    try:
        t_factor = unit_factor("t", params.units.get("t"), ref)
    except ValueError as exc:
        raise InputError(str(exc), key="ingest.units.t") from None
    t = t * t_factor  # the window and every later step are in s
    base_table = ti if ti is not None else stepped[0]
    if base_steps is None:
        base_steps_or_rows = np.arange(len(t))
    else:
        base_steps_or_rows = base_steps

    # analysed window
    lo = row.window_start if row.window_start is not None else (params.window or (None, None))[0]
    hi = row.window_end if row.window_end is not None else (params.window or (None, None))[1]
    mask = np.ones(len(t), dtype=bool)
    if lo is not None:
        mask &= t >= lo
    if hi is not None:
        mask &= t <= hi
    if mask.sum() < 3:
        raise InputError(
            f"case {row.case_id!r}: fewer than 3 samples in the analysed window [{lo}, {hi}] s",
            file=cases_file,
            line=row.line,
        )
    tw = t[mask]

    signals: dict[str, np.ndarray] = {}
    for sig, (i, col) in where.items():
        tb = tables[i]
        v = tb.column(col)
        if i in picks or (i == base_table and not stepped):
            r = picks.get(i, np.arange(tb.n_rows))
            vals, rows_in = v[r][mask], r[mask]
            bad = ~np.isfinite(vals)
            if bad.any():
                k = int(np.argmax(bad))
                file, line = tb.where(int(rows_in[k]))
                raise InputError(
                    f"non-finite value {float(vals[k])!r} inside the analysed window",
                    file=file,
                    line=line,
                    column=col,
                )
            signals[sig] = vals
        else:  # a file without a step index: interpolate on its own flow time
            own_t_col = tb.time_column()
            if own_t_col is None:
                raise InputError(
                    f"case {row.case_id!r}: {tb.file.name} has neither a step index nor a "
                    f"flow-time column; columns: {', '.join(tb.columns)}",
                    file=tb.file,
                )
            own_t = tb.column(own_t_col) * t_factor
            inside = (own_t >= tw[0]) & (own_t <= tw[-1])
            bad = ~np.isfinite(v) & inside
            if bad.any():
                k = int(np.argmax(bad))
                file, line = tb.where(k)
                raise InputError(
                    f"non-finite value {float(v[k])!r} inside the analysed window",
                    file=file,
                    line=line,
                    column=col,
                )
            if own_t[0] > tw[0] + 1e-9 * max(1.0, abs(tw[0])) or own_t[-1] < tw[-1] - 1e-9 * max(
                1.0, abs(tw[-1])
            ):
                raise InputError(
                    f"covers flow time [{own_t[0]:g}, {own_t[-1]:g}] s but case {row.case_id!r} "
                    f"needs [{tw[0]:g}, {tw[-1]:g}] s",
                    file=tb.file,
                    column=col,
                )
            if int(inside.sum()) == len(tw) and np.array_equal(own_t[inside], tw):
                signals[sig] = v[inside]  # the same flow times (e.g. OpenFOAM loads + a motion file)
                continue
            ok = np.isfinite(v)
            signals[sig] = interpolator(own_t[ok], v[ok][:, None], params.resample_method)(
                np.clip(tw, own_t[ok][0], own_t[ok][-1])
            )[:, 0]

    # units and signs
    for sig in list(signals):  # (t was converted above)
        unit = params.units.get(sig)
        try:
            factor = unit_factor(sig, unit, ref)
        except ValueError as exc:
            raise InputError(str(exc), key=f"ingest.units.{sig}") from None
        signals[sig] = signals[sig] * (factor * params.signs.get(sig, 1))

    # moment reference: C_M about the elastic axis (see svgpipe.io.signals.transfer_moment)
    transfer: dict[str, Any] | None = None
    if points.transfer and "CM" in signals:
        zero = np.zeros_like(signals["CM"])
        signals["CM"] = transfer_moment(signals["CM"], signals["CL"], x_from=points.moment_point,
                                        x_to=points.elastic_axis, theta=signals.get("theta", zero),
                                        cd=signals.get("CD", zero))
        transfer = {"from": points.moment_point, "to": points.elastic_axis, "uses_CD": "CD" in signals,
                    "uses_theta": "theta" in signals,
                    "formula": "CM(to) = CM(from) + (to - from) * (CL cos(theta) + CD sin(theta))"}
    if mode == "clamped":
        moving = [s for s in ("h", "theta") if s in signals and float(np.max(np.abs(signals[s]))) > 0.0]
        if moving:
            warnings.append(f"case {row.case_id}: structure: clamped, but {', '.join(moving)} is not zero in "
                            "the files; the ROM ignores the motion (use structure: prescribed for a moving wing)")

    # time base
    names = list(signals)
    Y = np.column_stack([signals[s] for s in names]) if names else np.empty((len(tw), 0))
    idx = base_steps_or_rows[mask]
    time_info: dict[str, Any]
    tbase = regular_time(tw, idx)
    if params.resample_dt is None or (params.resample_dt == "auto" and tbase.uniform):
        if tbase.uniform:
            t_out = tbase.t
            time_info = {
                "method": "uniform step: time rebuilt from the step index",
                "dt": tbase.dt,
                "max_print_jitter": tbase.max_jitter,
            }
        else:
            t_out = tw
            time_info = {
                "method": "non-uniform, kept as read (resample_dt: null)",
                "dt": float(np.median(np.diff(tw))),
            }
            warnings.append(f"case {row.case_id}: non-uniform time step kept as read (resample_dt: null)")
        Y_out = Y
    else:
        t_in = tbase.t if tbase.uniform else tw
        dt = auto_dt(t_in) if params.resample_dt == "auto" else float(params.resample_dt)
        t_out, Y_out = resample(t_in, Y, dt, params.resample_method)
        d = np.diff(tw)
        time_info = {
            "method": f"resampled onto a uniform grid on flow time ({params.resample_method} "
            "interpolation, scipy)",
            "dt": dt,
            "source_dt_min": float(d.min()),
            "source_dt_max": float(d.max()),
            "n_source": len(tw),
        }
        if not tbase.uniform:
            warnings.append(
                f"case {row.case_id}: non-uniform time step ({d.min():.6g} .. {d.max():.6g} s) "
                f"resampled onto dt = {dt:.6g} s ({params.resample_method} interpolation)"
            )
    out: dict[str, np.ndarray] = {"t": t_out}
    n = len(t_out)
    for s in CANONICAL:
        out[s] = Y_out[:, names.index(s)] if s in names else np.zeros(n)
    # gust (Eq. 4)
    if "u_g" in names:
        ug_source = "column"
        out["u_g_dot"] = np.full(n, np.nan)
    elif row.has_gust:
        ug_source = "eq4"
        out["u_g"], out["u_g_dot"] = gust_1cos(
            t_out, amplitude=row.gust_amplitude, H=float(row.gust_H), t0=float(row.gust_t0), ref=ref
        )
    else:
        ug_source = "none"
        out["u_g_dot"] = np.zeros(n)
    for s in names:
        if s not in CANONICAL:
            out[s] = Y_out[:, names.index(s)]

    k = float(gust_k_from_H(row.gust_H, ref)) if row.has_gust else float("nan")
    sign = int(np.sign(row.gust_amplitude))
    dt_out = float(t_out[1] - t_out[0]) if n > 1 else float("nan")
    case_row = {
        "case_id": row.case_id,
        "kind": row.kind,
        "gust_amplitude": row.gust_amplitude,
        "gust_H": np.nan if row.gust_H is None else row.gust_H,
        "gust_t0": np.nan if row.gust_t0 is None else row.gust_t0,
        "k": k,
        "sign": sign,
        "k_class": "" if not row.has_gust else ("low" if k <= K_SPLIT else "high"),
        "n_samples": n,
        "dt": dt_out,
        "t_start": float(t_out[0]),
        "t_end": float(t_out[-1]),
        "u_g_source": ug_source,
        "files": ";".join(f.name for f in row.files),
    }
    info = {
        "files": [f.name for f in row.files],
        "formats": [tb.fmt for tb in tables],
        "replaced_steps": sum(tb.replaced_steps for tb in tables),
        "dropped_step0": sum(tb.dropped_step0 for tb in tables),
        "dropped_truncated": sum(tb.dropped_truncated for tb in tables),
        "warnings": list(warnings),
        "time": time_info,
        "filled_zero": sorted(set(filled)),
        "u_g_source": ug_source,
        "window": [float(tw[0]), float(tw[-1])],
        "moment_transfer": transfer,
    }
    return CaseResult(frame=out, row=case_row, info=info, warnings=warnings)


def _metadata_column(texts: list[str]) -> np.ndarray:
    """Numbers (NaN where empty) when every non-empty value is one, else the strings."""
    try:
        return np.array([float(s) if s.strip() else np.nan for s in texts])
    except ValueError:
        return np.array(texts, dtype=object)


def _ingest_job(job: tuple[CaseRow, IngestParams, Reference, Path, str, MomentPoints]) -> CaseResult:
    return ingest_case(*job)


@stage(
    name="ingest",
    inputs={"data": "source:data"},
    outputs=("timeseries.parquet", "cases.parquet", "ingest.json"),
    params=IngestParams,
    uses=("reference", "structure"),
)
def ingest(inputs: dict[str, Any], params: IngestParams, ctx: StageContext) -> dict[str, Any]:
    """Read every case file of the dataset into one long table (SI units, radians, coefficients)."""
    folder = Path(inputs["data"])
    ref = reference_of(ctx.globals)
    section = reference_settings(ctx.globals)
    points = MomentPoints(section.moment_point, section.elastic_axis)
    mode = structure_of(ctx.globals).mode
    rows = read_cases(folder, params.cases)
    cases_file = folder / params.cases
    results = ctx.map(_ingest_job, [(r, params, ref, cases_file, mode, points) for r in rows],
                      label="read case files")
    frames = []
    for res in results:
        for w in res.warnings:
            ctx.warn(w)
        frame = pd.DataFrame(res.frame)
        frame.insert(0, "case_id", res.row["case_id"])
        frames.append(frame)
    timeseries = pd.concat(frames, ignore_index=True)
    cases = pd.DataFrame([res.row for res in results])
    renamed: dict[str, str] = {}
    for c in rows[0].metadata:  # every row has the header's extra columns, in header order
        texts = [str(r.metadata.get(c, "")) for r in rows]
        name = c
        if c in cases.columns:  # e.g. a `k` or `sign` column in cases.csv: ours is derived, keep both
            name = renamed[c] = f"{c}_given"
        cases[name] = _metadata_column(texts)
    per_case = {res.row["case_id"]: res.info for res in results}
    methods = sorted({info["time"]["method"] for info in per_case.values()})
    ctx.note("resampling", methods)
    if points.transfer:
        ctx.note("moment_transfer", f"C_M moved from {points.moment_point:g} c to the elastic axis at "
                                    f"{points.elastic_axis:g} c")
    ctx.note("replaced_steps", {c: i["replaced_steps"] for c, i in per_case.items() if i["replaced_steps"]})
    report = {
        "cases": per_case,
        "columns": dict(params.columns),
        "units": dict(params.units),
        "signs": dict(params.signs),
        "resample": {"dt": params.resample_dt, "method": params.resample_method, "used": methods},
        "reference": {"chord": ref.chord, "span": ref.span, "u_inf": ref.u_inf, "rho": ref.rho,
                      "moment_point": points.moment_point, "elastic_axis": points.elastic_axis},
        "structure_mode": mode,
        "moment_transfer": None if not points.transfer else {
            "from": points.moment_point, "to": points.elastic_axis,
            "formula": "CM(elastic_axis) = CM(moment_point) + (elastic_axis - moment_point) * "
                       "(CL cos(theta) + CD sin(theta)); chord fractions from the leading edge, CM nose-up, "
                       "CL up, CD downstream, theta the pitch angle (rad, nose-up; trim incidence neglected)"},
        "renamed_metadata": renamed,
        "n_cases": len(results),
        "n_rows": len(timeseries),
    }
    return {"timeseries.parquet": timeseries, "cases.parquet": cases, "ingest.json": report}
