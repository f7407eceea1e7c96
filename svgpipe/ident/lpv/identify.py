"""The LPV model of one gust model's SVG residual loads, as the ``lpv`` stage makes it: the paper's fixed form or
the sparse selection, the output-error LTI baseline of the same size, and the frozen-p analysis.

Records: ``physics.svg_coupling.SvgRecord`` per training case (t in s from the case's first sample, y = residual
[dC_L, dC_M], theta_SVG in rad and its rate in rad/s, h in m positive up and theta in rad positive nose-up when
measured). ``LpvSettings.scheduling``:

- ``"paper"``: Eq. 18 as printed, p = u = z_K(theta_SVG) (rad), every block scheduled. With an integer
  ``states`` this is ``fit_lpv(cases, states)`` (today's fit, unchanged); with ``states = "auto"`` the state count
  is chosen from ``sweep`` by ``criterion`` (``ident.lpv.select`` with the paper's signal and blocks fixed).
- ``"auto"``: ``ident.lpv.select``: scheduling signals (``signals``, default every measured candidate), the input
  (``inputs``), the scheduled blocks and the state count (``sweep``, or the integer ``states``).

``identify_lpv_steps`` is a generator of progress events (``ident.lpv.select.run_steps`` runs it); ``fit_structure``
refits a structure found on one gust model's residuals to another's.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np

from svgpipe.ident.lpv.criteria import case_errors
from svgpipe.ident.lpv.criterion_registry import CriterionName
from svgpipe.ident.lpv.fit import LpvFit, fit_lpv, frozen_pz_per_signal, sweep_table, to_modal
from svgpipe.ident.lpv.library import PAPER_SIGNAL, SCHEDULING_SIGNALS, SvgRecord, available_signals, library_cases
from svgpipe.ident.lpv.problem import LpvSupport
from svgpipe.ident.lpv.select import (
    CaseRecipe,
    Mapper,
    Steps,
    fit_with_support,
    fold_fits,
    select_lpv_steps,
    serial_map,
)
from svgpipe.ident.lpv.table import LpvSelection, SelectionOptions
from svgpipe.ident.metrics import aic_from_nrmse
from svgpipe.physics.indicial import KUESSNER_SEARS_SPARKS, IndicialFunction
from svgpipe.physics.lpv import AnyLpvModel, LpvModel, MultiLpvModel, is_frozen_stable
from svgpipe.physics.reference import Reference
from svgpipe.physics.svg_coupling import PAPER_REFERENCE


@dataclass(frozen=True)
class LpvSettings:
    """What to identify (module docstring). decimate: fit on every k-th sample; max_nfev: the paper fit's budget
    of residual evaluations; ``selection``: the search's settings apart from the state counts and criterion."""

    scheduling: Literal["auto", "paper"] = "auto"
    states: int | Literal["auto"] = "auto"
    sweep: tuple[int, ...] = SelectionOptions.states
    criterion: CriterionName = SelectionOptions.criterion
    signals: tuple[str, ...] | None = None
    inputs: tuple[str, ...] = (PAPER_SIGNAL, "theta_svg")
    decimate: int = 4
    max_nfev: int = 400
    selection: SelectionOptions = field(default_factory=SelectionOptions)

    def options(self) -> SelectionOptions:
        """The selection's options for these settings."""
        states = tuple(self.sweep) if self.states == "auto" else (int(self.states),)
        kw = {"states": states, "criterion": self.criterion}
        if self.scheduling == "paper":
            kw.update(fixed_blocks=True, max_signals=1)
        return replace(self.selection, **kw)


@dataclass(frozen=True)
class LpvStructure:
    """What a fit found, to refit on other residuals: the scheduling signals (matrix order), their blocks (subsets
    of "ABCD"), the input and the state count; ``paper``: the paper's fixed form (``fit_lpv``)."""

    signals: tuple[str, ...]
    blocks: tuple[str, ...]
    input: str
    n_states: int
    paper: bool = False

    @property
    def units(self) -> tuple[tuple[str, str], ...]:
        """(name, unit) of each scheduling signal, then of the input (``SCHEDULING_SIGNALS``)."""
        return tuple((n, SCHEDULING_SIGNALS[n].unit) for n in (*self.signals, self.input))


