"""Readers for Fluent force/motion exports: report files, legacy histories, xy plots, motion text files.

Every reader returns a :class:`RawTable`: the value columns as float64, the integer time-step index
when the file has one, and for each row the 1-based line number it came from (so that later checks,
e.g. a NaN inside the analysed window, can name the line). Clean-ups that the formats need are done
here and reported in ``RawTable.warnings``:

- report files: a junk ``Time Step 0`` row is dropped (``drop_step0``); appended restarts keep the
  LAST copy of each repeated step; after that, flow time must increase with the step;
- legacy histories (time only, CRLF): an appended run whose time goes backwards starts a new
  segment; where segments overlap the later one is kept;
- any format: a final half-written line (wrong field count or an unparsable token) is dropped.

Speed: the numeric body of report files and single-character-delimited text is parsed by
``pyarrow.csv`` (multi-threaded C++, ~10x faster than a Python loop). Only when pyarrow rejects
the body (a malformed row, a spelling of NaN it does not know such as ``1.#QNAN``) do we re-parse
line by line in Python, which is slower but can name the line and the column of the problem.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv

from svgpipe.errors import InputError
from svgpipe.io.numbers import parse_number

__all__ = [
    "INDEX_NAMES",
    "TIME_NAMES",
    "RawTable",
    "read_history_file",
    "read_motion_file",
    "read_report_file",
    "read_xy_file",
    "sniff_format",
]

INDEX_NAMES = ("time step", "time-step", "time_step", "timestep", "step", "iteration")
"""Column names (lower case) recognised as the integer time-step index."""

TIME_NAMES = ("flow-time", "flow time", "flow_time", "time", "t")
"""Column names (lower case) recognised as flow time, in order of preference."""

_QUOTED = re.compile(r'"([^"]*)"')
_TOKEN = re.compile(r'"[^"]*"|[^\s]+')
_NONSPACE = re.compile(rb"\S")


@dataclass(frozen=True)
class RawTable:
    """The numeric content of one export file, cleaned of format artefacts.

    ``data[:, j]`` is column ``columns[j]`` (the index column excluded), ``steps`` the time-step
    index (None if the file has none), ``lines[i]`` the 1-based line number of row ``i``.
    Rows are in increasing step order (increasing time for files without steps).
    """

    file: Path
    fmt: str
    columns: tuple[str, ...]
    data: np.ndarray
    steps: np.ndarray | None
    lines: np.ndarray
    index_name: str | None = None
    name: str = ""
    warnings: tuple[str, ...] = ()
    replaced_steps: int = 0
    dropped_step0: int = 0
    dropped_truncated: int = 0
    sources: tuple[Path, ...] = ()
    """the files the rows came from when there are several (OpenFOAM start-time folders after restarts)"""
    row_source: np.ndarray | None = None
    """index into ``sources`` of each row (None: every row is from ``file``)"""

    @property
    def n_rows(self) -> int:
        return int(self.data.shape[0])

    def where(self, row: int) -> tuple[Path, int]:
        """``(file, 1-based line)`` that row ``row`` was read from (for error messages)."""
        if self.row_source is None or not self.sources:
            return self.file, int(self.lines[row])
        return self.sources[int(self.row_source[row])], int(self.lines[row])

    def column(self, name: str) -> np.ndarray:
        """The values of column ``name`` (KeyError if absent)."""
        return self.data[:, self.columns.index(name)]

    def time_column(self) -> str | None:
        """The flow-time column, found by name (see :data:`TIME_NAMES`), or None."""
        lower = {c.lower(): c for c in self.columns}
        for cand in TIME_NAMES:
            if cand in lower:
                return lower[cand]
        return None


@dataclass
class _Parsed:
    data: np.ndarray
    lines: np.ndarray
    warnings: list[str] = field(default_factory=list)
    dropped_truncated: int = 0


# ----------------------------------------------------------------------------------------------
# body parsing


def _split_lines(body: bytes) -> list[str]:
    return body.decode("utf-8", errors="replace").replace("\r\n", "\n").replace("\r", "\n").split("\n")


def _parse_slow(
    body: bytes,
    *,
    first_line: int,
    names: Sequence[str],
    file: Path,
    splitter: str | None,
) -> _Parsed:
    """Line-by-line parse of the body; names the line/column of any problem.

    ``splitter`` is None for runs of whitespace, else a one-character delimiter. Blank lines are
    skipped. A last line with the wrong field count or an unparsable token is a half-written line:
    dropped with a warning. The same problem on any other line is an :class:`InputError`.
    """
    raw = _split_lines(body)
    if raw and raw[-1] == "":
        raw.pop()
    ncol = len(names)
    rows: list[list[float]] = []
    linenos: list[int] = []
    warnings: list[str] = []
    dropped = 0
    last = max((i for i, s in enumerate(raw) if s.strip()), default=-1)
    for i, text in enumerate(raw):
        if not text.strip():
            continue
        lineno = first_line + i
        toks = text.split() if splitter is None else [t.strip() for t in text.split(splitter)]
        problem: InputError | None = None
        if len(toks) != ncol:
            problem = InputError(
                f"expected {ncol} fields ({' '.join(names)}), found {len(toks)}: {text.strip()[:80]!r}",
                file=file,
                line=lineno,
            )
            values: list[float] = []
        else:
            values = []
            for tok, name in zip(toks, names, strict=True):
                try:
                    values.append(parse_number(tok.strip('"')))
                except ValueError:
                    problem = InputError(
                        f"cannot read {tok!r} as a number", file=file, line=lineno, column=name
                    )
                    break
        if problem is not None:
            if i == last:
                warnings.append(f"{file.name}:{lineno}: dropped a truncated last line {text.strip()[:40]!r}")
                dropped = 1
                break
            raise problem
        rows.append(values)
        linenos.append(lineno)
    data = np.array(rows, dtype=float).reshape(len(rows), ncol)
    return _Parsed(data, np.array(linenos, dtype=np.int64), warnings, dropped)


def _blank_from(raw: bytes, pos: int) -> bool:
    """True if ``raw[pos:]`` holds only whitespace (without copying it)."""
    return _NONSPACE.search(raw, pos) is None


def _parse_fast(
    raw: bytes,
    start: int,
    *,
    first_line: int,
    names: Sequence[str],
    file: Path,
    delimiter: str,
) -> _Parsed:
    """Parse ``raw[start:]`` with pyarrow.csv; fall back to :func:`_parse_slow` on anything unusual.

    Works on offsets into ``raw`` and hands pyarrow a zero-copy buffer: copying a 5 MB body costs
    about as much as parsing it.
    """
    ncol = len(names)
    slow = dict(first_line=first_line, names=names, file=file, splitter=delimiter)
    # Blank lines would shift the line numbers; no need to look for them (a scan costs ~5 % of the
    # parse): with ignore_empty_lines=False pyarrow rejects them and the slow path handles them.
    warnings: list[str] = []
    dropped = 0
    # a half-written last line (Fluent still writing): check it here, so pyarrow sees whole rows only
    end = len(raw)
    while end > start and raw[end - 1] in b"\r\n":
        end -= 1
    cut = max(raw.rfind(b"\n", start, end) + 1, start)
    last = raw[cut:end].decode("utf-8", errors="replace")
    toks = last.split(delimiter)
    last_ok = len(toks) == ncol and all(t.strip() for t in toks)
    if last_ok:
        try:
            [parse_number(t.strip().strip('"')) for t in toks]
        except ValueError:
            last_ok = False
    stop = len(raw)
    if not last_ok:
        n_lines = raw.count(b"\n", start, end) + 1
        warnings.append(
            f"{file.name}:{first_line + n_lines - 1}: dropped a truncated last line {last[:40]!r}"
        )
        dropped = 1
        stop = cut
    if stop <= start or _NONSPACE.search(raw, start, stop) is None:
        return _Parsed(np.empty((0, ncol)), np.empty(0, dtype=np.int64), warnings, dropped)
    gen = [f"c{j}" for j in range(ncol)]
    try:
        table = pacsv.read_csv(
            pa.BufferReader(pa.py_buffer(raw)[start:stop]),
            read_options=pacsv.ReadOptions(column_names=gen, use_threads=True),
            parse_options=pacsv.ParseOptions(delimiter=delimiter, quote_char='"', ignore_empty_lines=False),
            convert_options=pacsv.ConvertOptions(
                column_types={g: pa.float64() for g in gen},
                null_values=[],
                strings_can_be_null=False,
                quoted_strings_can_be_null=False,
            ),
        )
    except (pa.ArrowInvalid, pa.ArrowTypeError):
        parsed = _parse_slow(raw[start:stop], **slow)
        parsed.warnings[:0] = warnings
        parsed.dropped_truncated += dropped
        return parsed
    data = np.empty((table.num_rows, ncol))
    for j, g in enumerate(gen):
        data[:, j] = table.column(g).to_numpy()
    lines = np.arange(first_line, first_line + table.num_rows, dtype=np.int64)
    return _Parsed(data, lines, warnings, dropped)


# ----------------------------------------------------------------------------------------------
# header handling


def _head(raw: bytes, n: int) -> tuple[list[str], int]:
    """The first ``n`` lines (decoded, without line endings) and the byte offset after them."""
    out: list[str] = []
    pos = 0
    for _ in range(n):
        nl = raw.find(b"\n", pos)
        if nl < 0:
            out.append(raw[pos:].decode("utf-8", errors="replace").rstrip("\r"))
            pos = len(raw)
            break
        out.append(raw[pos:nl].decode("utf-8", errors="replace").rstrip("\r"))
        pos = nl + 1
    return out, pos


def _read_bytes(path: Path) -> bytes:
    if not path.exists():
        raise InputError("file does not exist", file=path)
    raw = path.read_bytes()
    if _blank_from(raw, 0):
        raise InputError("empty file", file=path)
    return raw


def sniff_format(path: str | Path) -> str:
    """``"report"``, ``"history"``, ``"xy"`` or ``"motion"``, judged from the first three lines."""
    path = Path(path)
    with open(path, "rb") as f:
        raw = f.read(4096)
    lines = [s.strip() for s in _head(raw, 3)[0]]
    first = lines[0] if lines else ""
    if first.startswith("(title") or first.startswith("(labels"):
        return "xy"
    if first.startswith('"'):
        if len(lines) >= 3 and lines[2].startswith("("):
            return "report"
        if len(lines) >= 2 and lines[1].startswith('"'):
            return "history"
    return "motion"


def _no_rows(path: Path, header_lines: int) -> InputError:
    return InputError("header only, no data rows", file=path, line=header_lines)


# ----------------------------------------------------------------------------------------------
# step-index clean-up


def _finish_indexed(
    path: Path,
    fmt: str,
    names: list[str],
    parsed: _Parsed,
    *,
    index_name: str,
    name: str,
    drop_step0: bool,
) -> RawTable:
    """Split off the index column, drop junk step 0, keep the last copy of repeated steps, check time."""
    data, lines, warnings = parsed.data, parsed.lines, parsed.warnings
    stepf = data[:, 0]
    bad = ~np.isfinite(stepf) | (stepf != np.round(stepf))
    if bad.any():
        i = int(np.argmax(bad))
        raise InputError(
            f"time-step index {float(stepf[i])!r} is not an integer",
            file=path,
            line=int(lines[i]),
            column=index_name,
        )
    steps = stepf.astype(np.int64)
    values = data[:, 1:]
    dropped0 = 0
    if drop_step0 and index_name.lower() != "iteration":
        keep0 = steps != 0
        dropped0 = int((~keep0).sum())
        if dropped0:
            steps, values, lines = steps[keep0], values[keep0], lines[keep0]
    replaced = 0
    if len(steps) > 1 and not bool(np.all(np.diff(steps) > 0)):
        # appended restart(s): keep the LAST copy of each step (np.unique on the reversed order
        # returns the first occurrence there, i.e. the last one in the file), in step order
        _, first_rev = np.unique(steps[::-1], return_index=True)
        keep = len(steps) - 1 - first_rev
        replaced = len(steps) - len(keep)
        steps, values, lines = steps[keep], values[keep], lines[keep]
        warnings.append(f"{path.name}: {replaced} repeated time steps (restart) replaced by their last copy")
    table = RawTable(
        file=path,
        fmt=fmt,
        columns=tuple(names[1:]),
        data=values,
        steps=steps,
        lines=lines,
        index_name=index_name,
        name=name,
        warnings=tuple(warnings),
        replaced_steps=replaced,
        dropped_step0=dropped0,
        dropped_truncated=parsed.dropped_truncated,
    )
    if table.n_rows == 0:
        raise InputError("no data rows left after dropping the Time Step 0 row", file=path)
    _check_time_increasing(table)
    return table


def _check_time_increasing(table: RawTable) -> None:
    tcol = table.time_column()
    if tcol is None or table.n_rows < 2:
        return
    t = table.column(tcol)
    d = np.diff(t)
    bad = ~(d > 0) & np.isfinite(d)
    if bad.any():
        i = int(np.argmax(bad)) + 1
        raise InputError(
            f"time goes backwards or stands still ({float(t[i - 1])!r} then {float(t[i])!r})",
            file=table.file,
            line=int(table.lines[i]),
            column=tcol,
        )


# ----------------------------------------------------------------------------------------------
# public readers


def read_report_file(path: str | Path, *, drop_step0: bool = True) -> RawTable:
    """Read a Fluent report file (``*.out``): 3 header lines, columns from line 3 only.

    ``drop_step0`` drops ``Time Step 0`` rows (written at initialisation, usually junk).
    """
    path = Path(path)
    raw = _read_bytes(path)
    head, pos = _head(raw, 3)
    if len(head) < 3 or not head[2].strip().startswith("("):
        raise InputError(
            'not a report file: line 3 must be the column tuple ("Time Step" ...)',
            file=path,
            line=min(len(head), 3),
        )
    names = _QUOTED.findall(head[2])
    if len(names) < 1:
        raise InputError("no column names in the column tuple", file=path, line=3)
    if len(set(names)) != len(names):
        raise InputError(f"repeated column names in {names}", file=path, line=3)
    if _blank_from(raw, pos):
        raise _no_rows(path, 3)
    parsed = _parse_fast(raw, pos, first_line=4, names=names, file=path, delimiter=" ")
    if parsed.data.shape[0] == 0:
        raise _no_rows(path, 3)
    return _finish_indexed(
        path,
        "report",
        names,
        parsed,
        index_name=names[0],
        name=_QUOTED.findall(head[0])[0] if _QUOTED.findall(head[0]) else "",
        drop_step0=drop_step0,
    )


def read_history_file(path: str | Path) -> RawTable:
    """Read a legacy force-monitor history (2 quoted header lines, ``%.5e`` columns, CRLF).

    A second run appended with no header and time going backwards starts a new segment; where
    segments overlap in time the later one is kept (and the replaced rows are counted).
    """
    path = Path(path)
    raw = _read_bytes(path)
    head, pos = _head(raw, 2)
    if len(head) < 2:
        raise _no_rows(path, len(head))
    names = _QUOTED.findall(head[1])
    if not names:
        raise InputError("no quoted column names on line 2", file=path, line=2)
    body = raw[pos:]
    if _blank_from(body, 0):
        raise _no_rows(path, 2)
    parsed = _parse_slow(body, first_line=3, names=names, file=path, splitter=None)
    if parsed.data.shape[0] == 0:
        raise _no_rows(path, 2)
    t = parsed.data[:, 0]
    back = np.flatnonzero(np.diff(t) <= 0) + 1  # first row of each appended segment
    keep = np.ones(len(t), dtype=bool)
    replaced = 0
    if len(back):
        starts = [0, *back.tolist()]
        ends = [*back.tolist(), len(t)]
        later_min = np.inf
        for s, e in reversed(list(zip(starts, ends, strict=True))):
            seg = np.arange(s, e)
            drop = seg[t[seg] >= later_min]
            keep[drop] = False
            later_min = min(later_min, float(t[s]))
        replaced = int((~keep).sum())
        parsed.warnings.append(
            f"{path.name}: {len(back)} appended run(s) with time going back; {replaced} overlapping rows "
            "replaced by the later run"
        )
    table = RawTable(
        file=path,
        fmt="history",
        columns=tuple(names),
        data=parsed.data[keep],
        steps=None,
        lines=parsed.lines[keep],
        name=(_QUOTED.findall(head[0]) or [""])[0],
        warnings=tuple(parsed.warnings),
        replaced_steps=replaced,
        dropped_truncated=parsed.dropped_truncated,
    )
    return table


def read_xy_file(path: str | Path) -> RawTable:
    """Read a Fluent XY plot file: ``(title ...)``, ``(labels "x" "y")``, then ``((xy/key/label "k") ...)``
    blocks of ``x<tab>y`` pairs. Columns: the x label, then one column per block named by its key.
    All blocks must share the same x values.
    """
    path = Path(path)
    raw = _read_bytes(path)
    lines = _split_lines(raw)
    xname = "x"
    blocks: list[tuple[str, list[list[float]], list[int]]] = []
    current: tuple[str, list[list[float]], list[int]] | None = None
    for i, text in enumerate(lines, start=1):
        s = text.strip()
        if not s:
            continue
        if s.startswith("(labels"):
            labels = _QUOTED.findall(s)
            if labels:
                xname = labels[0]
        elif s.startswith("(title"):
            continue
        elif s.startswith("((xy/key/label"):
            key = (_QUOTED.findall(s) or [f"curve{len(blocks) + 1}"])[0]
            current = (key, [], [])
            blocks.append(current)
        elif s == ")":
            current = None
        elif current is None:
            raise InputError(f"data outside an ((xy/key/label ...) ...) block: {s[:60]!r}", file=path, line=i)
        else:
            toks = s.split()
            if len(toks) != 2:
                raise InputError(f"expected 2 fields (x y), found {len(toks)}: {s[:60]!r}", file=path, line=i)
            try:
                current[1].append([parse_number(toks[0]), parse_number(toks[1])])
            except ValueError:
                raise InputError(f"cannot read {s!r} as numbers", file=path, line=i) from None
            current[2].append(i)
    if not blocks or not any(b[1] for b in blocks):
        raise InputError("no data rows in any xy block", file=path)
    x0 = np.array(blocks[0][1])[:, 0]
    cols = [xname]
    ys = []
    for key, rows, _ in blocks:
        arr = np.array(rows, dtype=float).reshape(-1, 2)
        if arr.shape[0] != len(x0) or not np.array_equal(arr[:, 0], x0):
            raise InputError(
                f"xy block {key!r} has x values different from block {blocks[0][0]!r}", file=path
            )
        cols.append(key)
        ys.append(arr[:, 1])
    if len(set(cols)) != len(cols):
        raise InputError(f"repeated xy block keys {cols[1:]}", file=path)
    table = RawTable(
        file=path,
        fmt="xy",
        columns=tuple(cols),
        data=np.column_stack([x0, *ys]),
        steps=None,
        lines=np.array(blocks[0][2], dtype=np.int64),
    )
    _check_time_increasing_rowwise(table, 0)
    return table


def _check_time_increasing_rowwise(table: RawTable, j: int) -> None:
    t = table.data[:, j]
    d = np.diff(t)
    bad = ~(d > 0) & np.isfinite(d)
    if bad.any():
        i = int(np.argmax(bad)) + 1
        file, line = table.where(i)
        raise InputError(
            f"time goes backwards or stands still ({float(t[i - 1])!r} then {float(t[i])!r})",
            file=file,
            line=line,
            column=table.columns[j],
        )


def _numeric_row(tokens: list[str]) -> bool:
    try:
        [parse_number(t) for t in tokens]
    except ValueError:
        return False
    return bool(tokens)


def read_motion_file(path: str | Path, *, drop_step0: bool = False) -> RawTable:
    """Read a plain text table (UDF ``fprintf`` motion output): a header line of names, then rows.

    Separator: comma if the header has one, else whitespace (names may be quoted to hold spaces).
    Leading ``#`` comment lines are skipped; when the first line after them holds numbers, the LAST
    comment line is the header (``# Time Cd Cl ...``, as OpenFOAM ``forceCoeffs`` writes its
    ``coefficient.dat``, whose column names and order change between versions). A column named like
    a step index (:data:`INDEX_NAMES`) becomes ``steps``; without one, time (:data:`TIME_NAMES`, else
    the first column) must increase.
    """
    path = Path(path)
    raw = _read_bytes(path)
    head, _ = _head(raw, 200)
    n_comment = next((i for i, s in enumerate(head) if not s.lstrip().startswith("#")), len(head))
    after = re.split(r"[,\s]+", head[n_comment].strip()) if n_comment < len(head) else []
    if n_comment and _numeric_row(after):
        header_line = n_comment  # 1-based number of the last comment line
    else:
        header_line = n_comment + 1
    head, pos = _head(raw, header_line)
    header = head[header_line - 1].strip().lstrip("#").strip()
    if "," in header:
        names = [n.strip().strip('"').strip() for n in header.split(",")]
        delimiter: str | None = ","
    else:
        names = [n.strip('"') for n in _TOKEN.findall(header)]
        delimiter = None
    if not names or any(not n for n in names):
        raise InputError(
            f"cannot read column names from the header {header[:80]!r}", file=path, line=header_line
        )
    if len(set(names)) != len(names):
        raise InputError(f"repeated column names in {names}", file=path, line=header_line)
    try:
        [parse_number(n) for n in names]
    except ValueError:
        pass
    else:
        raise InputError(
            "the first line holds numbers, expected a header of column names", file=path, line=header_line
        )
    body = raw[pos:]  # (motion files are small next to report files: a copy is fine here)
    if _blank_from(body, 0):
        raise _no_rows(path, header_line)
    if delimiter is None:
        # whitespace: pyarrow only when the first row is separated by single spaces or single tabs
        first = body.split(b"\n", 1)[0].decode("utf-8", errors="replace").strip("\r")
        for cand in (" ", "\t"):
            if first.split(cand) == first.split() and len(first.split()) == len(names):
                delimiter = cand
                break
    if delimiter is None:
        parsed = _parse_slow(body, first_line=header_line + 1, names=names, file=path, splitter=None)
    else:
        parsed = _parse_fast(
            raw, pos, first_line=header_line + 1, names=names, file=path, delimiter=delimiter
        )
    if parsed.data.shape[0] == 0:
        raise _no_rows(path, header_line)
    idx = next((j for j, n in enumerate(names) if n.lower() in INDEX_NAMES), None)
    if idx is not None:
        order = [idx] + [j for j in range(len(names)) if j != idx]
        parsed.data = parsed.data[:, order]
        return _finish_indexed(
            path,
            "motion",
            [names[j] for j in order],
            parsed,
            index_name=names[idx],
            name="",
            drop_step0=drop_step0,
        )
    table = RawTable(
        file=path,
        fmt="motion",
        columns=tuple(names),
        data=parsed.data,
        steps=None,
        lines=parsed.lines,
        warnings=tuple(parsed.warnings),
        dropped_truncated=parsed.dropped_truncated,
    )
    tcol = table.time_column()
    _check_time_increasing_rowwise(table, 0 if tcol is None else names.index(tcol))
    return table


def columns_listing(tables: Iterable[RawTable]) -> str:
    """``a.out: cl, flow-time; b.csv: h, theta`` for error messages."""
    return "; ".join(f"{t.file.name}: {', '.join(t.columns)}" for t in tables)
