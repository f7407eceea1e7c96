"""Scoring the distinct models of the STLSQ grid: coupled-ROM simulations of each fold's evaluation cases and
AIC-hat (Eq. 11, :mod:`svgpipe.ident.aic`).

Each distinct model of each fold is simulated ONCE, in chunks (:class:`ScoreTask`, picklable work items)
mapped through an executor; a model whose simulation diverges gets AIC-hat = +inf. The simulator is a
:class:`Simulator`: :class:`CoupledRomSimulator` drives the batched coupled ROM of :mod:`svgpipe.physics.rom`
from zero initial condition. Loads dC_L, dC_M are dimensionless, t in s.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from svgpipe.ident.aic import (
    aic_from_errors,
    criterion_scores,
    relative_errors,
    residual_samples,
    resolution_floor,
    state_energies,
    state_squared_errors,
)
from svgpipe.ident.grid import GridResult


@dataclass(frozen=True)
class EvalCase:
    """One evaluation case: ``x`` (n_t, 2) the measured [dC_L, dC_M] at times ``t`` (s); ``forcing`` what
    the simulator needs to drive the ROM (a :class:`svgpipe.physics.rom.CaseForcing` for the coupled ROM)."""

    case_id: str
    t: NDArray[np.float64]
    x: NDArray[np.float64]
    forcing: Any = None


class Simulator(Protocol):
    """Simulates many models on many cases from zero initial condition.

    Called as ``simulator(coefficients (n_models, 2, n_terms), cases)``; returns ``(xhat, diverged)``,
    ``xhat[i]`` an array (n_models, n_t_i, 2) for case i, ``diverged`` (n_models, n_cases) bool. Must be
    picklable to run on a process pool or a dask cluster (a frozen dataclass of arrays, say).
    """

    def __call__(self, coefficients: NDArray, cases: Sequence[EvalCase]) -> tuple[list[NDArray], NDArray]: ...


@dataclass(frozen=True)
class CoupledRomSimulator:
    """:class:`Simulator` through the batched coupled structural-aerodynamic ROM (``coupled_rom``).

    ``structure``, ``ref`` and ``rom_kwargs`` (``wagner``, ``kuessner``, ``mode``, ``nonlinear_structure``,
    ...) are passed through; only the dCL, dCM outputs are requested unless ``rom_kwargs`` says otherwise.
    """

    terms: tuple[str, ...]
    structure: Any
    ref: Any
    rom_kwargs: Mapping[str, Any] = field(default_factory=dict)

    def __call__(self, coefficients: NDArray, cases: Sequence[EvalCase]) -> tuple[list[NDArray], NDArray]:
        from svgpipe.physics.rom import coupled_rom  # the physics core; imported where used

        kwargs = {"outputs": ("dCL", "dCM"), **dict(self.rom_kwargs)}
        res = coupled_rom(self.terms, np.asarray(coefficients, dtype=float), [c.forcing for c in cases],
                          structure=self.structure, ref=self.ref, **kwargs)
        xhat = []
        for i, c in enumerate(cases):
            n_t = len(c.t)
            xhat.append(np.stack([res.dCL[:, i, :n_t], res.dCM[:, i, :n_t]], axis=-1))
        return xhat, np.asarray(res.diverged, dtype=bool)


@dataclass(frozen=True)
class ScoreTask:
    """A chunk of one fold's distinct models to simulate and score (a picklable work item)."""

    fold: int
    start: int
    coefficients: NDArray[np.float64]
    d: NDArray[np.int64]
    cases: tuple[EvalCase, ...]
    simulator: Any
    per_state: bool = False
    log_weight: float = 2.0
    criterion: str = "eq11"
    """svgpipe.ident.aic.CRITERIA: Eq. 11 (with per_state / log_weight) or an effective-sample criterion"""


@dataclass(frozen=True)
class ChunkScores:
    fold: int
    start: int
    aic_hat: NDArray[np.float64]
    diverged: NDArray[np.bool_]
    errors: NDArray[np.float64]
    stats: NDArray[np.float64] | None = None
    """effective-sample criteria: (n_models, 3, n_states) of svgpipe.ident.aic.residual_statistics, without
    the effective samples (NaN: only the best model's count is needed); their scores need the whole fold and
    are made in score_supports (aic_hat is NaN here)"""
    best: NDArray[np.float64] | None = None
    """effective-sample criteria: (2, n_states) the chunk's smallest error per state and the effective samples
    of that model's residual"""


