"""The LPV selection's criteria, each defined once: its name, which error it uses, how the error is weighted
and the penalty per free parameter.

``lpv.criterion``'s allowed values, :data:`CRITERIA` (also the column order of the selection table) and
:data:`CROSS_VALIDATED` are generated from :data:`LPV_CRITERIA`; :func:`svgpipe.ident.lpv.criteria.criterion`
computes ``weight * ln(E + floor) + penalty * d`` from an entry (the formulas: that module's docstring).
Adding a criterion is one entry here plus its test. :data:`CHOICE_CRITERIA` holds, in the same form, the scores
with which the ``lpv`` stage picks the exported model among the admissible candidates (``lpv.choice``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np


@dataclass(frozen=True)
class LpvCriterion:
    """One criterion of the LPV selection.

    ``cross_validated``: scored on the leave-one-schedule-out error E_cv instead of the in-sample E.
    ``effective``: the log term weighted by the effective sample count N_eff and the error floor added (False:
    Eq. 11's form, 2 ln E). ``penalty(n_eff)``: the penalty per free parameter."""

    name: str
    cross_validated: bool
    effective: bool
    penalty: Callable[[float], float]
    summary: str


def _two(n_eff: float) -> float:
    return 2.0


def _log_n(n_eff: float) -> float:
    return np.log(max(n_eff, 1.0))


LPV_CRITERIA: dict[str, LpvCriterion] = {c.name: c for c in (
    LpvCriterion("bic-eff", False, True, _log_n, "N_eff ln(E) + d ln(N_eff): BIC with the effective sample count"),
    LpvCriterion("aic-eff", False, True, _two, "N_eff ln(E) + 2 d"),
    LpvCriterion("cv", True, True, _two, "N_eff ln(E_cv) + 2 d, E_cv the leave-one-schedule-out error"),
    LpvCriterion("eq11", False, False, _two, "2 ln(E) + 2 d, the form of the paper's Eq. 11"),
    LpvCriterion("eq11-cv", True, False, _two, "2 ln(E_cv) + 2 d"),
)}
CHOICE_CRITERIA: dict[str, LpvCriterion] = {c.name: c for c in (
    LpvCriterion("rom", False, True, _log_n, "N_eff ln(E_rom) + d ln(N_eff), E_rom the coupled ROM's relative squared "
                 "error on the training schedules (full sample rate)"),
    LpvCriterion("rom-loso", True, True, _log_n, "N_eff ln(E_loso) + d ln(N_eff), E_loso the coupled ROM's error on "
                 "each training schedule with the model refitted to the others"),
)}
"""The ``lpv`` stage's final scores of the admissible candidates (``lpv.choice``, ``ident.lpv.choice``): the same
form as the search's criteria (``criteria.criterion`` computes both), N_eff and d those of the search; "criterion"
(the first admissible candidate in the search criterion's order) is the one choice without a score."""
CHOICES: tuple[str, ...] = (*CHOICE_CRITERIA, "criterion")
ChoiceName = Literal[CHOICES]  # type: ignore[valid-type]  # lpv.choice's allowed values
CRITERIA: tuple[str, ...] = tuple(LPV_CRITERIA)
CROSS_VALIDATED: tuple[str, ...] = tuple(c.name for c in LPV_CRITERIA.values() if c.cross_validated)
CriterionName = Literal[CRITERIA]  # type: ignore[valid-type]  # the config's allowed values


def lpv_criterion(name: str) -> LpvCriterion:
    """The registry entry of ``name``; ValueError naming the known criteria for any other name."""
    try:
        return LPV_CRITERIA[name]
    except KeyError:
        raise ValueError(f"unknown criterion {name!r}; expected one of {', '.join(CRITERIA)}") from None


def choice_criterion(name: str) -> LpvCriterion:
    """The registry entry of the final score ``name`` (``CHOICE_CRITERIA``); ValueError naming them otherwise."""
    try:
        return CHOICE_CRITERIA[name]
    except KeyError:
        raise ValueError(f"unknown choice score {name!r}; expected one of {', '.join(CHOICE_CRITERIA)}") from None
