"""The grid's models scored: screened (:mod:`svgpipe.ident.sindy.screening`) or in full
(:mod:`svgpipe.ident.sindy.scoring`), the same selection either way; the one entry point of both."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence

from numpy.typing import NDArray

from svgpipe.ident.sindy.grid import GridResult
from svgpipe.ident.sindy.scoring import (
    ChunkScores,
    ModelScores,
    full_scores,
)
from svgpipe.ident.sindy.screening import complete_models, screened_scores
from svgpipe.ident.sindy.simulator import (
    EvalCase,
    Simulator,
    supports_screening,
)

__all__ = ["complete_scores", "score_supports"]


def score_supports(
    grid: GridResult,
    eval_cases: Sequence[Sequence[EvalCase]],
    simulator: Simulator,
    *,
    map: Callable[..., Iterable[ChunkScores]] = map,  # noqa: A002 - the executor's map
    chunk_size: int = 256,
    per_state: bool = False,
    log_weight: float = 2.0,
    criterion: str = "eq11",
    screening: bool | None = None,
) -> ModelScores:
    """Simulate each distinct model of each fold once on that fold's evaluation cases; a score per model.

    ``eval_cases[f]``: fold f's evaluation cases. Work items (chunks of at most ``chunk_size`` models of
    one fold) go through ``map(score_task, items)`` (builtin map, or the stage context's executor map, which
    is also given a ``label``), results in item order. A model whose simulation diverges (or is not finite)
    gets +inf. ``per_state``: normalize each state's error by its own energy; ``log_weight``: the factor of
    the log term (2 in Eq. 11); ``criterion``: :data:`svgpipe.ident.sindy.criteria.CRITERIA`; see
    :mod:`svgpipe.ident.sindy.criteria`.
    ``screening``: True = screened scoring (:mod:`svgpipe.ident.sindy.screening`; the simulator must support
    it), False = every model simulated nonlinearly, None = screened if the simulator supports it. Both select
    the same grid point with the same scores for it.
    """
    if len(eval_cases) != grid.n_folds:
        raise ValueError(f"{len(eval_cases)} evaluation sets for {grid.n_folds} folds")
    for f, cases in enumerate(eval_cases):
        if not cases:
            raise ValueError(f"fold {f} has no evaluation case")
    screen = supports_screening(simulator) if screening is None else screening
    if screen and not supports_screening(simulator):
        raise ValueError(f"{type(simulator).__name__} cannot screen (needs linear, at_rest and bounded)")
    options = {"per_state": per_state, "log_weight": log_weight, "criterion": criterion}
    if screen:
        return screened_scores(grid, [tuple(c) for c in eval_cases], simulator, map, chunk_size, options)
    return full_scores(grid, eval_cases, simulator, map, chunk_size, options)


def complete_scores(
    grid: GridResult,
    scores: ModelScores,
    which: Sequence[NDArray],
    eval_cases: Sequence[Sequence[EvalCase]],
    simulator: Simulator,
    *,
    map: Callable[..., Iterable[ChunkScores]] = map,  # noqa: A002 - the executor's map
    chunk_size: int = 256,
    per_state: bool = False,
    log_weight: float = 2.0,
    criterion: str = "eq11",
) -> ModelScores:
    """``scores`` with fold f's models ``which[f]`` simulated nonlinearly where the screen did not (a no-op for the
    full scoring): :func:`svgpipe.ident.sindy.screening.complete_models`."""
    if scores.complete is None or all(c.all() for c in scores.complete):
        return scores
    options = {"per_state": per_state, "log_weight": log_weight, "criterion": criterion}
    return complete_models(grid, scores, which, eval_cases, simulator, map, chunk_size, options)
