"""What a run tells the person watching it: a live bar on a terminal, plain log lines otherwise."""

from __future__ import annotations

import sys
import time
from collections.abc import Iterable, Iterator
from typing import TypeVar

from svgpipe.errors import printable

T = TypeVar("T")


class Reporter:
    """Prints stage events and progress; chooses rich output only on an interactive terminal."""

    def __init__(self, *, interactive: bool | None = None, quiet: bool = False) -> None:
        self.interactive = sys.stderr.isatty() if interactive is None else interactive
        self.quiet = quiet
        self._console = None
        if self.interactive and not quiet:
            from rich.console import Console

            self._console = Console(stderr=True)

    def info(self, message: str) -> None:
        if self.quiet:
            return
        message = printable(message)  # (a case_id or column name may hold terminal escapes)
        if self._console is not None:
            self._console.print(message, highlight=False, markup=False)
        else:
            print(message, file=sys.stderr, flush=True)

    def warn(self, stage: str, message: str) -> None:
        text = printable(f"warning [{stage}]: {message}")
        if self._console is not None:
            from rich.text import Text

            self._console.print(Text(text, style="yellow"), highlight=False)
        else:
            print(text, file=sys.stderr, flush=True)

    def progress(self, stage: str, items: Iterable[T], total: int | None, label: str) -> Iterator[T]:
        """Yield from ``items`` with a bar (terminal) or, in logs, a line every 5 s of a long loop."""
        if total is None and hasattr(items, "__len__"):
            total = len(items)  # type: ignore[arg-type]
        desc = printable(f"{stage}: {label}" if label else stage)
        if self.quiet:
            yield from items
            return
        if self._console is not None:
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn, TimeRemainingColumn

            with Progress(
                "[progress.description]{task.description}",
                BarColumn(),
                MofNCompleteColumn(),
                TimeElapsedColumn(),
                "left",
                TimeRemainingColumn(),
                console=self._console,
                transient=True,
            ) as bar:
                task = bar.add_task(desc, total=total)
                for item in items:
                    yield item
                    bar.advance(task)
            return
        start = last = time.monotonic()
        i = 0
        for i, item in enumerate(items, 1):
            yield item
            now = time.monotonic()
            if now - last > 5.0:  # a line every 5 s of a long loop, none for a quick one
                print(f"  {desc}: {i}/{total if total else '?'}{_time_left(now - start, i, total)}",
                      file=sys.stderr, flush=True)
                last = now
        elapsed = time.monotonic() - start
        if elapsed > 5.0:
            print(f"  {desc}: {i}/{total if total else i} done in {elapsed:.0f} s", file=sys.stderr, flush=True)


def plural(n: int, word: str) -> str:
    """``n word`` with the plural s unless n is 1 ("1 warning", "2 warnings")."""
    return f"{n} {word}{'' if n == 1 else 's'}"


def _time_left(elapsed: float, done: int, total: int | None) -> str:
    """``", about 12 s left"`` from the mean time per item so far (empty when unknown)."""
    if not total or done <= 0 or done >= total:
        return ""
    return f", about {elapsed / done * (total - done):.0f} s left"
