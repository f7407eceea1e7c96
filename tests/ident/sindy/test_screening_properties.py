"""Branch and bound of the screened scoring, step 5, against its definition (issue 33, blind mutant 08: stopping
right after the seeds when the reference search had already simulated them -- ``return`` for ``continue`` --
passed every test, because on the test grids the reference search never covers all the seeds).

Typed in from the module docstring of :mod:`svgpipe.ident.sindy.screening`: "contenders: every model of a grid
point whose mean lower bound is <= UB is simulated nonlinearly", UB the best fully simulated point's score, and
"a grid point not fully simulated then has a mean lower bound above the minimum found". The state the reference
search leaves (the seed points already simulated) is set up by hand on a five-point, one-fold grid, and the
nonlinear simulation is replaced by known scores, so the test checks the bookkeeping alone."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

import svgpipe.ident.sindy.screening as screening

TRUE = np.array([10.0, 11.0, 12.0, 9.0, 30.0])
"""the nonlinear (full-scoring) score of each point's model"""


def _state(seeds_done: bool):
    grid = SimpleNamespace(n_folds=1, model_index=np.arange(5)[None, :], models=[[None] * 5])
    fd = screening._Fold(5, 1)
    fd.lin_aic = np.array([0.0, 1.0, 2.0, 3.0, 4.0])  # the seeds: the three best screened points 0, 1, 2
    fd.lin_div = np.zeros(5, dtype=bool)
    fd.lb = np.array([5.0, 5.0, 5.0, 5.0, 20.0])  # point 3 can beat UB = 10, point 4 cannot
    if seeds_done:  # what the reference search of an effective-sample criterion may leave
        fd.done[:3], fd.aic[:3] = True, TRUE[:3]
    return grid, [fd]


@pytest.mark.parametrize("seeds_done", [True, False])
def test_every_contender_of_ub_is_simulated_also_when_the_seeds_were_simulated_already(monkeypatch, seeds_done):
    grid, folds = _state(seeds_done)
    simulated: list[int] = []

    def fake_run(grid, folds, which, eval_cases, simulator, map_fn, chunk, options, label, per_fold):
        per_fold(0)  # the bounds it would pass are computable
        for f, w in enumerate(which):
            simulated.extend(int(i) for i in w)
            folds[f].done[w], folds[f].aic[w] = True, TRUE[w]

    monkeypatch.setattr(screening, "_run", fake_run)
    screening._contenders(grid, folds, [()], None, None, 1, {"criterion": "eq11"}, None)
    fd = folds[0]
    assert 3 in simulated, "point 3's lower bound 5 <= UB 10: a contender, it must be simulated"
    assert 4 not in simulated and not fd.done[4]  # its lower bound 20 > UB
    assert fd.done[:4].all()
    # the guarantee: the best point found is the full scoring's best, and every point left has a bound above it
    found = np.min(np.where(fd.done, fd.aic, np.inf))
    assert found == TRUE.min() == 9.0
    assert np.all(fd.lb[~fd.done] > found)
