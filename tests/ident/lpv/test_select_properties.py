"""Leave-one-schedule-out, as a property (issue 33): whatever the number of schedules, a held-out schedule never
enters its own training set, every schedule is held out once, and the schedule a fold is judged on is the one it
did not see -- in the search's cross-validation (``search._Search.cross_validate``) and in the ``rom-loso`` choice
(``_Judge.loso``). The fits and simulations are replaced by recorders, so the bookkeeping alone is tested."""

from __future__ import annotations

from contextlib import contextmanager
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from svgpipe.ident.lpv import choice as lpv_choice
from svgpipe.ident.lpv import search as lpv_search
from svgpipe.ident.lpv.search import loso_folds


@settings(max_examples=40, deadline=None)
@given(n=st.integers(0, 30))
def test_each_schedule_is_held_out_once_and_trained_on_by_every_other_fold(n):
    folds = loso_folds(n)
    if n < 2:
        assert folds == []
        return
    assert [held for _, held in folds] == list(range(n))
    for train, held in folds:
        assert held not in train
        assert sorted(train) == [j for j in range(n) if j != held] and len(set(train)) == n - 1


def _drain(gen):
    try:
        while True:
            next(gen)
    except StopIteration as stop:
        return stop.value


@settings(max_examples=10, deadline=None)
@given(n=st.integers(2, 6))
def test_cross_validation_simulates_each_schedule_with_the_fold_that_did_not_see_it(n):
    cases = [("case", j) for j in range(n)]
    trained_on = {}

    def fold_fit(fit, train):
        fold = SimpleNamespace(model=("fold", tuple(train)), offset=None)
        trained_on[fold.model] = tuple(train)
        return fold

    simulated = []

    def fake_case_errors(model, sim_cases, offset=None):
        assert len(sim_cases) == 1
        simulated.append((model, sim_cases[0]))
        return np.array([[float(sim_cases[0][1]) + 1.0, 0.0]])  # mean over outputs: (j + 1) / 2

    @contextmanager
    def watch(n_states, support):
        yield

    stub = SimpleNamespace(cases=cases, fold_fit=fold_fit, watch=watch)
    original = lpv_search.case_errors
    lpv_search.case_errors = fake_case_errors
    try:
        errors = _drain(lpv_search._Search.cross_validate(stub, SimpleNamespace(n_states=1, support=None)))
    finally:
        lpv_search.case_errors = original
    assert len(simulated) == n
    for model, case in simulated:
        assert case not in [cases[j] for j in trained_on[model]]  # never judged on its own training data
    assert sorted(case[1] for _, case in simulated) == list(range(n))
    np.testing.assert_allclose(errors, [(j + 1) / 2 for j in range(n)])  # in schedule order, mean over outputs


def test_the_rom_loso_error_flies_each_fold_model_on_its_held_out_schedule(monkeypatch):
    """``_Judge.loso``: fold model m_k (trained without schedule k) flown on schedule k only and compared with the
    measured totals of k; the mean of the per-load relative squared errors."""
    train = [SimpleNamespace(name=f"r{j}") for j in range(3)]
    totals = [np.full((5, 2), float(j + 1)) for j in range(3)]
    forcings = [f"forcing{j}" for j in range(3)]
    flown = []

    def fake_coupled_totals(models, records, forc, fly, couple, **kw):
        (m,) = models
        (rec,) = records
        flown.append((m, rec.name, forc[0]))
        j = int(rec.name[1:])
        # a model that was trained on the schedule it flies would reproduce it exactly: error 0
        yh = totals[j] * (1.0 if m["trained"] == j else 1.5)
        return [[yh]], None

    monkeypatch.setattr(lpv_choice, "coupled_totals", fake_coupled_totals)
    judge = lpv_choice._Judge(train, totals, forcings, None, True, None, {})
    models = [({"trained": -1, "fold": k}, k) for k in range(3)]
    e = judge.loso(models)
    assert [(m["fold"], name, f) for m, name, f in flown] == [(0, "r0", "forcing0"), (1, "r1", "forcing1"),
                                                             (2, "r2", "forcing2")]
    assert e == pytest.approx(0.25)  # (1.5 - 1)^2 per load, relative
    monkeypatch.setattr(lpv_choice, "coupled_totals",
                        lambda *a, **k: ([[np.full((5, 2), np.nan)]], None))
    assert judge.loso(models) == np.inf
