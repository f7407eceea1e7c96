"""Sparse LPV selection (svgpipe.ident.lpv.select) on three synthetic truths, through the whole data path.

Truths: (a) the paper-like truth, p = u = z_K(theta_SVG), 2 states; (b) p = theta_SVG, 3 states (B_1 = 0);
(c) p = (z_K(theta_SVG), heave h), 2 states, coupled with the free wing. Each dataset is written by
``svgpipe synth`` from a truth JSON (the ``lpv.scheduling`` keys) with Fluent warts and noise 5e-4 on C_L and
C_M, read back with the Fluent readers, and turned into residual loads by subtracting the truth gust model's
response to the measured motion (the paper's procedure with the exact gust model). Four schedules train, the
45 deg step is held out; held-out errors are against the noise-free truth.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from svgpipe.ident.lpv.criteria import CRITERIA, case_errors
from svgpipe.ident.lpv.library import SvgRecord, library_cases
from svgpipe.ident.lpv.select import LpvSelection, SelectionOptions, select_lpv_records
from svgpipe.io.dataset.formats import read_table
from svgpipe.models.gust_file import gust_model_to_dict
from svgpipe.physics.lpv import lpv_to_dict, simulate_lpv
from svgpipe.synth.design import Design, SteadyCase, SvgCase, SvgSchedule, paper_design
from svgpipe.synth.generate import CL0, CM0, synthesize
from svgpipe.synth.paper_models import paper_eq14_model
from svgpipe.synth.svg_truth import (
    SvgLpvTruth,
    angle_scheduled_svg_truth,
    heave_coupled_svg_truth,
    paper_like_svg_truth,
)
from svgpipe.synth.truth import resolve_truth, simulate_cases, svg_loads

# the whole module on one worker (make test uses --dist loadgroup), so that its session fixtures are built once
pytestmark = pytest.mark.xdist_group("ident-lpv_select")

DT = 1e-3
DECIMATE = 4
HELD_OUT = "svg_step45"
DESIGN = Design(
    "lpv-truths", (),
    (*paper_design().svg, SvgCase("svg_step60", SvgSchedule("step60", 60.0, t_on=0.1, rise=0.03, hold=0.5, fall=0.5),
                                  0.5)),
    (SteadyCase("steady", 0.2),),
)


def _dataset(folder: Path, svg: SvgLpvTruth) -> tuple[dict[str, SvgRecord], dict[str, np.ndarray]]:
    """Synthesize the truth with warts and noise; per SVG case the measured record (residual loads, angle,
    heave, pitch from the files) and the clean residual on the same samples."""
    truth_file = folder / "truth_in.json"
    lpv = {**lpv_to_dict(svg.model), "scheduling": {"p": list(svg.scheduling), "u": svg.input}}
    truth_file.write_text(json.dumps({"gust_model": gust_model_to_dict(paper_eq14_model()), "lpv": lpv}))
    data = folder / "data"
    synthesize(truth_file, data, warts=True, noise=5e-4, seed=3, dt=DT, design=DESIGN)
    truth = resolve_truth(truth_file)
    clean = dict(zip((c.case_id for c in DESIGN.cases), simulate_cases(truth, DESIGN.cases, DT), strict=True))
    records, residual = {}, {}
    with open(data / "cases.csv", newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["kind"] == "svg"]
    for row in rows:
        # a report file with cl, cm (or two legacy histories) and the motion file, joined on the time step
        by_column = {}
        for name in row["files"].split(";"):
            table = read_table(data / name)
            steps = np.rint(table.column(table.time_column()) / DT).astype(int)
            by_column.update({c: dict(zip(steps, table.column(c), strict=True)) for c in table.columns})
        k = np.array(sorted(set(by_column["cl"]) & set(by_column["cm"]) & set(by_column["heave"])))
        col = {c: np.array([by_column[c][i] for i in k]) for c in ("cl", "cm", "heave", "pitch", "svg-angle")}
        sig = clean[row["case_id"]]
        case = next(c for c in DESIGN.svg if c.case_id == row["case_id"])
        lpv_clean = svg_loads(truth, sig.t, *case.schedule.angle(sig.t), sig.h, sig.theta)
        wing = np.column_stack([sig.dCL, sig.dCM]) - lpv_clean  # loads due to the wing's own motion
        y = np.column_stack([col["cl"] - CL0, col["cm"] - CM0]) - wing[k]
        records[row["case_id"]] = SvgRecord(k * DT, y, np.deg2rad(col["svg-angle"]), h=col["heave"],
                                            theta=col["pitch"])
        residual[row["case_id"]] = lpv_clean[k]
    return records, residual


def _select(folder: Path, svg: SvgLpvTruth, states: tuple[int, ...]) -> tuple[LpvSelection, float, dict]:
    records, clean = _dataset(folder, svg)
    train = [r for cid, r in sorted(records.items()) if cid != HELD_OUT]
    sel = select_lpv_records(train, decimate=DECIMATE, options=SelectionOptions(states=states))
    # the held-out schedule, simulated on its full grid from the measured signals, against the clean truth
    (t, P, u, _), = library_cases([records[HELD_OUT]], sel.selected_signals, sel.selected.input)
    held = np.sqrt(case_errors(sel.model, [(t, P, u, clean[HELD_OUT])])[0])
    return sel, float(held.max()), records


@pytest.fixture(scope="session")
def truth_a(tmp_path_factory):
    return _select(tmp_path_factory.mktemp("a"), SvgLpvTruth(paper_like_svg_truth()), (1, 2, 3))


@pytest.fixture(scope="session")
def truth_b(tmp_path_factory):
    return _select(tmp_path_factory.mktemp("b"), angle_scheduled_svg_truth(), (2, 3, 4))


@pytest.fixture(scope="session")
def truth_c(tmp_path_factory):
    return _select(tmp_path_factory.mktemp("c"), heave_coupled_svg_truth(), (1, 2, 3))


def _blocks(sel: LpvSelection) -> dict[str, str]:
    return {sel.signals[i]: b for i, b in enumerate(sel.selected.fit.support.blocks) if b}


@pytest.mark.slow
def test_truth_a_paper_form_is_selected(truth_a):
    sel, held, _ = truth_a
    assert sel.selected_signals == ("z_K(theta_svg)",) and sel.selected.n_states == 2
    assert _blocks(sel) == {"z_K(theta_svg)": "ABCD"}
    assert held < 0.01
    # the default bic-eff and aic-eff agree; Eq. 11's form (no sample count) does not pay for the scheduling of
    # the truth and picks a smaller model (issue 14)
    by = {c: min(sel.candidates, key=lambda s, c=c: s.scores[c]) for c in CRITERIA}
    assert sel.options.criterion == "bic-eff" and by["aic-eff"] is sel.selected
    assert by["eq11"].n_params < sel.selected.n_params


@pytest.mark.slow
def test_truth_b_angle_and_three_states_are_selected(truth_b):
    sel, held, _ = truth_b
    assert sel.selected_signals == ("theta_svg",) and sel.selected.n_states == 3
    assert _blocks(sel) == {"theta_svg": "ACD"}  # B_1 = 0 in the truth
    assert held < 0.01


@pytest.mark.slow
def test_truth_c_heave_coupling_is_selected(truth_c):
    sel, held, records = truth_c
    assert sel.selected_signals == ("z_K(theta_svg)", "h") and sel.selected.n_states == 2
    blocks = _blocks(sel)
    assert blocks["z_K(theta_svg)"] == "ABCD" and set("AC") <= set(blocks["h"])  # the truth's A_h, C_h
    assert held < 0.01
    assert all(r.h is not None and np.ptp(r.h) > 0.02 for r in records.values())  # the wing did heave


@pytest.mark.slow
def test_selection_table_is_a_threshold_by_state_map(truth_a):
    sel, _, _ = truth_a
    rows = json.loads(json.dumps(sel.rows()))
    assert len(rows) == len(sel.options.states) * len(sel.options.thresholds)
    assert sum(r["selected"] for r in rows) >= 1
    assert all(r["selected"] == (r["support"] == "z_K(theta_svg):ABCD" and r["n_states"] == 2) for r in rows)
    states, thresholds, delta = sel.delta_map("aic-eff")
    assert delta.shape == (len(states), len(thresholds)) and np.min(delta) == 0.0
    assert delta[states.index(2)].min() == 0.0
    assert sel.searched_states == (1, 2, 3)  # 3 states did not improve on 2: the search stopped there
    # each row's model is the first on its backward path whose groups all reach the threshold
    for row in sel.table:
        imp = sel.candidates[row["candidate"]].importance
        assert min(imp.values(), default=np.inf) >= row["threshold"]


def test_selection_smoke_on_two_candidates():
    """Fast: the paper-like truth simulated with noise, two candidate signals, two state counts -- the truth's
    signal, blocks and state count, with importances and criteria consistent with the table."""
    from svgpipe.synth.svg_truth import SVG_SCHEDULES, svg_angle, synthetic_svg_case

    truth = paper_like_svg_truth()
    t = np.arange(0.0, 2.0, 1e-3)
    rng = np.random.default_rng(11)
    records = []
    for name in ("fast_step", "mid_45", "step60_slow_retract"):
        theta = svg_angle(t, SVG_SCHEDULES[name])
        _, _, _, y = synthetic_svg_case(truth, t, theta)
        records.append(SvgRecord(t, y + 5e-4 * rng.normal(size=y.shape), theta))
    opts = SelectionOptions(states=(1, 2), thresholds=(1e-3, 1e-2), max_signals=1, criterion="cv")
    sel = select_lpv_records(records, signals=("theta_svg", "z_K(theta_svg)"), decimate=4, options=opts)
    assert sel.selected_signals == ("z_K(theta_svg)",) and sel.selected.n_states == 2
    assert sel.selected.fit.support.blocks == ("", "ABCD")
    rows = [r for r in sel.table if sel.candidates[r["candidate"]] is sel.selected]
    assert min(sel.selected.importance.values()) >= min(r["threshold"] for r in rows)  # how the table is cut
    assert sel.selected.cv_error < 1.5 * sel.selected.error  # the held-out schedules are predicted as well
    n_samples = sum(len(r.t[::4]) for r in records) * 2  # samples x outputs
    assert 0.6 * n_samples < sel.n_eff < 1.05 * n_samples  # residuals close to the white measurement noise
    # the exported view: the selected signal only, modal coordinates, the same input-output behaviour
    assert sel.model.n_p == 1 and sel.selected_units == (("z_K(theta_svg)", "rad"), ("z_K(theta_svg)", "rad"))
    (t4, P, u, _), = library_cases(records[:1], ("theta_svg", "z_K(theta_svg)"), decimate=4)
    np.testing.assert_allclose(simulate_lpv(sel.model, t4, P[:, 1:], u)[0],
                               simulate_lpv(sel.selected.fit.model, t4, P, u)[0], rtol=1e-8, atol=1e-10)


def test_the_input_is_chosen_from_the_library_too():
    """Two input candidates for the paper-like truth (u = z_K(theta_SVG)): the true one wins by the criterion."""
    from svgpipe.synth.svg_truth import SVG_SCHEDULES, svg_angle, synthetic_svg_case

    t = np.arange(0.0, 2.0, 1e-3)
    rng = np.random.default_rng(12)
    records = []
    for name in ("fast_step", "mid_45", "step60_slow_retract"):
        theta = svg_angle(t, SVG_SCHEDULES[name])
        _, _, _, y = synthetic_svg_case(paper_like_svg_truth(), t, theta)
        records.append(SvgRecord(t, y + 5e-4 * rng.normal(size=y.shape), theta))
    opts = SelectionOptions(states=(2,), thresholds=(1e-3,), max_signals=1)
    sel = select_lpv_records(records, signals=("z_K(theta_svg)",), inputs=("theta_svg", "z_K(theta_svg)"),
                             decimate=4, options=opts)
    assert sel.inputs == ("theta_svg", "z_K(theta_svg)") and sel.selected.input == "z_K(theta_svg)"
    other = next(s for s in sel.candidates if s.input == "theta_svg")
    assert other.scores["bic-eff"] > sel.selected.scores["bic-eff"] + 100


def _paper_records(seed: int, noise: float, extra=None) -> list[SvgRecord]:
    """The paper-like truth on three schedules, 2 s at 1 ms, with noise (and ``extra(theta, u, y)`` added)."""
    from svgpipe.synth.svg_truth import SVG_SCHEDULES, svg_angle, synthetic_svg_case

    t = np.arange(0.0, 2.0, 1e-3)
    rng = np.random.default_rng(seed)
    records = []
    for name in ("fast_step", "mid_45", "step60_slow_retract"):
        theta = svg_angle(t, SVG_SCHEDULES[name])
        _, _, u, y = synthetic_svg_case(paper_like_svg_truth(), t, theta)
        y = y + (0.0 if extra is None else extra(t, theta, u, y)) + noise * rng.normal(size=y.shape)
        records.append(SvgRecord(t, y, theta))
    return records


def test_the_error_floor_keeps_processing_error_out_of_the_model():
    """Noise-free data with a small systematic error that a second signal can represent exactly (a D block of
    |theta_SVG'|: 2e-4 of the loads' scale times |theta_SVG'| u / max): without the error floor the selection
    takes |theta_SVG'| in; with the default floor (1e-6: the paper's form leaves an error below 1e-8) it stays out."""
    def extra(t, theta, u, y):
        rate = np.abs(np.gradient(theta, t))
        return 2e-4 * np.max(np.abs(y), axis=0) * (rate * u / np.max(rate * u))[:, None]

    records = _paper_records(3, 0.0, extra)
    names = ("z_K(theta_svg)", "|theta_svg'|")
    base = {"states": (2,), "thresholds": (1e-4, 1e-3, 1e-2), "max_signals": 2}
    plain = select_lpv_records(records, signals=names, decimate=4,
                               options=SelectionOptions(**base, error_floor=0.0, rate_floor=0.0))
    floored = select_lpv_records(records, signals=names, decimate=4, options=SelectionOptions(**base))
    assert plain.selected_signals == names
    assert floored.selected_signals == ("z_K(theta_svg)",) and floored.selected.n_states == 2
    assert floored.options.error_floor == 1e-6 and floored.selected.error < 1e-2 * 1e-6


def test_the_constant_offset_of_the_residuals_is_fitted_not_modelled():
    """A constant in the residual loads (an error of the steady C_L^0, C_M^0: here 2e-3 and -1e-3, four times
    the noise) is the fit's output offset, recovered to 1e-4; the model stays the truth's (2 states, z_K) and its
    errors are those of the noise."""
    offset = np.array([2e-3, -1e-3])
    records = _paper_records(4, 5e-4, lambda t, theta, u, y: np.broadcast_to(offset, y.shape))
    opts = SelectionOptions(states=(1, 2), thresholds=(1e-3,), max_signals=1)
    sel = select_lpv_records(records, signals=("z_K(theta_svg)",), decimate=4, options=opts)
    assert sel.selected_signals == ("z_K(theta_svg)",) and sel.selected.n_states == 2
    np.testing.assert_allclose(sel.offset, offset, rtol=0, atol=1e-4)
    assert sel.selected.n_params == sel.selected.fit.support.n_params(2) + 2  # the offset counted in d


def test_the_search_is_a_generator_of_progress_events_and_stops_early():
    """select_lpv_records_steps yields one text per fit and returns what select_lpv_records returns; with
    patience 1 the state counts after the first that does not improve the criterion are not searched (and have
    no rows), with patience 0 every one is."""
    from svgpipe.ident.lpv.select import run_steps, select_lpv_records_steps

    records = _paper_records(5, 5e-4)
    opts = SelectionOptions(states=(1, 2, 3, 4), thresholds=(1e-3,), max_signals=1, max_nfev=15, polish_nfev=10)
    steps = select_lpv_records_steps(records, signals=("z_K(theta_svg)",), decimate=8, options=opts)
    events = []
    while True:
        try:
            events.append(next(steps))
        except StopIteration as stop:
            sel = stop.value
            break
    assert len(events) >= 6 and all(isinstance(e, str) and "states" in e for e in events)
    assert sel.searched_states == (1, 2, 3) and sorted({r["n_states"] for r in sel.rows()}) == [1, 2, 3]
    again = run_steps(select_lpv_records_steps(records, signals=("z_K(theta_svg)",), decimate=8, options=opts))
    assert again.selected.scores == sel.selected.scores  # deterministic
    every = select_lpv_records(records, signals=("z_K(theta_svg)",), decimate=8,
                               options=SelectionOptions(**{**opts.__dict__, "patience": 0}))
    assert every.searched_states == (1, 2, 3, 4)


def test_leave_one_schedule_out_folds_never_train_on_their_held_out_schedule(monkeypatch):
    """``loso_folds``: each case held out exactly once, never among its own training indices; ``fold_fits`` refits
    a candidate on exactly those cases (the fit calls are recorded)."""
    from svgpipe.ident.lpv import select as lpv_select
    from svgpipe.ident.lpv.select import fold_fits, loso_folds

    assert loso_folds(1) == [] and loso_folds(0) == []
    for n in (2, 3, 4, 7):
        folds = loso_folds(n)
        assert [held for _, held in folds] == list(range(n))
        for train, held in folds:
            assert held not in train and sorted(train) == [j for j in range(n) if j != held]
    records = _paper_records(5, 5e-4)[:3]
    opts = SelectionOptions(states=(1,), thresholds=(1e-3,), max_signals=1, cv_nfev=2)
    sel = select_lpv_records(records, signals=("z_K(theta_svg)",), decimate=8, options=opts)
    cases = {u: library_cases(records, sel.signals, u, decimate=8) for u in sel.inputs}
    seen = []
    original = lpv_select._Search.fit

    def spy(self, n, support, warm=None, cases=None, **kw):
        if cases is not None:
            seen.append([next(j for j, c in enumerate(self.cases) if c is k) for k in cases])
        return original(self, n, support, warm=warm, cases=cases, **kw)

    monkeypatch.setattr(lpv_select._Search, "fit", spy)
    k = sel.candidates.index(sel.selected)
    held = [h for _, h in fold_fits(sel, cases, k)]
    assert held == [0, 1, 2] and seen == [[1, 2], [0, 2], [0, 1]]


def test_a_rate_signal_has_the_larger_error_floor():
    """``criteria_floor``: rate_floor for a support that uses |theta_SVG'|, error_floor otherwise."""
    from svgpipe.ident.lpv.problem import LpvSupport
    from svgpipe.ident.lpv.select import criteria_floor

    class Fit:
        def __init__(self, blocks):
            self.support = LpvSupport(blocks)

    names = ("theta_svg", "|theta_svg'|")
    opts = SelectionOptions(error_floor=1e-6, rate_floor=1e-5)
    assert criteria_floor(Fit(("ABCD", "")), names, opts) == 1e-6
    assert criteria_floor(Fit(("ABCD", "CD")), names, opts) == 1e-5
    assert criteria_floor(Fit(("", "")), names, opts) == 1e-6
    assert criteria_floor(Fit(("", "D")), names, SelectionOptions(error_floor=1e-4, rate_floor=1e-5)) == 1e-4


