"""Read one case of a dataset (a row of ``cases.csv``) into canonical signals: SI units, radians, coefficients.

Per case (see :mod:`svgpipe.io.dataset.cases` for the case table):

1. read each file (report ``.out``, legacy history, ``.xy``, motion CSV/whitespace, OpenFOAM ``forceCoeffs``;
   sniffed, or by the case table's ``format`` column), with the clean-ups of :mod:`svgpipe.io.fluent.read`
   (junk step 0, restarts, truncated last line);
2. find each configured column (``columns``: canonical signal -> column name) in the files; files with a
   step index are joined on it (inner join, never on float time); a file without one (legacy history, xy)
   is interpolated on its own flow time onto the joined time base;
3. keep the analysed window (``window`` or the case's ``window_start``/``window_end``); a non-finite value
   there is an error naming file, line and column;
4. convert units (``units``) and signs (``signs``) to the canonical ones (:mod:`svgpipe.io.dataset.units`);
   forces/moments become coefficients with the reference values;
5. the moment reference: when the data's moment point differs from the model's elastic axis, C_M is
   transferred with C_L (and ``CD`` when mapped) and the pitch angle (:func:`svgpipe.io.dataset.units.transfer_moment`);
6. time base (``resample_dt``): ``auto`` keeps a uniform step (time rebuilt from the step index to remove
   print jitter) and resamples a non-uniform one onto a uniform grid with the finest step, using
   ``resample_method`` (default C2 cubic spline); a number forces that step; ``None`` never resamples (a
   uniform step's time is still rebuilt from the step index, a non-uniform one is kept as read, with a warning);
7. the gust ``u_g`` is rebuilt from the case row with Eq. 4 (``u_g_dot`` exact), unless a column is mapped
   to ``u_g`` (then ``u_g_dot`` is NaN here and computed by the ``differentiate`` stage).

With ``mode="clamped"`` the motion signals ``h`` and ``theta`` may be absent (they are 0; non-zero motion
there gives a warning). Signals not mapped to a column are 0; a signal mapped but absent from a case's files
is an error unless it is in ``optional`` or the case is ``kind: steady``. A steady case without a flow-time
column (a RANS run indexed by ``Iteration``) gets ``t`` = the iteration index.
"""

from __future__ import annotations

import difflib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from svgpipe.errors import InputError
from svgpipe.io.dataset.cases import CaseRow
from svgpipe.io.dataset.formats import read_table
from svgpipe.io.dataset.restart_pieces import merge_listed_restarts
from svgpipe.io.dataset.timebase import auto_dt, interpolator, join_steps, regular_time, resample
from svgpipe.io.dataset.units import CANONICAL, MOTION, transfer_moment, unit_factor
from svgpipe.io.raw_table import RawTable, columns_listing
from svgpipe.physics.gust import gust_1cos, gust_k_from_H, k_class
from svgpipe.physics.reference import Reference


@dataclass(frozen=True)
class CaseOptions:
    """How to read a case's files: the ``ingest`` config section (see the module docstring)."""

    columns: Mapping[str, str]
    units: Mapping[str, str] = field(default_factory=dict)
    signs: Mapping[str, int] = field(default_factory=dict)
    optional: Sequence[str] = ("theta_svg",)
    dt: float | None = None
    resample_dt: str | float | None = "auto"
    resample_method: str = "cubic"
    window: tuple[float | None, float | None] | None = None
    drop_step0: bool = True


@dataclass(frozen=True)
class MomentPoints:
    """Where the data's C_M is taken (``moment_point``) and where the model's is (``elastic_axis``),
    fractions of chord from the leading edge (config ``reference``)."""

    moment_point: float = 0.5
    elastic_axis: float = 0.5

    @property
    def transfer(self) -> bool:
        return self.moment_point != self.elastic_axis


@dataclass
class CaseResult:
    """One ingested case: its columns (canonical order), its case-table row and manifest facts.

    ``warnings`` are the case's own (join, time base, motion); the readers' repairs of its files are in
    ``info["repairs"]`` (file name -> {repair kind: count}) and every message in ``info["warnings"]``."""

    frame: dict[str, np.ndarray]
    row: dict[str, Any]
    info: dict[str, Any]
    warnings: list[str] = field(default_factory=list)


@dataclass
class _Case:
    """What the steps of :func:`read_case` hand on to each other."""

    row: CaseRow
    tables: list[RawTable]
    cases_file: Path
    warnings: list[str]

    def error(self, message: str, **where: Any) -> InputError:
        """An error located at the case's row of the case table."""
        return InputError(f"case {self.row.case_id!r}: {message}", file=self.cases_file, line=self.row.line,
                          **where)


