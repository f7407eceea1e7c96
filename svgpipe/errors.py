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


def excerpt(text: str | bytes, limit: int = 80) -> str:
    """A short, printable quote of file content for an error message: non-printable characters escaped
    (``repr`` style, so a binary file sends no control bytes to the terminal), cut to about ``limit``."""
    if isinstance(text, bytes):
        text = text.decode("utf-8", errors="backslashreplace")
    quoted = repr(text[: limit + 1])
    return quoted if len(text) <= limit else quoted[:-1] + "..." + quoted[-1]
