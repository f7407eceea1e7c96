"""The LPV model exported among the selection's candidates (the ``lpv`` stage calls it): scored on what the model
is for, the coupled-ROM simulation of whole schedules, and never an inadmissible one.

A candidate of the sparse selection (``ident.lpv.select``) is admissible when

1. its frozen system A(p) is stable everywhere on the observed range of its scheduling signals (every sample of
   every training case, rates included: ``ident.lpv.identify.observed_ranges``), and
2. its coupled-ROM validation on the training schedules is not worse than the LTI model's: the coupled ROM
   (structure + gust model + the SVG model, SVG schedule only, zero initial condition, as the stage's validation,
   at the full sample rate) against the measured total dC_L, dC_M, mean NRMSE over the training cases and both
   loads, compared with the output-error LTI model of the same input and state count (``lti_baseline``).

Which admissible model is exported (``choice``): the contenders -- the ``n_contenders`` best by the search's
criterion, then per input and state count the best, then the rest, at most ``MAX_CHECKS`` checked and, once
``n_contenders`` groups (input, state count) have an admissible model, one per group -- are scored by
``criteria.rom_loso_criterion`` = N_eff ln(E + f) + d ln N_eff (``bic-eff``'s form, N_eff and d as the
search's, f the candidate's error floor; ``criterion_registry.CHOICE_CRITERIA``) with E the error of the coupled
ROM on whole schedules:

- ``rom`` (default): E = the mean relative squared error of the coupled ROM on the training schedules at the full
  sample rate (what the admissibility check computed: no extra cost). The search scores its fits on the decimated
  grid of the fit; a structure that only fits there (issue 27's truth (d), noise-free: a 4th state and a second
  signal, z_K next to theta_SVG, coupled-ROM NRMSE 7.5e-4 against 6.2e-4 for the true 3-state structure) loses.
- ``rom-loso``: E = E_loso, every training schedule simulated in the coupled ROM by the candidate refitted to the
  other schedules (``fold_models``: warm from the candidate, ``cv_nfev`` evaluations). With few schedules each
  fold leaves out a quarter (or more) of the data and a fold model must reproduce a schedule it never saw -- the
  judgement a user makes on held-out schedules; but the folds are few and not independent (the penalty is kept at
  BIC's), and a fold refit is warm-started from the fit to all schedules, held-out one included, for only
  ``cv_nfev`` evaluations (a cold multi-start per fold costs 3-4x the CPU on the demo, README): the fold models
  stay close to the full fit, E_loso is biased towards the in-sample error and favours the larger model (on the demo's
  paper-eq14 data, truth of 2 states, it takes 3 states: E_loso 1.14e-4 against 1.29e-4). Not the default.
- ``criterion``: the first admissible candidate in the search criterion's order (no scoring).

If no contender is admissible, the paper's form (p = u = z_K(theta_SVG), 2 states, ``fit_structure``) is fitted
and exported when admissible, else the LTI model of the selected input and state count (zero scheduling blocks)
-- with one warning and ``admissibility.fallback`` in the model file's metrics.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from svgpipe.ident.lpv.criteria import rom_loso_criterion
from svgpipe.ident.lpv.identify import (
    LpvIdentification,
    LpvSettings,
    LpvStructure,
    candidate_identification,
    fit_structure,
    fold_models,
    frozen_stable,
    lti_baseline,
    observed_ranges,
    paper_structure,
    ranked_candidates,
)
from svgpipe.ident.lpv.library import PAPER_SIGNAL, SvgRecord, shippable
from svgpipe.ident.lpv.select import Mapper, criteria_floor, serial_map
from svgpipe.ident.lpv.validate import SvgModel, coupled_totals
from svgpipe.ident.metrics import nrmse
from svgpipe.physics.lpv import LpvModel
from svgpipe.physics.rom_types import CaseForcing

MAX_CHECKS = 12
"""How many of the selection's candidates are checked at most (frozen stability, coupled ROM) before the
fallback; a stable one costs one coupled-ROM run of the training schedules, an admissible one the LOSO refits."""


@dataclass(frozen=True)
class Verdict:
    """One checked model: its label, frozen stability, coupled-ROM training error (mean NRMSE) and the LTI's."""

    label: str
    stable: bool
    rom_error: float
    lti_error: float
    loso_error: float = float("nan")
    score: float = float("inf")
    rom_sq_error: float = float("nan")

    @property
    def admissible(self) -> bool:
        return self.stable and bool(np.isfinite(self.rom_error)) and self.rom_error <= self.lti_error

    @property
    def reason(self) -> str:
        if not self.stable:
            return "frozen A(p) unstable on the observed range of its scheduling signals"
        if not self.admissible:
            return (f"coupled-ROM training NRMSE {100 * self.rom_error:.3g} % worse than the LTI model's "
                    f"{100 * self.lti_error:.3g} %")
        return ""

    def row(self) -> dict[str, Any]:
        return {"model": self.label, "stable": self.stable, "rom_nrmse": self.rom_error,
                "lti_rom_nrmse": self.lti_error, "admissible": self.admissible, "reason": self.reason,
                "rom_sq_error": self.rom_sq_error, "loso_rom_error": self.loso_error, "score": self.score}


