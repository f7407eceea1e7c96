"""Is the model refit on all cases the model the criterion scored? (issue 26: "score what you export")

The grid scores each point by its folds' models (STLSQ on each fold's training cases, simulated on its
evaluation cases); the exported model is STLSQ with the same hyperparameters refit on ALL cases. With more data a
threshold can keep or drop a term differently, and then the exported model was never simulated by the criterion.
On paper-eq16 with noise 2e-3 the per-equation alpha's pick refit dC_M' without z_W'(h'/b), a term both folds'
models had: it predicted the held-out gusts at 29.7 % NRMSE, where the next point whose refit kept its folds'
terms predicts them at 7.9 % (README "Parsimony under model-form error").

A refit is *consistent* with its folds when, in every equation, it has every term all the folds' models have and
no term none of them has (its support lies between their intersection and their union).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

EQUATION_NAMES = ("dCL", "dCM")

MAX_PASSES = 25
"""Grid points passed over for an inconsistent refit before the first admissible one is kept after all (each try
is one STLSQ refit on all cases; the grid has tens of thousands of points)."""


def refit_departures(refit: NDArray, folds: Sequence[NDArray], terms: Sequence[str]) -> dict[str, dict[str, list[str]]]:
    """Per equation whose refit support (``refit`` (2, n_terms) bool) leaves its folds' (each (2, n_terms) bool):
    ``{"added": terms in no fold's model, "dropped": terms in every fold's model}``; {} when consistent."""
    stack = np.asarray(folds, dtype=bool)
    every, some = stack.all(axis=0), stack.any(axis=0)
    refit = np.asarray(refit, dtype=bool)
    out: dict[str, dict[str, list[str]]] = {}
    for i, name in enumerate(EQUATION_NAMES):
        added = [terms[j] for j in np.flatnonzero(refit[i] & ~some[i])]
        dropped = [terms[j] for j in np.flatnonzero(every[i] & ~refit[i])]
        if added or dropped:
            out[name] = {"added": added, "dropped": dropped}
    return out

