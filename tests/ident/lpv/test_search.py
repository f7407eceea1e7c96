"""Tests for svgpipe.ident.lpv.search: the scoring's simulations computed once (``ScoreMemo``)."""

from __future__ import annotations

from dataclasses import replace
from types import SimpleNamespace

import numpy as np

from svgpipe.ident.lpv.criteria import (
    case_errors,
    errors_of_outputs,
    model_outputs,
    residual_series,
    residuals_of_outputs,
)
from svgpipe.ident.lpv.search import ScoreMemo
from svgpipe.synth.svg_truth import SVG_SCHEDULES, paper_like_svg_truth, svg_angle, synthetic_svg_case


def _cases(names=("fast_step", "mid_45")):
    t = np.arange(0.0, 1.0, 4e-3)
    out = []
    for name in names:
        _, p, u, y = synthetic_svg_case(paper_like_svg_truth(), t, svg_angle(t, SVG_SCHEDULES[name]))
        out.append((t, p.reshape(-1, 1), u, y + 1e-3 * np.sin(7 * t)[:, None]))
    return out


def test_score_memo_gives_the_errors_and_residuals_of_one_simulation():
    """The memo's outputs give ``case_errors`` and ``residual_series`` bit for bit (with and without an output
    offset), are simulated once per (fit, cases) and again for other cases or another fit."""
    cases = _cases()
    fit = SimpleNamespace(model=paper_like_svg_truth())
    memo = ScoreMemo()
    outputs = memo.outputs(fit, cases)
    assert memo.outputs(fit, cases) is outputs  # the second request reads the memo
    for offset in (None, np.array([2e-4, -1e-4])):
        np.testing.assert_array_equal(errors_of_outputs(outputs, cases, offset), case_errors(fit.model, cases, offset))
        for a, b in zip(residuals_of_outputs(outputs, cases, offset), residual_series(fit.model, cases, offset),
                        strict=True):
            np.testing.assert_array_equal(a, b)
    assert np.all(case_errors(fit.model, cases, None) > 0)  # the noise makes the errors non-trivial
    fewer = cases[:1]
    assert len(memo.outputs(fit, fewer)) == 1  # other cases: their own simulation
    truth = fit.model
    scaled = SimpleNamespace(model=replace(truth, D0=2.0 * truth.D0))  # another fit: its own simulation
    other = memo.outputs(scaled, cases)
    np.testing.assert_array_equal(other[0], model_outputs(scaled.model, cases)[0])
    assert np.max(np.abs(other[0] - outputs[0])) > 1e-6


def _rate_truth_cases(signals):
    """Issue 27's truth (e) -- p = (z_K(theta_SVG), |theta_SVG'|), u = z_K, the rate in D only -- noise-free on
    the four training schedules, as ``library_cases`` builds them for ``signals`` (every 4th sample)."""
    from svgpipe.ident.lpv.library import SvgRecord, library_cases, scheduling_inputs
    from svgpipe.physics.lpv import simulate_lpv
    from svgpipe.synth.design import SvgSchedule
    from svgpipe.synth.svg_truth import LPV_TRAIN_SCHEDULES, rate_scheduled_svg_truth

    truth = rate_scheduled_svg_truth()
    records = []
    for name, *rest in LPV_TRAIN_SCHEDULES:
        sch = SvgSchedule(name, *rest)
        t = np.arange(0.0, sch.t_end + 0.4, 1e-3)
        deg, rate = sch.angle(t)
        rec = SvgRecord(t, np.zeros((len(t), 2)), np.deg2rad(deg), np.deg2rad(rate))
        P, u = scheduling_inputs(truth.scheduling, truth.input, rec)
        records.append(replace(rec, y=np.asarray(simulate_lpv(truth.model, t, P, u)[0])))
    return library_cases(records, signals, truth.input, decimate=4)


def test_the_forward_search_starts_a_branch_from_each_refitted_first_signal():
    """``_Search.forward``: one branch per first-step fit (``n_refit`` of them), the main branch first (the lowest
    cost of the first step), each branch's steps add one signal at a time from its own first signal, and no later
    branch reaches a set of signals an earlier one has; with ``n_refit = 1`` the plain greedy sequence."""
    from svgpipe.ident.lpv.search import _Search, run_steps
    from svgpipe.ident.lpv.table import SelectionOptions

    signals = ("z_K(theta_svg)", "theta_svg", "|theta_svg'|")
    cases = _rate_truth_cases(signals)
    branches = run_steps(_Search(cases, signals, SelectionOptions()).forward(2))
    assert len(branches) == 2
    firsts = [b[1][0] for b in branches]
    assert all(len(f.support.used()) == 1 and f.support.blocks[f.support.used()[0]] == "ABCD" for f in firsts)
    assert firsts[0].cost <= firsts[1].cost and firsts[0].support.used() != firsts[1].support.used()
    reached = []
    for b in branches:
        assert b[0][0] is branches[0][0][0] and b[0][1] == np.inf  # the shared LTI start
        for (prev, _), (fit, gain) in zip(b[:-1], b[1:], strict=True):
            assert len(fit.support.used()) == len(prev.support.used()) + 1 and gain > 0
            assert set(prev.support.used()) <= set(fit.support.used())
        assert not set(f.support.used() for f, _ in b[1:]) & set(reached)
        reached += [f.support.used() for f, _ in b[1:]]
    greedy = run_steps(_Search(cases, signals, SelectionOptions(n_refit=1)).forward(2))
    assert len(greedy) == 1


def test_a_branch_model_replaces_the_kept_one_only_when_its_extra_parameters_pay():
    """``_replaces``: the rule of ``_step_pays`` between the main branch's model and another branch's, either way
    round; with as many parameters the lower cost; a model never replaces itself."""
    from svgpipe.ident.lpv.problem import LpvSupport
    from svgpipe.ident.lpv.search import _replaces, _step_pays
    from svgpipe.ident.lpv.table import SelectionOptions

    def fit(blocks, cost):
        return SimpleNamespace(support=LpvSupport(blocks), n_states=2, cost=cost)

    search = SimpleNamespace(floor=lambda f: 0.0, opts=SelectionOptions())
    small, large = fit(("ABCD", ""), 1e-3), fit(("ABCD", "D"), 1e-3 / 1.5)  # 2 more parameters, cost / 1.5
    lam_pays = 0.2  # (1.5 - 1) / 2 = 0.25 >= 0.2
    assert _step_pays(small, large, lam_pays, 0.0) and not _step_pays(small, large, 0.3, 0.0)
    assert _replaces(search, small, large, lam_pays) and not _replaces(search, small, large, 0.3)
    assert not _replaces(search, large, small, lam_pays) and _replaces(search, large, small, 0.3)
    other = fit(("", "ABCD"), 0.9e-3)
    assert _replaces(search, small, other, 0.3) and not _replaces(search, other, small, 0.3)
    assert not _replaces(search, small, small, 0.0)