def _label(s: LpvStructure) -> str:
    blocks = " ".join(f"{n}:{b or '-'}" for n, b in zip(s.signals, s.blocks, strict=True))
    return f"{s.n_states} states, u = {s.input}, {blocks}"


class _Judge:
    """Coupled-ROM training errors of SVG models, with the LTI baselines cached per (input, state count)."""

    def __init__(self, train: Sequence[SvgRecord], totals: Sequence[np.ndarray], forcings: Sequence[CaseForcing],
                 fly: Callable[[list[CaseForcing]], Any], couple: bool, settings: LpvSettings, kw: dict,
                 lti_cache: dict[tuple[str, int], tuple[LpvModel, float]] | None = None) -> None:
        self.train, self.totals, self.forcings, self.fly = list(train), list(totals), list(forcings), fly
        self.couple, self.settings, self.kw = couple, settings, kw
        self._lti = {} if lti_cache is None else lti_cache

    def prefetch(self, groups: Sequence[tuple[str, int]], mapper: Mapper) -> None:
        """The LTI baselines of ``groups`` ((input, state count), the ones not cached yet) fitted through
        ``mapper`` at once (``lti_task``: the same fits as ``lti``), their coupled-ROM errors here."""
        todo = list(dict.fromkeys(g for g in groups if g not in self._lti))
        if not todo:
            return
        train = shippable(self.train)  # their memory order kept: the fits there are the fits here, bit for bit
        items = [(train, LpvStructure((u,), ("",), u, n), self.settings, self.kw) for u, n in todo]
        for (u, n), model in zip(todo, mapper(lti_task, items, "LTI baselines of the LPV candidates"), strict=True):
            self._lti[(u, n)] = (model, self.error([SvgModel(model, (u,), u)])[0])

    def error(self, models: Sequence[SvgModel]) -> list[float]:
        """Mean NRMSE (training cases x both loads) of the coupled ROM with each model (inf if not finite)."""
        return [e for e, _ in self.errors(models)]

    def errors(self, models: Sequence[SvgModel]) -> list[tuple[float, float]]:
        """(mean NRMSE, mean relative squared error) of the coupled ROM with each model on the training cases."""
        flown, _ = coupled_totals(models, self.train, self.forcings, self.fly, couple=self.couple, **self.kw)
        out = []
        for per_case in flown:
            e = [nrmse(m[:, i], y[:, i]) for m, y in zip(self.totals, per_case, strict=True) for i in range(2)]
            sq = [float(np.sum((y[:, i] - m[:, i]) ** 2) / max(float(np.sum(m[:, i] ** 2)), 1e-300))
                  for m, y in zip(self.totals, per_case, strict=True) for i in range(2)]
            ok = np.all(np.isfinite(e)) and np.all(np.isfinite(sq))
            out.append((float(np.mean(e)), float(np.mean(sq))) if ok else (float("inf"), float("inf")))
        return out

    def loso(self, models: Sequence[tuple[SvgModel, int]]) -> float:
        """Mean relative squared error (both loads) of each fold model on its held-out training schedule."""
        out = []
        for m, held in models:
            flown, _ = coupled_totals([m], [self.train[held]], [self.forcings[held]], self.fly, couple=self.couple,
                                      **self.kw)
            y, yh = self.totals[held], flown[0][0]
            out.extend(np.sum((yh - y) ** 2, axis=0) / np.maximum(np.sum(y**2, axis=0), 1e-300))
        e = float(np.mean(out)) if out else float("nan")
        return e if np.isfinite(e) else float("inf")

    def lti(self, structure: LpvStructure) -> tuple[LpvModel, float]:
        key = (structure.input, structure.n_states)
        if key not in self._lti:
            model = lti_baseline(self.train, structure, self.settings, **self.kw)
            self._lti[key] = (model, self.error([SvgModel(model, (structure.input,), structure.input)])[0])
        return self._lti[key]

    def verdict(self, ident: LpvIdentification) -> Verdict:
        s = ident.structure
        stable = frozen_stable(ident.model, observed_ranges(self.train, s, **self.kw))
        _, lti_error = self.lti(s)
        rom, sq = self.errors([SvgModel(ident.model, s.signals, s.input)])[0] if stable else (np.nan, np.nan)
        return Verdict(_label(s), stable, rom, lti_error, rom_sq_error=sq)


def lti_task(item: tuple) -> LpvModel:
    """``lti_baseline`` of one (records, structure, settings, reference and Kuessner keywords) item, for a
    mapper."""
    train, structure, settings, kw = item
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")  # as in ``admissible_choice``, whichever process runs it
        return lti_baseline(train, structure, settings, **kw)


def _lti_identification(ident: LpvIdentification, model: LpvModel) -> LpvIdentification:
    """The LTI model as the exported LPV model: the selected input as its (unused) scheduling signal."""
    s = ident.structure
    structure = LpvStructure((s.input,), ("",), s.input, s.n_states, paper=False)
    return replace(ident, model=model, structure=structure, stable=True,
                   p_range=ident.p_range[:1], offset=np.zeros_like(ident.offset))