@dataclass(frozen=True)
class LpvIdentification:
    """The identified LPV model of one gust model's residuals.

    model: over ``structure.signals`` (an ``LpvModel`` for one signal), modal coordinates. train_nrmse
    (n_train, n_y): per training case and output. aic: Eq. 11's form of the fit (``LpvFit.aic``; for the selection
    the chosen criterion's value), offset: the constant output offset fitted with the selection (zeros for the
    paper form). table: the sweep rows (paper form) or the selection's threshold x state-count rows. stable:
    frozen A(p) stable over the observed range of every signal; p_range: (min, max) per signal on the training
    cases (each in its unit)."""

    model: AnyLpvModel
    structure: LpvStructure
    train_nrmse: np.ndarray
    aic: float
    offset: np.ndarray
    table: list[dict]
    selection: LpvSelection | None
    stable: bool
    p_range: tuple[tuple[float, float], ...]
    n_function_evals: int


def _ranges(cases: Sequence[tuple]) -> tuple[tuple[float, float], ...]:
    P = np.concatenate([np.asarray(P, float).reshape(len(t), -1) for t, P, _, _ in cases])
    return tuple((float(P[:, i].min()), float(P[:, i].max())) for i in range(P.shape[1]))


def _nrmse(model: AnyLpvModel, cases: Sequence[tuple], offset: np.ndarray | None = None) -> np.ndarray:
    return np.sqrt(case_errors(model, cases, offset))


def _stable(model: AnyLpvModel, ranges: Sequence[tuple[float, float]]) -> bool:
    return is_frozen_stable(model, [a for a, _ in ranges], [b for _, b in ranges], n=201)


def _restricted(model: MultiLpvModel, used: Sequence[int]) -> AnyLpvModel:
    """The model over the signals ``used`` only, in modal coordinates; an ``LpvModel`` for one signal."""
    idx = list(used)
    m = MultiLpvModel(model.A0, model.Ap[idx], model.B0, model.Bp[idx], model.C0, model.Cp[idx], model.D0,
                      model.Dp[idx])
    m = to_modal(m)
    return m.single() if isinstance(m, MultiLpvModel) and m.n_p == 1 else m


def _paper_fit(cases: Sequence[tuple], n_states: int, settings: LpvSettings) -> LpvIdentification:
    data = [(t, P[:, 0], u, y) for t, P, u, y in cases]
    fit: LpvFit = fit_lpv(data, n_states, max_nfev=settings.max_nfev)
    structure = LpvStructure((PAPER_SIGNAL,), ("ABCD",), PAPER_SIGNAL, n_states, paper=True)
    return LpvIdentification(
        fit.model, structure, fit.nrmse, fit.aic,
        np.zeros(fit.nrmse.shape[1]), sweep_table([fit]), None, fit.stable, (fit.p_range,), fit.n_function_evals)


def ranked_candidates(sel: LpvSelection) -> list[int]:
    """Indices of ``sel.candidates`` with a finite criterion, best first (criterion, parameters, states): the order
    in which the ``lpv`` stage checks their admissibility (``ident.lpv_admissible``)."""
    key = sel.options.criterion
    ok = [k for k, c in enumerate(sel.candidates) if np.isfinite(c.scores[key])]
    return sorted(ok, key=lambda k: (sel.candidates[k].scores[key], sel.candidates[k].n_params,
                                     sel.candidates[k].n_states, k))


def candidate_identification(sel: LpvSelection, cases_by_input: dict[str, list], k: int) -> LpvIdentification:
    """The identification of candidate ``k`` of the selection (``_from_selection`` with that candidate chosen);
    ``LpvIdentification.selection`` names it as the selected one."""
    chosen = sel.candidates[k]
    ident = _from_selection(replace(sel, selected=chosen), cases_by_input, LpvSettings())
    if ident.structure.signals or chosen.input not in sel.signals:
        return ident
    # an LTI candidate: the input as its (unscheduled) signal, so that the model file and the frozen analysis
    # have one
    m = ident.model.as_multi()
    col = sel.signals.index(chosen.input)
    ranges = _ranges([(t, P[:, [col]], u, y) for t, P, u, y in cases_by_input[chosen.input]])
    return replace(ident, model=LpvModel.from_lti(m.A0, m.B0, m.C0, m.D0),
                   structure=LpvStructure((chosen.input,), ("",), chosen.input, chosen.n_states), p_range=ranges)