def score_task(task: ScoreTask) -> ChunkScores:
    """Simulate one chunk of models on the fold's evaluation cases and compute AIC-hat (Eq. 11)."""
    xhat, diverged = task.simulator(task.coefficients, task.cases)
    n_models = task.coefficients.shape[0]
    diverged = np.asarray(diverged, dtype=bool).reshape(n_models, len(task.cases))
    errors = np.empty((n_models, len(task.cases)))
    aic = np.empty(n_models)
    ts = [c.t for c in task.cases]
    xs = [c.x for c in task.cases]
    per_fold = task.criterion != "eq11"
    stats = best = None
    if per_fold:  # per-state errors from one pass over the residuals; the energies once per chunk
        floor = resolution_floor(ts, xs)
        den = state_energies(ts, xs)
        stats = np.empty((n_models, 3, floor.size))
    for m in range(n_models):
        if not per_fold:
            errors[m] = relative_errors(ts, xs, [xh[m] for xh in xhat], per_state=task.per_state)
            errors[m, diverged[m]] = np.inf
            aic[m] = aic_from_errors(errors[m], int(task.d[m]), task.log_weight)
            continue
        num = state_squared_errors(ts, xs, [xh[m] for xh in xhat])
        num[diverged[m]] = np.inf
        errors[m] = (num / den).mean(axis=1) if task.per_state else num.sum(axis=1) / den.sum(axis=1)
        stats[m, 0], stats[m, 1], stats[m, 2] = (num / den).mean(axis=0), np.nan, floor
        aic[m] = np.inf if not np.isfinite(stats[m, 0]).all() else np.nan
    if per_fold:  # the effective samples of this chunk's best model per state (the fold's reference candidate)
        best = np.full((2, floor.size), np.inf)
        for s in range(floor.size):
            e = np.where(np.isfinite(stats[:, 0, s]), stats[:, 0, s], np.inf)
            if np.isfinite(e).any():
                k = int(np.argmin(e))
                best[:, s] = e[k], residual_samples(ts, [x[:, s] for x in xs], [xh[k, :, s] for xh in xhat])[0]
    return ChunkScores(task.fold, task.start, aic, diverged.any(axis=1) | np.isposinf(aic), errors, stats, best)


@dataclass(frozen=True)
class ModelScores:
    """Per fold: AIC-hat, diverged flag and per-eval-case relative errors of each distinct model."""

    eval_ids: tuple[tuple[str, ...], ...]
    aic_hat: tuple[NDArray[np.float64], ...]
    diverged: tuple[NDArray[np.bool_], ...]
    errors: tuple[NDArray[np.float64], ...]
    stats: tuple[NDArray[np.float64], ...] | None = None
    """effective-sample criteria: per fold (n_models, 3, n_states) residual statistics (svgpipe.ident.aic)"""
    reference: tuple[NDArray[np.float64], ...] | None = None
    """effective-sample criteria: per fold the reference effective sample count per state"""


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
) -> ModelScores:
    """Simulate each distinct model of each fold once on that fold's evaluation cases; AIC-hat per model.

    ``eval_cases[f]``: fold f's evaluation cases. Work items (chunks of at most ``chunk_size`` models of
    one fold) go through ``map(score_task, items)`` (builtin map, or the stage context's executor map),
    results in item order. A model whose simulation diverges (or is not finite) gets AIC-hat = +inf.
    ``per_state``: normalize each state's error by its own energy; ``log_weight``: the factor of the log
    term (2 in Eq. 11); ``criterion``: :data:`svgpipe.ident.aic.CRITERIA`; see :mod:`svgpipe.ident.aic`.
    """
    if len(eval_cases) != grid.n_folds:
        raise ValueError(f"{len(eval_cases)} evaluation sets for {grid.n_folds} folds")
    tasks = []
    for f, models in enumerate(grid.models):
        cases = tuple(eval_cases[f])
        if not cases:
            raise ValueError(f"fold {f} has no evaluation case")
        for start in range(0, len(models), chunk_size):
            chunk = models[start:start + chunk_size]
            tasks.append(ScoreTask(f, start, np.stack([m.coefficients for m in chunk]),
                                   np.array([m.d for m in chunk], dtype=np.int64), cases, simulator,
                                   per_state, log_weight, criterion))
    results = list(map(score_task, tasks))
    aic = [np.empty(len(m)) for m in grid.models]
    div = [np.empty(len(m), dtype=bool) for m in grid.models]
    err = [np.empty((len(m), len(eval_cases[f]))) for f, m in enumerate(grid.models)]
    stats: list[NDArray] | None = None
    best = [np.full((2, 1), np.inf) for _ in grid.models]
    for r in results:
        sl = slice(r.start, r.start + len(r.aic_hat))
        aic[r.fold][sl], div[r.fold][sl], err[r.fold][sl] = r.aic_hat, r.diverged, r.errors
        if r.stats is not None:
            if stats is None:
                stats = [np.empty((len(m),) + r.stats.shape[1:]) for m in grid.models]
                best = [np.full((2, r.stats.shape[2]), np.inf) for _ in grid.models]
            stats[r.fold][sl] = r.stats
            better = r.best[0] < best[r.fold][0]  # the first of equal minima, like argmin over the fold
            best[r.fold][:, better] = r.best[:, better]
    reference = None
    if stats is not None:  # effective-sample criteria: one reference sample count per fold and state
        reference = [np.maximum(np.where(np.isfinite(b[0]), b[1], 1.0), 1.0) for b in best]
        for f, models in enumerate(grid.models):
            d_state = np.array([m.support.sum(axis=1) for m in models])
            aic[f] = criterion_scores(criterion, stats[f], d_state, reference[f])
    return ModelScores(eval_ids=tuple(tuple(c.case_id for c in ec) for ec in eval_cases),
                       aic_hat=tuple(aic), diverged=tuple(div), errors=tuple(err),
                       stats=None if stats is None else tuple(stats),
                       reference=None if reference is None else tuple(reference))