def contenders(sel: Any) -> list[int]:
    """Candidate indices in the order they are checked (module docstring): the ``n_contenders`` best by the
    search's criterion, then per input and state count the best, then the rest, each group in the criterion's
    order."""
    ranked = ranked_candidates(sel)
    best_of: dict[tuple[str, int], int] = {}
    for k in ranked:
        best_of.setdefault((sel.candidates[k].input, sel.candidates[k].n_states), k)
    first = ranked[: sel.options.n_contenders]
    first += [k for k in ranked if k in best_of.values() and k not in first]
    return first + [k for k in ranked if k not in first]


def admissible_choice(ident: LpvIdentification, cases_by_input: dict[str, list], train: Sequence[SvgRecord],
                      totals: Sequence[np.ndarray], forcings: Sequence[CaseForcing],
                      fly: Callable[[list[CaseForcing]], Any], *, couple: bool, settings: LpvSettings, ref: Any,
                      kuessner: Any, choice: str = "rom", mapper: Mapper = serial_map, width: int = 1,
                      lti_cache: dict[tuple[str, int], tuple[LpvModel, float]] | None = None
                      ) -> tuple[LpvIdentification, dict[str, Any], str | None]:
    """The exported model (module docstring): (identification, ``admissibility`` metrics, the warning to emit or
    None). ``ident`` is the selection's choice; ``totals``/``forcings`` the training cases' measured totals and ROM
    forcings in the order of ``train``. With ``width`` > 1 the LTI baselines of the first ``MAX_CHECKS``
    contenders' inputs and state counts are fitted through ``mapper`` at once (the same models; some may go
    unused). ``lti_cache`` ((input, state count) -> (LTI model, its coupled-ROM error)) is filled with every LTI
    baseline fitted, for the caller's validation."""
    kw = {"ref": ref, "kuessner": kuessner}
    judge = _Judge(train, totals, forcings, fly, couple, settings, kw, lti_cache)
    verdicts: list[Verdict] = []
    sel = ident.selection
    if sel is not None and width > 1:
        judge.prefetch([(sel.candidates[k].input, sel.candidates[k].n_states)
                        for k in contenders(sel)[:MAX_CHECKS]], mapper)
    best: tuple[float, int, LpvIdentification] | None = None
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")  # a diverging candidate is judged by its inf/NaN error, not by numpy
        scored: set[tuple[str, int]] = set()
        for k in contenders(sel) if sel is not None else []:
            group = (sel.candidates[k].input, sel.candidates[k].n_states)
            if len(verdicts) >= MAX_CHECKS or (group in scored and len(scored) >= sel.options.n_contenders):
                continue  # enough checked; an admissible model of this input and state count is scored already
            cand = candidate_identification(sel, cases_by_input, k)
            v = judge.verdict(cand)
            if v.admissible and choice == "criterion":
                verdicts.append(v)
                return cand, _metrics(verdicts, None, choice), None
            if v.admissible:
                scored.add(group)
                s = cand.structure
                e = v.rom_sq_error
                if choice == "rom-loso":
                    e = judge.loso([(SvgModel(m, s.signals, s.input), held)
                                    for m, held in fold_models(sel, cases_by_input, k)])
                    v = replace(v, loso_error=e)
                score = rom_loso_criterion(e, sel.candidates[k].n_params, sel.n_eff,
                                           criteria_floor(sel.candidates[k].fit, sel.signals, sel.options), choice)
                v = replace(v, score=score)
                if best is None or score < best[0]:
                    best = (score, len(verdicts), cand)
            verdicts.append(v)
        if best is not None:
            return best[2], _metrics(verdicts, None, choice, best[1]), None
        paper = fit_structure(train, paper_structure(2), settings, **kw)
        verdicts.append(judge.verdict(paper))
        lti_model, _ = judge.lti(ident.structure)
    rejected = "; ".join(f"{v.label}: {v.reason}" for v in verdicts[:-1][:3])
    if verdicts[-1].admissible:
        message = (f"no admissible LPV candidate ({rejected}): exported the paper's form p = u = {PAPER_SIGNAL}, "
                   "2 states")
        return paper, _metrics(verdicts, "paper", choice, len(verdicts) - 1), message
    message = (f"no admissible LPV model ({rejected}; paper form: {verdicts[-1].reason}): exported the LTI model "
               f"of {ident.structure.n_states} states, u = {ident.structure.input}")
    return _lti_identification(ident, lti_model), _metrics(verdicts, "lti", choice, None), message


def _metrics(verdicts: Sequence[Verdict], fallback: str | None, choice: str, chosen: int | None = -1
             ) -> dict[str, Any]:
    """``admissibility`` of the model file's metrics: every checked model, the fallback (None, "paper", "lti"),
    whether the exported model is admissible and which checked row it is (None: the LTI fallback)."""
    index = len(verdicts) - 1 if chosen == -1 else chosen
    return {"choice": choice, "checked": [v.row() for v in verdicts], "fallback": fallback,
            "exported": index, "admissible": index is not None and verdicts[index].admissible}