def _from_selection(sel: LpvSelection, cases_by_input: dict[str, list], settings: LpvSettings
                    ) -> LpvIdentification:
    chosen = sel.selected
    used = chosen.fit.support.used()
    names = tuple(sel.signals[i] for i in used)
    structure = LpvStructure(names, tuple(chosen.fit.support.blocks[i] for i in used), chosen.input,
                             chosen.n_states, paper=False)
    model = _restricted(chosen.fit.model, used)
    cases = [(t, P[:, list(used)], u, y) for t, P, u, y in cases_by_input[chosen.input]]
    ranges = _ranges(cases)
    return LpvIdentification(
        model, structure, _nrmse(model, cases, sel.offset),
        float(chosen.scores[sel.options.criterion]), sel.offset, sel.rows(), sel, _stable(model, ranges), ranges,
        int(sum(s.fit.n_evals for s in sel.candidates)))


def identify_lpv_steps(records: Sequence[SvgRecord], settings: LpvSettings, *, ref: Reference = PAPER_REFERENCE,
                       kuessner: IndicialFunction = KUESSNER_SEARS_SPARKS, mapper: Mapper = serial_map,
                       width: int = 1) -> Steps[LpvIdentification]:
    """The LPV model of the records' residual loads (module docstring), as a generator of progress events; the
    search's independent pieces go through ``mapper``, ``width`` at a time (``select_lpv_steps``: the result does
    not depend on them)."""
    kw = {"ref": ref, "kuessner": kuessner, "decimate": settings.decimate}
    if settings.scheduling == "paper" and settings.states != "auto":
        cases = library_cases(records, (PAPER_SIGNAL,), PAPER_SIGNAL, **kw)
        yield f"Eq. 18 fit with {settings.states} states"
        return _paper_fit(cases, int(settings.states), settings)
    if settings.scheduling == "paper":
        signals, inputs = (PAPER_SIGNAL,), (PAPER_SIGNAL,)
    else:
        signals = settings.signals if settings.signals is not None else available_signals(records)
        inputs = settings.inputs
    by_input = {u: library_cases(records, signals, u, **kw) for u in inputs}
    recipes = {u: CaseRecipe.of(records, signals, u, **kw) for u in inputs} if width > 1 else None
    sel = yield from select_lpv_steps(by_input, signals, settings.options(), mapper=mapper, width=width,
                                      recipes=recipes)
    return _from_selection(sel, by_input, settings)


def fold_models(sel: LpvSelection, cases_by_input: dict[str, list], k: int) -> list[tuple[AnyLpvModel, int]]:
    """Candidate ``k`` refitted on each leave-one-schedule-out fold (``lpv_select.fold_fits``), as models over
    its own signals (``_restricted``): (model, held-out case index) per fold."""
    used = sel.candidates[k].fit.support.used()
    return [(_restricted(f.model, used), held) for f, held in fold_fits(sel, cases_by_input, k)]


def selection_cases(records: Sequence[SvgRecord], settings: LpvSettings, *, ref: Reference = PAPER_REFERENCE,
                    kuessner: IndicialFunction = KUESSNER_SEARS_SPARKS) -> dict[str, list]:
    """The fit cases per input candidate, as ``identify_lpv_steps`` builds them for ``scheduling: auto``."""
    signals = settings.signals if settings.signals is not None else available_signals(records)
    return {u: library_cases(records, signals, u, ref=ref, kuessner=kuessner, decimate=settings.decimate)
            for u in settings.inputs}


