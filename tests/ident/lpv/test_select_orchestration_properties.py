"""The LPV selection's orchestration (ident/lpv/select.py), as properties and metamorphic relations on a tiny
known problem (issue 33; mutmut on select.py): the result does not depend on the mapper or its width (the
docstring's promise: the batches of ``_Replay.batch`` and the in-order replay give the serial search's table,
models and scores, bit for bit); the progress events count the fits (the batched run's "k fits" add up to the
serial run's one event per fit); the selected model is the minimum of the chosen criterion over the candidates
(ties: fewer parameters, then fewer states), recomputed here; the table names only candidates and thresholds of the
options; only contenders are cross-validated, on every schedule, and the others' cross-validated criteria are
inf; the state counts are searched in the options' order. Truth: one state, one scheduling signal p = u in B only
(y = [x, -x / 2]), three schedules of 0.3 s. About 5 s per selection on the loaded machine."""

from __future__ import annotations

import math
import pickle
from functools import cache

import numpy as np
import pytest

from svgpipe.ident.lpv.library import PAPER_REFERENCE, SvgRecord, available_signals, library_cases
from svgpipe.ident.lpv.select import (
    CaseRecipe,
    SelectionOptions,
    run_steps,
    select_lpv,
    select_lpv_steps,
    serial_map,
)
from svgpipe.physics.indicial import KUESSNER_SEARS_SPARKS

DT = 2e-3
OPTS = SelectionOptions(states=(1, 2), max_signals=1, n_refit=1, thresholds=(1e-3, 1e-2), n_contenders=2,
                        max_nfev=20, polish_nfev=10, cv_nfev=10)


