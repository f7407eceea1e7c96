"""An exclusive lock on a run directory, so two runs never write the same artifacts."""

from __future__ import annotations

import fcntl
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO

from svgpipe.errors import SvgpipeError

LOCK_NAME = ".svgpipe.lock"


def _acquire(path: Path, run_dir: Path) -> IO[str]:
    """Open and lock ``path``; retried when another run removed the file between our open and our lock."""
    while True:
        fh = open(path, "a+")
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            fh.seek(0)
            holder = fh.read().strip() or "?"
            fh.close()
            raise SvgpipeError(
                f"{run_dir}: another svgpipe run (pid {holder}) is using this run directory; "
                "wait for it to finish or choose another output"
            ) from None
        try:
            same = os.stat(path).st_ino == os.fstat(fh.fileno()).st_ino
        except FileNotFoundError:
            same = False
        if same:
            return fh
        fh.close()  # we locked a file the previous holder had already removed: lock the new one


@contextmanager
def run_lock(run_dir: Path) -> Iterator[None]:
    """Hold ``<run_dir>/.svgpipe.lock`` for the duration; a second holder gets a clear error.

    The file is removed when the run ends, however it ends (it is removed while still locked, and a
    waiting run re-checks that the file it locked is still the one on disk)."""
    run_dir.mkdir(parents=True, exist_ok=True)
    path = run_dir / LOCK_NAME
    fh = _acquire(path, run_dir)
    try:
        fh.seek(0)
        fh.truncate()
        fh.write(str(os.getpid()))
        fh.flush()
        yield
    finally:
        path.unlink(missing_ok=True)
        fh.close()
