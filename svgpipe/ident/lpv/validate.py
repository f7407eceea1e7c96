"""The paper's validation of an SVG model: the coupled ROM (Eq. 1 + the gust model + the SVG model) driven only by
the SVG schedule, from zero initial condition, against the measured total loads.

``fly(forcings)`` is the caller's coupled ROM of its gust model in the run's structure mode (``physics.rom``:
a result with dCL, dCM, h, theta of shape (1, n_cases, n_t)); each forcing carries the case's gust (none for the
SVG cases) and, in mode prescribed, the measured motion. The SVG model's loads are its output y = [dC_L, dC_M] on
each case's samples, with its scheduling signals and input (``physics.svg_coupling``) from

- the measured SVG angle (and rate) for the signals of the angle alone: computed once;
- the wing's heave h (m, up) and pitch theta (rad, nose-up): with ``couple`` (mode free) they are the motion the
  SVG loads themselves cause, so the loads and the flight are iterated to their fixed point
  (``physics.svg_coupling.svg_fixed_point``) from zero motion, as ``svgpipe synth`` makes its coupled truths;
  without it (mode prescribed) the measured motion.

All models and cases that need no iteration are flown in one batched call.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from svgpipe.ident.lpv.library import scheduling_inputs
from svgpipe.physics.indicial import KUESSNER_SEARS_SPARKS, IndicialFunction
from svgpipe.physics.lpv import AnyLpvModel, simulate_lpv
from svgpipe.physics.reference import Reference
from svgpipe.physics.rom_types import CaseForcing
from svgpipe.physics.svg_coupling import (
    PAPER_REFERENCE,
    FixedPointError,
    SvgRecord,
    needs_motion,
    svg_fixed_point,
)


@dataclass(frozen=True)
class SvgModel:
    """An LPV model of the SVG loads with the names of its scheduling signals (matrix order) and input."""

    model: AnyLpvModel
    signals: tuple[str, ...]
    input: str

    @property
    def needs_motion(self) -> bool:
        return needs_motion((*self.signals, self.input))


def svg_model_loads(m: SvgModel, record: SvgRecord, *, ref: Reference = PAPER_REFERENCE,
                    kuessner: IndicialFunction = KUESSNER_SEARS_SPARKS) -> np.ndarray:
    """The model's output (n_t, n_y) on the record's samples, from rest at its first sample."""
    P, u = scheduling_inputs(m.signals, m.input, record, ref=ref, kuessner=kuessner)
    t = np.asarray(record.t, dtype=float)
    return np.asarray(simulate_lpv(m.model, t - t[0], P, u)[0], dtype=float)


def _totals(result: Any, forcings: Sequence[CaseForcing], first: int = 0) -> list[np.ndarray]:
    return [np.column_stack([result.dCL[0, first + j, : len(f.t)], result.dCM[0, first + j, : len(f.t)]])
            for j, f in enumerate(forcings)]


def coupled_totals(models: Sequence[SvgModel], records: Sequence[SvgRecord], forcings: Sequence[CaseForcing],
                   fly: Callable[[list[CaseForcing]], Any], *, couple: bool, ref: Reference = PAPER_REFERENCE,
                   kuessner: IndicialFunction = KUESSNER_SEARS_SPARKS) -> tuple[list[list[np.ndarray]], list[str]]:
    """Total [dC_L, dC_M] (n_t, 2) of the coupled ROM with each SVG model on each case (module docstring):
    ``totals[m][j]``, and the problems met (a fixed point that did not settle: that model's totals are NaN).

    records[j] and forcings[j] describe the same case on the same samples (records: the measured SVG angle and,
    when measured, the motion; forcings: the ROM's input without SVG loads)."""
    totals: list[list[np.ndarray]] = [[] for _ in models]
    problems: list[str] = []
    direct = [i for i, m in enumerate(models) if not (couple and m.needs_motion)]
    batch = [replace(f, extra_loads=svg_model_loads(models[i], r, ref=ref, kuessner=kuessner))
             for i in direct for r, f in zip(records, forcings, strict=True)]
    if batch:
        flown = _totals(fly(batch), batch)
        for k, i in enumerate(direct):
            totals[i] = flown[k * len(records) : (k + 1) * len(records)]
    for i, m in enumerate(models):
        if i in direct:
            continue

        def loads(j: int, h: np.ndarray, theta: np.ndarray, m: SvgModel = m) -> np.ndarray:
            return svg_model_loads(m, replace(records[j], h=h, theta=theta), ref=ref, kuessner=kuessner)

        rest = [replace(f, extra_loads=loads(j, np.zeros(len(f.t)), np.zeros(len(f.t))))
                for j, f in enumerate(forcings)]
        try:
            point = svg_fixed_point(fly, rest, loads)
        except FixedPointError as exc:
            problems.append(f"SVG model {i} scheduled by {', '.join(m.signals)}: {exc}")
            totals[i] = [np.full((len(f.t), 2), np.nan) for f in forcings]
            continue
        if not np.isfinite(point.change):
            problems.append(f"SVG model {i} scheduled by {', '.join(m.signals)}: the coupled ROM diverged")
        totals[i] = _totals(point.result if point.result is not None else fly(point.forcings), point.forcings)
    return totals, problems
