"""The reader interface for Fluent force/motion exports: report files, legacy histories, xy plots,
motion text files.

Every reader returns a :class:`RawTable`: the value columns as float64, the integer time-step index
when the file has one, and for each row the 1-based line number it came from (so that later checks,
e.g. a NaN inside the analysed window, can name the line). Clean-ups that the formats need are done
by the readers, counted in the table and reported once each in ``RawTable.warnings``.

This module gathers the public names; the code lives in
:mod:`svgpipe.io.raw_table` (:class:`RawTable`, the column-name conventions),
:mod:`svgpipe.io.report_read` (report files; with :mod:`svgpipe.io.report_repair` and
:mod:`svgpipe.io.report_body` for files that need whitespace/restart repairs),
:mod:`svgpipe.io.legacy_read` (histories, xy, motion files, :func:`sniff_format`) and
:mod:`svgpipe.io.read_common` (shared parsing helpers, also used by :mod:`svgpipe.io.openfoam_read`).
"""

from __future__ import annotations

from svgpipe.io.legacy_read import read_history_file, read_motion_file, read_xy_file, sniff_format
from svgpipe.io.raw_table import INDEX_NAMES, TIME_NAMES, RawTable, columns_listing

# the helpers' old private names here, for svgpipe.io.openfoam_read (which imports them from this module)
from svgpipe.io.read_common import check_time_increasing_rowwise as _check_time_increasing_rowwise  # noqa: F401
from svgpipe.io.read_common import head_lines as _head  # noqa: F401
from svgpipe.io.read_common import parse_fast as _parse_fast  # noqa: F401
from svgpipe.io.read_common import parse_slow as _parse_slow  # noqa: F401
from svgpipe.io.read_common import read_bytes as _read_bytes  # noqa: F401
from svgpipe.io.report_read import read_report_file

__all__ = [
    "INDEX_NAMES",
    "TIME_NAMES",
    "RawTable",
    "columns_listing",
    "read_history_file",
    "read_motion_file",
    "read_report_file",
    "read_xy_file",
    "sniff_format",
]