def observed_ranges(records: Sequence[SvgRecord], structure: LpvStructure, *, ref: Reference = PAPER_REFERENCE,
                    kuessner: IndicialFunction = KUESSNER_SEARS_SPARKS) -> tuple[tuple[float, float], ...]:
    """(min, max) of each scheduling signal of ``structure`` over every sample of the records (not decimated:
    the peak of a rate at a fast step lasts a few samples)."""
    return _ranges(library_cases(records, structure.signals, structure.input, ref=ref, kuessner=kuessner))


def frozen_stable(model: AnyLpvModel, ranges: Sequence[tuple[float, float]]) -> bool:
    """Frozen A(p) stable on the box of ``ranges`` (``physics.lpv.is_frozen_stable``, 201 points)."""
    return _stable(model, ranges)


def paper_structure(n_states: int = 2) -> LpvStructure:
    """The paper's form p = u = z_K(theta_SVG), all blocks, ``n_states`` states (the stage's fallback)."""
    return LpvStructure((PAPER_SIGNAL,), ("ABCD",), PAPER_SIGNAL, n_states, paper=True)


def fit_structure(records: Sequence[SvgRecord], structure: LpvStructure, settings: LpvSettings, *,
                  ref: Reference = PAPER_REFERENCE, kuessner: IndicialFunction = KUESSNER_SEARS_SPARKS
                  ) -> LpvIdentification:
    """The structure found on one gust model's residuals fitted to these records (the gust models not in the
    stage's ``sweep_models``): ``fit_lpv`` for the paper form, else one output-error fit of that support and
    state count (screened multi-starts, the constant output offset as in the selection)."""
    kw = {"ref": ref, "kuessner": kuessner, "decimate": settings.decimate}
    cases = library_cases(records, structure.signals, structure.input, **kw)
    if structure.paper:
        return _paper_fit(cases, structure.n_states, settings)
    opts = settings.options()
    fit = fit_with_support(cases, structure.signals, structure.n_states, structure.blocks, opts,
                           max_nfev=settings.max_nfev)
    model = _restricted(fit.model, range(len(structure.signals)))
    offset = np.zeros(fit.model.n_y) if fit.offset is None else fit.offset
    ranges = _ranges(cases)
    d = LpvSupport(structure.blocks).n_params(structure.n_states) + (len(offset) if opts.offset else 0)
    err = _nrmse(model, cases, offset)
    return LpvIdentification(
        model, structure, err,
        aic_from_nrmse(err, d), offset, [], None, _stable(model, ranges), ranges,
        fit.n_evals)


def lti_baseline(records: Sequence[SvgRecord], structure: LpvStructure, settings: LpvSettings, *,
                 ref: Reference = PAPER_REFERENCE, kuessner: IndicialFunction = KUESSNER_SEARS_SPARKS) -> LpvModel:
    """The output-error LTI model with the same state count and input (``fit_lpv(..., scheduled=False)``): the
    fair LTI baseline of the validation (its scheduling blocks are zero)."""
    cases = library_cases(records, (), structure.input, ref=ref, kuessner=kuessner, decimate=settings.decimate)
    data = [(t, np.zeros(len(t)), u, y) for t, _, u, y in cases]
    return fit_lpv(data, structure.n_states, scheduled=False, max_nfev=settings.max_nfev).model


def frozen_rows(ident: LpvIdentification, records: Sequence[SvgRecord], *, n: int, ref: Reference = PAPER_REFERENCE,
                kuessner: IndicialFunction = KUESSNER_SEARS_SPARKS) -> list[dict]:
    """The frozen-p pole/zero map along each scheduling signal of the model (``frozen_pz_per_signal``) over the
    range the records span (every sample of every case): rows with ``signal``, ``unit``, ``value`` (the swept
    signal, in its unit), ``poles``, ``zeros``, ``rhp_zero``."""
    s = ident.structure
    cases = library_cases(records, s.signals, s.input, ref=ref, kuessner=kuessner)
    P = np.concatenate([c[1] for c in cases])
    rows = frozen_pz_per_signal(ident.model, s.signals, P, n=n)
    return [{**r, "unit": SCHEDULING_SIGNALS[r["signal"]].unit} for r in rows]
