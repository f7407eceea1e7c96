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