def _case(amp: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    t = np.arange(0.0, 0.3, DT)
    u = amp * np.clip((t - 0.02) / 0.03, 0.0, 1.0) * (t < 0.2)
    x, y = 0.0, np.zeros((len(t), 2))
    for k in range(len(t)):  # x' = -30 x + (20 + 15 p) u, p = u (explicit Euler: the truth is this recursion)
        y[k] = [x, -0.5 * x]
        x += DT * (-30.0 * x + (20.0 + 15.0 * u[k]) * u[k])
    return t, u[:, None].copy(), u, y


CASES = [_case(a) for a in (0.3, 0.6, 1.0)]
BY_INPUT = {"u": CASES, "v": CASES[::-1]}


def _run(steps):
    events = []
    try:
        while True:
            events.append(next(steps))
    except StopIteration as stop:
        return stop.value, events


@cache
def serial(criterion: str = "bic-eff"):
    opts = OPTS if criterion == "bic-eff" else SelectionOptions(**{**OPTS.__dict__, "criterion": criterion})
    return _run(select_lpv_steps(BY_INPUT, ("p",), opts))


def pickling_map(func, items, label):
    """A mapper as another process sees it: the items and the results through pickle, in item order."""
    assert isinstance(label, str) and label.startswith("LPV search")
    return [pickle.loads(pickle.dumps(func(pickle.loads(pickle.dumps(item))))) for item in items]


def _same(a, b) -> None:
    assert a.table == b.table and a.searched_states == b.searched_states and a.n_eff == b.n_eff
    assert [(c.input, c.n_states, c.fit.support.blocks) for c in a.candidates] == [
        (c.input, c.n_states, c.fit.support.blocks) for c in b.candidates]
    for ca, cb in zip(a.candidates, b.candidates, strict=True):
        assert ca.scores == cb.scores and np.array_equal(ca.errors, cb.errors)
        assert np.array_equal(ca.cv_errors, cb.cv_errors, equal_nan=True)
    assert a.selected.scores == b.selected.scores and a.selected.input == b.selected.input
    assert a.problems == b.problems


@pytest.mark.parametrize("width", [2, 5])
def test_the_result_does_not_depend_on_the_mapper_or_its_width(width):
    one, _ = serial()
    batched, events = _run(select_lpv_steps(BY_INPUT, ("p",), OPTS, mapper=pickling_map, width=width))
    _same(one, batched)
    assert all(isinstance(e, str) and e for e in events)


def test_the_batched_progress_counts_the_serial_runs_fits():
    one, serial_events = serial()
    _, events = _run(select_lpv_steps(BY_INPUT, ("p",), OPTS, mapper=serial_map, width=4))
    path_events = [e for e in events if e.endswith(" fits")]
    counted = sum(int(e.rsplit(": ", 1)[1].split()[0]) for e in path_events)
    polish = [e for e in serial_events if "polish contender" in e]
    assert counted == len(serial_events) - len(polish) > 0
    assert len(polish) == len([e for e in events if "polish contender" in e]) >= 1
    # each batched path event names an (input, state count) the serial search did
    for e in path_events:
        u, n = e.split(",")[0].removeprefix("u = "), int(e.split(", ")[1].split()[0])
        assert u in BY_INPUT and n in OPTS.states


@pytest.mark.parametrize("criterion", ["bic-eff", "cv"])
def test_the_selected_model_is_the_criterions_minimum(criterion):
    sel, _ = serial(criterion)
    key = min(range(len(sel.candidates)), key=lambda k: (sel.candidates[k].scores[criterion],
                                                         sel.candidates[k].n_params, sel.candidates[k].n_states))
    assert sel.selected is sel.candidates[key]
    assert sel.options.criterion == criterion
    assert sel.selected.n_states == 1 and sel.selected.fit.support.blocks[0] != ""  # the truth's size and signal


def test_the_table_names_candidates_and_thresholds_only():
    sel, _ = serial()
    assert sel.inputs == ("u", "v") and sel.signals == ("p",)
    assert {r["candidate"] for r in sel.table} == set(range(len(sel.candidates)))
    assert {r["threshold"] for r in sel.table} <= set(OPTS.thresholds)
    assert list(sel.searched_states) == sorted(set(sel.searched_states)) and set(sel.searched_states) <= {1, 2}
    # every searched (input, state count) has one table row per threshold
    per = {}
    for r in sel.table:
        c = sel.candidates[r["candidate"]]
        per.setdefault((c.input, c.n_states), []).append(r["threshold"])
    assert all(sorted(v) == sorted(OPTS.thresholds) for v in per.values())
    assert {u for u, _ in per} == {"u", "v"}


def test_only_contenders_are_cross_validated_on_every_schedule():
    sel, _ = serial("cv")
    validated = [c for c in sel.candidates if np.size(c.cv_errors)]
    others = [c for c in sel.candidates if not np.size(c.cv_errors)]
    assert validated and all(np.shape(c.cv_errors)[0] == len(CASES) for c in validated)
    assert all(math.isinf(c.scores["cv"]) for c in others)
    assert all(math.isfinite(c.scores["cv"]) for c in validated)
    # the contenders: per input and state count the best in-sample (aic-eff), and the n_contenders best overall
    by = {}
    for k, c in enumerate(sel.candidates):
        by.setdefault((c.input, c.n_states), []).append(k)
    ids = {id(c) for c in validated}
    assert len(validated) >= min(len(sel.candidates), max(len(by), OPTS.n_contenders))
    assert all(any(id(sel.candidates[k]) in ids for k in group) for group in by.values())
    assert sel.selected in validated


def test_select_lpv_is_the_generators_result():
    one, _ = serial()
    _same(one, select_lpv(BY_INPUT, ("p",), OPTS))
    _same(one, run_steps(select_lpv_steps(BY_INPUT, ("p",), OPTS, width=1)))


def test_a_case_recipe_builds_the_same_cases_in_another_process():
    rng = np.random.default_rng(0)
    records = []
    for amp in (0.2, 0.5):
        t = np.arange(0.0, 0.2, 1e-3)
        theta = amp * np.clip((t - 0.02) / 0.05, 0.0, 1.0)
        y = np.asfortranarray(rng.normal(scale=1e-3, size=(len(t), 2)))
        records.append(SvgRecord(t, y, theta, h=0.01 * theta, theta=0.02 * theta))
    names = available_signals(records)
    recipe = CaseRecipe.of(records, names, names[0], ref=PAPER_REFERENCE, kuessner=KUESSNER_SEARS_SPARKS,
                           decimate=2)
    here = library_cases(records, names, names[0], ref=PAPER_REFERENCE, kuessner=KUESSNER_SEARS_SPARKS, decimate=2)
    there = pickle.loads(pickle.dumps(recipe)).cases()
    assert (recipe.signals, recipe.input, recipe.decimate) == (tuple(names), names[0], 2)
    for a, b in zip(here, there, strict=True):
        for x, z in zip(a, b, strict=True):
            assert np.array_equal(x, z)
    with pytest.raises(AttributeError):
        recipe.decimate = 3  # frozen: what travels is what was built


def test_every_input_is_searched_when_the_state_counts_run_out_before_a_stall():
    """One state count: no stall is possible (nothing to compare), the states run out for the first input and the
    search goes on with the next one."""
    opts = SelectionOptions(**{**OPTS.__dict__, "states": (1,)})
    sel = select_lpv(BY_INPUT, ("p",), opts)
    assert {c.input for c in sel.candidates} == {"u", "v"} and sel.searched_states == (1,)
    assert {sel.candidates[r["candidate"]].input for r in sel.table} == {"u", "v"}


def test_the_numerical_problems_are_merged_sorted_without_repeats():
    from svgpipe.ident.lpv.select import _merge_problems

    into = {"1 states, LTI": ["b", "a"]}
    _merge_problems(into, {"1 states, LTI": ["c", "a"], "2 states, p: B": ["z", "z"]})
    assert into == {"1 states, LTI": ["a", "b", "c"], "2 states, p: B": ["z"]}


def test_patience_zero_searches_every_state_count_once():
    """``patience`` 0: no early stop; each state count of each input enters the table once per threshold."""
    opts = SelectionOptions(**{**OPTS.__dict__, "patience": 0})
    sel = select_lpv(BY_INPUT, ("p",), opts)
    assert sel.searched_states == (1, 2)
    rows = [(sel.candidates[r["candidate"]].input, sel.candidates[r["candidate"]].n_states, r["threshold"])
            for r in sel.table]
    assert sorted(rows) == sorted((u, n, lam) for u in ("u", "v") for n in (1, 2) for lam in OPTS.thresholds)
