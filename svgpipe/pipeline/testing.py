"""A minimal in-memory :class:`~svgpipe.pipeline.registry.StageContext` for tests and notebooks."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any, TypeVar

T = TypeVar("T")
R = TypeVar("R")


class FakeContext:
    """Collects warnings and notes in lists; maps serially; shows no progress."""

    def __init__(self, globals: dict[str, Any] | None = None) -> None:
        self.globals: dict[str, Any] = dict(globals or {})
        self.warnings: list[str] = []
        self.notes: dict[str, Any] = {}

    def warn(self, message: str) -> None:
        self.warnings.append(message)

    def note(self, key: str, value: Any) -> None:
        self.notes[key] = value

    def progress(self, items: Iterable[T], total: int | None = None, label: str = "") -> Iterator[T]:
        yield from items

    def map(self, func: Callable[[T], R], items: Sequence[T], label: str = "") -> list[R]:
        return [func(item) for item in items]
