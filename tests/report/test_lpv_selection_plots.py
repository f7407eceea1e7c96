"""The report's LPV-selection part (svgpipe.report.lpv_selection_plots): the Delta map over threshold x state count
and the frozen pole/zero map along each scheduling signal, from frames of the ``lpv`` stage's columns."""

from __future__ import annotations

import numpy as np
import pandas as pd
from matplotlib.image import AxesImage
from matplotlib.patches import Rectangle

from svgpipe.report import html as H
from svgpipe.report.files import REPORT_FILES, REPORT_INPUTS
from svgpipe.report.lpv_selection_plots import (
    LPV_SELECTION_FILES,
    fig_lpv_frozen_signals,
    fig_lpv_selection,
    lpv_selection_figures,
    lpv_selection_section,
)
from svgpipe.report.style import style

LAMS = (1e-3, 1e-2, 1e-1)


def _selection() -> pd.DataFrame:
    """min_aic searched 1..3 states (3 not searched beyond), the selected model at (2 states, lambda 1e-2)."""
    rows = []
    for n, deltas in ((1, (40.0, 40.0, 90.0)), (2, (5.0, 0.0, 12.0))):
        for lam, d in zip(LAMS, deltas, strict=True):
            rows.append({"gust_model": "min_aic", "input": "z_K(theta_svg)", "n_states": n, "threshold": lam,
                         "support": "z_K(theta_svg):ABCD", "signals": "z_K(theta_svg) h" if d == 5.0 else
                         "z_K(theta_svg)", "n_params": 10 * n, "delta_bic-eff": d,
                         "selected": n == 2 and lam == 1e-2})
    return pd.DataFrame(rows)


def test_selection_map_shows_delta_and_marks_the_selected_model() -> None:
    with style():
        fig = fig_lpv_selection(_selection())
    ax = fig.axes[0]
    image = next(a for a in ax.get_children() if isinstance(a, AxesImage))
    np.testing.assert_allclose(image.get_array().filled(np.nan), [[41, 41, 91], [6, 1, 13]])
    frames = [p for p in ax.patches if isinstance(p, Rectangle) and p.get_edgecolor()[0] > 0.8]
    assert [(r.get_x(), r.get_y()) for r in frames] == [(0.5, 0.5)]  # column lambda = 1e-2, row 2 states
    assert "2 states" in ax.get_title()
    labels = [t.get_text() for t in ax.texts]
    assert any("h$" in s for s in labels) and any(s.endswith("\n20") for s in labels)


def test_frozen_map_per_signal_with_its_unit() -> None:
    rows = []
    for signal, unit, values in (("z_K(theta_svg)", "rad", (0.0, 1.5)), ("h", "m", (-0.08, 0.0))):
        for v in values:
            rows += [{"gust_model": "min_aic", "signal": signal, "unit": unit, "p": v, "kind": "pole",
                      "re": -10.0 - v, "im": 0.0},
                     {"gust_model": "min_aic", "signal": signal, "unit": unit, "p": v, "kind": "zero_dCL",
                      "re": 5.0 * v, "im": 0.0}]
    with style():
        fig = fig_lpv_frozen_signals(pd.DataFrame(rows))
    titles = [a.get_title() for a in fig.axes if a.get_title()]
    assert len(titles) == 2 and "along $h$" in titles[1]
    assert sorted(a.get_ylabel() for a in fig.axes if "[" in a.get_ylabel() and "Im" not in a.get_ylabel()) == [
        "$h$ [m]", r"$z_K(\theta_{SVG})$ [rad]"]


def test_placeholders_section_and_file_names() -> None:
    """Without a selection (scheduling: paper) both figures are placeholders; the section lists each model's
    scheduling; the file names and inputs are the report's."""
    assert set(LPV_SELECTION_FILES) <= set(REPORT_FILES)
    assert REPORT_INPUTS["lpv_selection"] == "lpv/selection.parquet?"
    files = lpv_selection_figures({"lpv_selection": pd.DataFrame()}, dpi=40)
    assert set(files) == set(LPV_SELECTION_FILES) and all(v.startswith(b"\x89PNG") for v in files.values())
    page = H.Page("t")
    lpv_selection_section(page, {})
    assert page.sections == []
    model = {"metrics": {"n_states": 2, "scheduling": {"mode": "auto", "signals": ["z_K(theta_svg)", "h"],
                                                       "input": "z_K(theta_svg)", "blocks": {"z_K(theta_svg)": "ABCD",
                                                                                             "h": "AC"}},
                         "selection": {"criterion": "bic-eff", "n_eff": 1234.6, "searched_states": [1, 2, 3]},
                         "output_offset": [1e-4, -2e-4]}}
    lpv_selection_section(page, {"lpv_min_aic": model})
    html = page.render()
    assert "z_K(theta_svg):ABCD h:AC" in html and "1235" in html and "1 2 3" in html