def test_the_search_on_a_process_pool_is_the_serial_search_bit_for_bit():
    """The search's pieces (the fits, predicted costs and backward paths of up to two (input, state count)
    searches under way, one contender's polish) mapped on a pool of 2 processes -- a state count of the second
    input searched beside the first input's, before the first input's early stop is known -- give the serial
    search's candidates, scores, table and state counts exactly."""
    from svgpipe.ident.lpv.select import run_steps, select_lpv_records_steps
    from svgpipe.pipeline.executors import ProcessExecutor

    records = _paper_records(5, 5e-4)
    opts = SelectionOptions(states=(1, 2, 3, 4), thresholds=(1e-3,), max_signals=1, max_nfev=15, polish_nfev=10)
    kw = {"signals": ("z_K(theta_svg)",), "inputs": ("z_K(theta_svg)", "theta_svg"), "decimate": 8, "options": opts}
    serial = run_steps(select_lpv_records_steps(records, **kw))
    pool, rounds = ProcessExecutor(2), []

    def mapper(func, items, label):
        keys = {(it[0].input, _job_states(it[-1])) for it in items} if func.__name__ == "_job_task" else set()
        rounds.append((func.__name__, keys))
        return list(pool.imap(func, items))

    try:
        parallel = run_steps(select_lpv_records_steps(records, **kw, mapper=mapper, width=2))
    finally:
        pool.close()
    assert parallel.searched_states == serial.searched_states and parallel.table == serial.table
    assert len(parallel.candidates) == len(serial.candidates) and parallel.n_eff == serial.n_eff
    for a, b in zip(parallel.candidates, serial.candidates, strict=True):
        assert (a.input, a.n_states, a.fit.support) == (b.input, b.n_states, b.fit.support)
        assert np.array_equal(a.fit.theta, b.fit.theta) and a.scores == b.scores
    assert parallel.selected.scores == serial.selected.scores
    searches = [keys for name, keys in rounds if name == "_job_task"]
    assert searches[0] == {("z_K(theta_svg)", 1), ("theta_svg", 1)}  # the two inputs' first state count at once
    assert max(len(k) for k in searches) == 2  # never more than 2 searches under way
    assert set().union(*searches) >= {(c.input, c.n_states) for c in serial.candidates}
    assert any(name == "_contender_task" for name, _ in rounds)  # the contenders' polish went through the mapper


def _job_states(job):
    """The state count of a piece of work of the search (``search.Job``)."""
    fit = getattr(job, "current", None) or getattr(job, "start", None) or getattr(job, "fit", None)
    return job.n if hasattr(job, "n") else fit.n_states
