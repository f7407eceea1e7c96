"""User-facing errors.

An :class:`InputError` is bad input (a malformed file, a wrong config key, a missing
column, NaN in a force history). The CLI prints it as one line and exits with code 2;
a traceback is shown only with ``--debug``. Anything else escaping is a bug.
"""

from __future__ import annotations

from pathlib import Path


class SvgpipeError(Exception):
    """Base class of errors meant for the user (exit code 2, no traceback)."""


class InputError(SvgpipeError):
    """Bad input, located as precisely as possible.

    Rendered as ``file:line: column 'c': message`` (each part only when known), or
    ``file: key.path: message`` for config keys.
    """

    def __init__(
        self,
        message: str,
        *,
        file: str | Path | None = None,
        line: int | None = None,
        column: str | None = None,
        key: str | None = None,
    ) -> None:
        self.message = message
        self.file = None if file is None else str(file)
        self.line = line
        self.column = column
        self.key = key
        super().__init__(str(self))

    def __str__(self) -> str:
        where = self.file or ""
        if self.line is not None:
            where = f"{where}:{self.line}" if where else f"line {self.line}"
        parts = [where] if where else []
        if self.key:
            parts.append(self.key)
        if self.column:
            parts.append(f"column '{self.column}'")
        prefix = ": ".join(parts)
        return f"{prefix}: {self.message}" if prefix else self.message


class StageError(Exception):
    """An unexpected exception inside a stage: a bug of ours, not the user's input (exit code 1).

    The CLI prints one line naming the stage and the exception; ``--debug`` shows the traceback.
    """

    def __init__(self, stage: str, error: BaseException) -> None:
        self.stage = stage
        self.error = error
        super().__init__(f"stage '{stage}' failed with an internal error: {type(error).__name__}: {error}")


EXCERPT_CHARS = 80
"""at most this many characters of a file are quoted in an error message"""


def _escaped(c: str) -> str:
    """One character as an excerpt shows it: printable as is, else a repr-like escape."""
    code = ord(c)
    if 0xDC80 <= code <= 0xDCFF:  # an undecodable byte (surrogateescape): show the byte
        return f"\\x{code - 0xDC00:02x}"
    if c in "\\'":
        return "\\" + c
    return c if c.isprintable() else repr(c)[1:-1]


def excerpt(text: str | bytes, limit: int = EXCERPT_CHARS) -> str:
    """``'...'``: ``text`` stripped, quoted, non-printable characters and bytes escaped, at most ``limit``
    characters between the quotes (a longer text is cut and ends in ``...``).

    Safe to print to a terminal whatever the file holds (a binary file sends no escape bytes).
    Printable text comes out as ``repr`` would show it: ``excerpt('2 0.6') == "'2 0.6'"``.
    """
    if isinstance(text, bytes):
        text = text.decode("utf-8", errors="surrogateescape")
    out: list[str] = []
    used = 0
    for c in text.strip():
        e = _escaped(c)
        if used + len(e) > limit:
            while out and used + 3 > limit:
                used -= len(out.pop())
            out.append("...")
            break
        out.append(e)
        used += len(e)
    return "'" + "".join(out) + "'"
