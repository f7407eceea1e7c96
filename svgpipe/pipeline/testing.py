"""A minimal in-memory :class:`~svgpipe.pipeline.registry.StageContext` for tests and notebooks."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any, TypeVar

T = TypeVar("T")
R = TypeVar("R")


class FakeContext:
    """Collects warnings and notes; maps serially; shows no progress but records what would be shown:
    ``mapped`` the label of every ``map`` call, ``shown`` the (label, total) of every ``progress`` call, in order."""

    def __init__(self, globals: dict[str, Any] | None = None) -> None:
        self.globals: dict[str, Any] = dict(globals or {})
        self.warnings: list[str] = []
        self.notes: dict[str, Any] = {}
        self.mapped: list[str] = []
        self.shown: list[tuple[str, int | None]] = []

    def warn(self, message: str) -> None:
        self.warnings.append(message)

    def note(self, key: str, value: Any) -> None:
        self.notes[key] = value

    def progress(self, items: Iterable[T], total: int | None = None, label: str = "") -> Iterator[T]:
        self.shown.append((label, total))
        return iter(items)

    def map(self, func: Callable[[T], R], items: Sequence[T], label: str = "") -> list[R]:
        self.mapped.append(label)
        return [func(item) for item in items]