def _missing(sig: str, col: str, case: _Case) -> InputError:
    have = [c for t in case.tables for c in t.columns]
    # same report definition on another zone (cl vs cl(wing)) first, then a near spelling
    close = [c for c in have if c.split("(")[0] == col.split("(")[0]] or difflib.get_close_matches(col, have, n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    msg = (f"column {col!r} (ingest.columns.{sig}) is not in the file{hint}; columns there: "
           f"{columns_listing(case.tables)}")
    if len(case.tables) == 1:
        return InputError(msg, file=case.tables[0].file, column=col)
    return case.error(msg, column="files")


def _locate(case: _Case, col: str) -> int | None:
    return next((i for i, tb in enumerate(case.tables) if col in tb.columns), None)


def _find_columns(case: _Case, mapping: Mapping[str, str], optional: set[str]
                  ) -> tuple[dict[str, tuple[int, str]], list[str]]:
    """(signal -> (file index, column), signals filled with 0)."""
    where: dict[str, tuple[int, str]] = {}
    filled: list[str] = [s for s in MOTION if s not in mapping and s != "u_g"]
    for sig, col in mapping.items():
        i = _locate(case, col)
        if i is None:
            if sig in optional:
                filled.append(sig)
                continue
            raise _missing(sig, col, case)
        where[sig] = (i, col)
    return where, filled


def _time_file(case: _Case, time_col: str | None) -> tuple[int | None, str | None]:
    """The file and column of flow time: the mapped column, else the first stepped file with a time column."""
    if time_col is not None:
        ti = _locate(case, time_col)
        if ti is None:
            raise _missing("t", time_col, case)
        return ti, time_col
    cands = [i for i, tb in enumerate(case.tables) if tb.time_column() is not None]
    cands.sort(key=lambda i: case.tables[i].steps is None)
    ti = cands[0] if cands else None
    return ti, (case.tables[ti].time_column() if ti is not None else None)


def _join(case: _Case, stepped: list[int]) -> tuple[np.ndarray | None, dict[int, np.ndarray]]:
    """Join the stepped files on the step index: (common steps, rows of each file)."""
    if not stepped:
        return None, {}
    base_steps, rows_of = join_steps([case.tables[i].steps for i in stepped])
    picks = dict(zip(stepped, rows_of, strict=True))
    for i, r in picks.items():
        lost = case.tables[i].n_rows - len(r)
        if lost and len(stepped) > 1:
            steps = "1 time step" if lost == 1 else f"{lost} time steps"
            case.warnings.append(f"case {case.row.case_id}: {case.tables[i].file.name}: {steps} not present in every "
                                 "file of the case dropped by the join on the step index")
    if len(base_steps) == 0:
        raise case.error("the files have no time step in common", column="files")
    return base_steps, picks


def _flow_time(case: _Case, options: CaseOptions, ti: int | None, time_col: str | None,
               base_steps: np.ndarray | None, picks: dict[int, np.ndarray], stepped: list[int]) -> np.ndarray:
    """Flow time (in the file's unit) of the joined rows."""
    if ti is not None and case.tables[ti].steps is None and stepped:
        raise case.error(f"flow time comes from {case.tables[ti].file.name}, which has no step index, but other "
                         "files are joined on the step index; map ingest.columns.t to a column of a stepped file",
                         column="files")
    if ti is not None:
        tb = case.tables[ti]
        t_rows = picks.get(ti, np.arange(tb.n_rows))
        t = tb.column(time_col)[t_rows]
        bad = ~np.isfinite(t)
        if bad.any():
            k = int(np.argmax(bad))
            file, line = tb.where(int(t_rows[k]))
            raise InputError(f"non-finite flow time {float(t[k])!r}", file=file, line=line, column=time_col)
        return t
    if options.dt is not None and base_steps is not None:
        return base_steps * float(options.dt)
    if case.row.kind == "steady" and base_steps is not None:
        # a steady (RANS) run has iterations, not flow time: its index stands in for t
        case.warnings.append(f"case {case.row.case_id}: no flow-time column in a steady case; t = iteration index")
        return base_steps.astype(float)
    raise case.error(f"no flow-time column in the case files ({columns_listing(case.tables)}); map one with "
                     "ingest.columns.t, or give ingest.dt for t = step * dt", column="files")


def _window_mask(case: _Case, options: CaseOptions, t: np.ndarray) -> np.ndarray:
    row = case.row
    lo = row.window_start if row.window_start is not None else (options.window or (None, None))[0]
    hi = row.window_end if row.window_end is not None else (options.window or (None, None))[1]
    mask = np.ones(len(t), dtype=bool)
    if lo is not None:
        mask &= t >= lo
    if hi is not None:
        mask &= t <= hi
    if mask.sum() < 3:
        raise InputError(f"case {row.case_id!r}: fewer than 3 samples in the analysed window [{lo}, {hi}] s",
                         file=case.cases_file, line=row.line)
    return mask


def _non_finite(tb: RawTable, values: np.ndarray, rows: np.ndarray | None, mask: np.ndarray | slice, col: str
                ) -> None:
    """InputError at the first non-finite value; ``values`` = column[rows][mask] (rows None: every row)."""
    if np.isfinite(values).all():
        return
    k = int(np.argmax(~np.isfinite(values)))
    rows = (np.arange(tb.n_rows) if rows is None else rows)[mask]
    file, line = tb.where(int(rows[k]))
    raise InputError(f"non-finite value {float(values[k])!r} inside the analysed window", file=file, line=line,
                     column=col)


def _interpolated(case: _Case, tb: RawTable, col: str, tw: np.ndarray, t_factor: float, method: str) -> np.ndarray:
    """A column of a file without a step index, interpolated on its own flow time onto ``tw``."""
    v = tb.column(col)
    own_t_col = tb.time_column()
    if own_t_col is None:
        raise InputError(f"case {case.row.case_id!r}: {tb.file.name} has neither a step index nor a flow-time "
                         f"column; columns: {', '.join(tb.columns)}", file=tb.file)
    own_t = tb.column(own_t_col) * t_factor
    inside = (own_t >= tw[0]) & (own_t <= tw[-1])
    _non_finite(tb, np.where(inside, v, 0.0), None, slice(None), col)
    if own_t[0] > tw[0] + 1e-9 * max(1.0, abs(tw[0])) or own_t[-1] < tw[-1] - 1e-9 * max(1.0, abs(tw[-1])):
        raise InputError(f"covers flow time [{own_t[0]:g}, {own_t[-1]:g}] s but case {case.row.case_id!r} "
                         f"needs [{tw[0]:g}, {tw[-1]:g}] s", file=tb.file, column=col)
    if int(inside.sum()) == len(tw) and np.array_equal(own_t[inside], tw):
        return v[inside]  # the same flow times (e.g. OpenFOAM loads + a motion file)
    ok = np.isfinite(v)
    return interpolator(own_t[ok], v[ok][:, None], method)(np.clip(tw, own_t[ok][0], own_t[ok][-1]))[:, 0]


def _signals(case: _Case, where: dict[str, tuple[int, str]], picks: dict[int, np.ndarray], base_table: int,
             stepped: list[int], mask: np.ndarray, tw: np.ndarray, t_factor: float, method: str
             ) -> dict[str, np.ndarray]:
    """The mapped columns on the analysed window, in the files' units."""
    signals: dict[str, np.ndarray] = {}
    for sig, (i, col) in where.items():
        tb = case.tables[i]
        if i in picks or (i == base_table and not stepped):
            r = picks.get(i)
            vals = tb.column(col)
            if r is not None and len(r) != tb.n_rows:  # the join dropped rows (r is sorted and unique)
                vals = vals[r]
            if not mask.all():
                vals = vals[mask]
            _non_finite(tb, vals, r, mask, col)
            signals[sig] = vals  # a view of the file's column when nothing was dropped
        else:
            signals[sig] = _interpolated(case, tb, col, tw, t_factor, method)
    return signals


def _convert(signals: dict[str, np.ndarray], options: CaseOptions, ref: Reference) -> None:
    """Units and signs to the canonical ones, in place (t is converted separately)."""
    for sig in list(signals):
        try:
            factor = unit_factor(sig, options.units.get(sig), ref)
        except ValueError as exc:
            raise InputError(str(exc), key=f"ingest.units.{sig}") from None
        scale = factor * options.signs.get(sig, 1)
        if scale != 1.0:  # (x * 1.0 is x: no copy of a column already in SI units)
            signals[sig] = signals[sig] * scale


def _moment_transfer(signals: dict[str, np.ndarray], points: MomentPoints) -> dict[str, Any] | None:
    """C_M about the elastic axis (see :func:`svgpipe.io.dataset.units.transfer_moment`), in place."""
    if not (points.transfer and "CM" in signals):
        return None
    zero = np.zeros_like(signals["CM"])
    signals["CM"] = transfer_moment(signals["CM"], signals["CL"], x_from=points.moment_point,
                                    x_to=points.elastic_axis, theta=signals.get("theta", zero),
                                    cd=signals.get("CD", zero))
    return {"from": points.moment_point, "to": points.elastic_axis, "uses_CD": "CD" in signals,
            "uses_theta": "theta" in signals,
            "formula": "CM(to) = CM(from) + (to - from) * (CL cos(theta) + CD sin(theta))"}


def _time_base(case: _Case, options: CaseOptions, tw: np.ndarray, idx: np.ndarray, signals: dict[str, np.ndarray]
               ) -> tuple[np.ndarray, dict[str, np.ndarray], dict[str, Any]]:
    """(t, signals on t, how the time base was made); the signals as given when no resampling is needed."""
    tbase = regular_time(tw, idx)
    if options.resample_dt is None or (options.resample_dt == "auto" and tbase.uniform):
        if tbase.uniform:
            return tbase.t, signals, {"method": "uniform step: time rebuilt from the step index", "dt": tbase.dt,
                                "max_print_jitter": tbase.max_jitter}
        case.warnings.append(f"case {case.row.case_id}: non-uniform time step kept as read (resample_dt: null)")
        return tw, signals, {"method": "non-uniform, kept as read (resample_dt: null)",
                             "dt": float(np.median(np.diff(tw)))}
    t_in = tbase.t if tbase.uniform else tw
    dt = auto_dt(t_in) if options.resample_dt == "auto" else float(options.resample_dt)
    names = list(signals)
    Y = np.column_stack([signals[s] for s in names]) if names else np.empty((len(tw), 0))
    t_out, Y_out = resample(t_in, Y, dt, options.resample_method)
    d = np.diff(tw)
    if not tbase.uniform:
        case.warnings.append(f"case {case.row.case_id}: non-uniform time step ({d.min():.6g} .. {d.max():.6g} s) "
                             f"resampled onto dt = {dt:.6g} s ({options.resample_method} interpolation)")
    info = {"method": f"resampled onto a uniform grid on flow time ({options.resample_method} interpolation, scipy)",
            "dt": dt, "source_dt_min": float(d.min()), "source_dt_max": float(d.max()), "n_source": len(tw)}
    return t_out, {s: Y_out[:, j] for j, s in enumerate(names)}, info


def _canonical_frame(row: CaseRow, t_out: np.ndarray, signals: dict[str, np.ndarray], ref: Reference
                     ) -> tuple[dict[str, np.ndarray], str]:
    """(canonical columns on t_out with the gust of Eq. 4, where u_g came from); signals: name -> values on t_out."""
    out: dict[str, np.ndarray] = {"t": t_out}
    n = len(t_out)
    for s in CANONICAL:
        out[s] = signals[s] if s in signals else np.zeros(n)
    if "u_g" in signals:
        ug_source = "column"
        out["u_g_dot"] = np.full(n, np.nan)
    elif row.has_gust:
        ug_source = "eq4"
        out["u_g"], out["u_g_dot"] = gust_1cos(t_out, amplitude=row.gust_amplitude, H=float(row.gust_H),
                                               t0=float(row.gust_t0), ref=ref)
    else:
        ug_source = "none"
        out["u_g_dot"] = np.zeros(n)
    for s, v in signals.items():
        if s not in CANONICAL:
            out[s] = v
    return out, ug_source


def _check_gust(case: _Case, t_out: np.ndarray, ref: Reference) -> None:
    """Physical plausibility of the case row's gust against the reference and the data (else the model is
    silently wrong: a gust outside the record is u_g = 0, an amplitude of 1e308 a model with no terms)."""
    row = case.row
    if not row.has_gust:
        return
    H, t0, amp = float(row.gust_H), float(row.gust_t0), float(row.gust_amplitude)
    if not abs(amp) < ref.u_inf:
        raise case.error(f"gust_amplitude {amp:g} m/s is not below u_inf = {ref.u_inf:g} m/s (|A_g|/u_inf = "
                         f"{abs(amp) / ref.u_inf:.3g}); the model is for small gusts, |A_g|/u_inf < 1",
                         column="gust_amplitude")
    dt = float(t_out[1] - t_out[0]) if len(t_out) > 1 else 0.0
    duration = 2.0 * H / ref.u_inf
    if not duration >= 4.0 * dt:
        raise case.error(f"gust_H {H:g} m passes the wing in {duration:.3g} s, less than 4 time steps of the data "
                         f"(dt = {dt:.3g} s): H must be at least 2 u_inf dt = {2 * ref.u_inf * dt:.3g} m",
                         column="gust_H")
    if not (t0 < t_out[-1] and t0 + duration > t_out[0]):
        raise case.error(f"the gust (gust_t0 = {t0:g} s, passing in {duration:.3g} s) is outside the case's flow "
                         f"time {t_out[0]:g} .. {t_out[-1]:g} s", column="gust_t0")


def _case_row(row: CaseRow, t_out: np.ndarray, ug_source: str, ref: Reference) -> dict[str, Any]:
    """The case's row of ``cases.parquet``: design parameters and what was read."""
    k = float(gust_k_from_H(row.gust_H, ref)) if row.has_gust else float("nan")
    n = len(t_out)
    return {
        "case_id": row.case_id, "kind": row.kind, "gust_amplitude": row.gust_amplitude,
        "gust_H": np.nan if row.gust_H is None else row.gust_H,
        "gust_t0": np.nan if row.gust_t0 is None else row.gust_t0,
        "k": k, "sign": int(np.sign(row.gust_amplitude)),
        "k_class": "" if not row.has_gust else k_class(k),  # the CV strata's own rule (ident.sindy.folds)
        "n_samples": n, "dt": float(t_out[1] - t_out[0]) if n > 1 else float("nan"),
        "t_start": float(t_out[0]), "t_end": float(t_out[-1]), "u_g_source": ug_source,
        "files": ";".join(f.name for f in row.files),
    }


def read_case(row: CaseRow, options: CaseOptions, ref: Reference, cases_file: Path, mode: str = "free",
              points: MomentPoints = MomentPoints()) -> CaseResult:
    """Read one case (steps 1-7 of the module docstring). Raises :class:`InputError` for bad input.

    ``mode`` is the config's ``structure.mode``: with ``clamped`` the motion signals may be absent
    (they are 0). ``points``: C_M is transferred from the moment point to the elastic axis.
    """
    tables = [read_table(f, fmt=row.format_of(i), drop_step0=options.drop_step0) for i, f in enumerate(row.files)]
    pre: list[str] = []
    tables = merge_listed_restarts(row, tables, pre)
    case = _Case(row, tables, cases_file, pre)
    mapping = dict(options.columns)
    time_col = mapping.pop("t", None)
    # a steady case's missing moment or motion is 0 (a RANS run that reports lift only)
    optional = set(options.optional) | (set(MOTION) | {"CM"} if row.kind == "steady" else set())
    if mode == "clamped":
        optional |= {"h", "theta"}
    where, filled = _find_columns(case, mapping, optional)
    ti, time_col = _time_file(case, time_col)
    used = sorted({i for i, _ in where.values()} | ({ti} if ti is not None else set()))
    stepped = [i for i in used if tables[i].steps is not None]
    base_steps, picks = _join(case, stepped)
    t = _flow_time(case, options, ti, time_col, base_steps, picks, stepped)
    try:
        t_factor = unit_factor("t", options.units.get("t"), ref)
    except ValueError as exc:
        raise InputError(str(exc), key="ingest.units.t") from None
    t = t * t_factor  # the window and every later step are in s
    mask = _window_mask(case, options, t)
    tw = t[mask]
    base_table = ti if ti is not None else stepped[0]
    signals = _signals(case, where, picks, base_table, stepped, mask, tw, t_factor, options.resample_method)
    _convert(signals, options, ref)
    transfer = _moment_transfer(signals, points)
    if mode == "clamped":
        moving = [s for s in ("h", "theta") if s in signals and float(np.max(np.abs(signals[s]))) > 0.0]
        if moving:
            case.warnings.append(f"case {row.case_id}: structure: clamped, but {', '.join(moving)} is not zero in "
                                 "the files; the ROM ignores the motion (use structure: prescribed for a moving wing)")
    idx = (np.arange(len(t)) if base_steps is None else base_steps)[mask]
    t_out, on_t_out, time_info = _time_base(case, options, tw, idx, signals)
    _check_gust(case, t_out, ref)
    out, ug_source = _canonical_frame(row, t_out, on_t_out, ref)
    info = {
        "files": [f.name for f in row.files], "formats": [tb.fmt for tb in tables],
        "replaced_steps": sum(tb.replaced_steps for tb in tables),
        "dropped_step0": sum(tb.dropped_step0 for tb in tables),
        "dropped_truncated": sum(tb.dropped_truncated for tb in tables),
        "warnings": [f"case {row.case_id}: {w}" for tb in tables for w in tb.warnings] + case.warnings,
        "repairs": {tb.file.name: tb.repairs for tb in tables if tb.repairs},
        "time": time_info, "filled_zero": sorted(set(filled)),
        "u_g_source": ug_source, "window": [float(tw[0]), float(tw[-1])], "moment_transfer": transfer,
    }
    return CaseResult(frame=out, row=_case_row(row, t_out, ug_source, ref), info=info, warnings=case.warnings)
