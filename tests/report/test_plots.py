"""The report figures show what they claim: the marked minimum is the grid's minimum, one row per k, ..."""

from __future__ import annotations

import numpy as np
import pandas as pd
from report_fakes import KS, fake_artifacts  # tests/support (on sys.path via tests/conftest.py)

from svgpipe.report import plots
from svgpipe.report.style import style


def _marker_lines(ax, marker: str) -> list:
    return [ln for ln in ax.get_lines() if ln.get_marker() == marker]


def test_edges_are_geometric_midpoints() -> None:
    e = plots._edges_log(np.array([1e-4, 1e-2, 1.0]))
    np.testing.assert_allclose(e, [1e-5, 1e-3, 1e-1, 10.0], rtol=1e-12)


def test_delta_aic_marks_the_minimum_and_the_selected_point() -> None:
    scores = fake_artifacts()["scores"].copy()
    # move the selection off the global minimum to see that the two marks are independent
    scores["selected"] = False
    at = np.isclose(scores["threshold"], 1e-3) & np.isclose(scores["alpha"], 1e-6)
    pick = scores.index[scores["normalize"] & at]
    scores.loc[pick, "selected"] = True
    with style():
        fig = plots.fig_delta_aic(scores)
    axes = [ax for ax in fig.axes if ax.get_label() != "<colorbar>"]
    assert len(axes) == 2  # one panel per normalize value, shared threshold only
    for ax, norm in zip(axes, (False, True), strict=True):
        sub = scores[scores["normalize"] == norm]
        best = sub.loc[sub["delta_aic"].idxmin()]
        squares, stars = _marker_lines(ax, "s"), _marker_lines(ax, "*")
        if norm:  # the panel with the selected point: a red square there, no star
            assert squares[0].get_xdata()[0] == 1e-3 and squares[0].get_ydata()[0] == 1e-6 and stars == []
        else:  # the other panel: a star on its own minimum
            assert squares == []
            assert stars[0].get_xdata()[0] == best["threshold"] and stars[0].get_ydata()[0] == best["alpha"]
            assert f"min $\\Delta$AIC = {best['delta_aic']:.3g}" in ax.get_title()
        assert ax.get_xscale() == "log" and ax.get_yscale() == "log"
        assert "threshold" in ax.get_xlabel() and "alpha" in ax.get_ylabel()


def test_delta_aic_per_equation_profiles() -> None:
    """With per-equation thresholds the profile panels show min over the other equation's threshold."""
    rows = []
    for a in (1e-6, 1e-3):
        for tl in (1e-3, 1e-2, 1e-1):
            for tm in (1e-3, 1e-2, 1e-1):
                rows.append({"normalize": False, "threshold_CL": tl, "threshold_CM": tm,
                             "threshold": tl if tl == tm else np.nan, "alpha": a,
                             "delta_aic": (np.log10(tl) + 2) ** 2 + (np.log10(tm) + 1) ** 2 + (a > 1e-4)})
    scores = pd.DataFrame(rows)
    scores["selected"] = scores["delta_aic"] == scores["delta_aic"].min()
    with style():
        fig = plots.fig_delta_aic(scores)
    axes = [ax for ax in fig.axes if ax.get_label() != "<colorbar>"]
    assert len(axes) == 3
    # the selected point (threshold_CL = 1e-2, threshold_CM = 1e-1) is off the diagonal: the shared panel
    # gets a star on its own minimum, the profile panels show the selection at the right thresholds
    assert _marker_lines(axes[0], "s") == [] and len(_marker_lines(axes[0], "*")) == 1
    sq_cl, sq_cm = _marker_lines(axes[1], "s")[0], _marker_lines(axes[2], "s")[0]
    assert (sq_cl.get_xdata()[0], sq_cm.get_xdata()[0]) == (1e-2, 1e-1)
    assert sq_cl.get_ydata()[0] == 1e-6
    diag = scores[scores["threshold"].notna()]
    best = diag.loc[diag["delta_aic"].idxmin()]
    star = _marker_lines(axes[0], "*")[0]
    assert (star.get_xdata()[0], star.get_ydata()[0]) == (best["threshold"], best["alpha"])


def test_delta_aic_per_equation_alphas() -> None:
    """With one alpha per equation (issue 26) each profile panel's y axis is its equation's alpha: a selected point
    with alpha_CL != alpha_CM is marked at (threshold_CL, alpha_CL) and (threshold_CM, alpha_CM)."""
    rows = []
    for al in (1e-6, 1e-3):
        for am in (1e-6, 1e-3):
            for tl in (1e-3, 1e-1):
                for tm in (1e-3, 1e-1):
                    rows.append({"normalize": False, "threshold_CL": tl, "threshold_CM": tm, "alpha_CL": al,
                                 "alpha_CM": am, "threshold": tl if tl == tm else np.nan,
                                 "alpha": al if al == am else np.nan,
                                 "delta_aic": float((al > 1e-4) + (am < 1e-4) + (tl > 1e-2) + (tm < 1e-2))})
    scores = pd.DataFrame(rows)
    scores["selected"] = scores["delta_aic"] == 0.0
    assert scores["selected"].sum() == 1
    with style():
        fig = plots.fig_delta_aic(scores)
    axes = [ax for ax in fig.axes if ax.get_label() != "<colorbar>"]
    assert len(axes) == 3
    sq_cl, sq_cm = _marker_lines(axes[1], "s")[0], _marker_lines(axes[2], "s")[0]
    assert (sq_cl.get_xdata()[0], sq_cl.get_ydata()[0]) == (1e-3, 1e-6)
    assert (sq_cm.get_xdata()[0], sq_cm.get_ydata()[0]) == (1e-1, 1e-3)
    assert _marker_lines(axes[0], "s") == [] and len(_marker_lines(axes[0], "*")) == 1  # shared panel: its own min


def test_gust_histories_one_row_per_k_with_every_case() -> None:
    art = fake_artifacts()
    with style():
        fig = plots.fig_gust_histories(art["predictions"], art["cases"], derivatives=True)
    axes = fig.axes
    assert len(axes) == 2 * len(KS)
    for i, k in enumerate(KS):
        assert axes[2 * i].get_title(loc="left").startswith(f"k = {k:.3g}")
        assert len(axes[2 * i].get_lines()) == 2 * 3  # two signs x (CFD, min AIC, overfit)
    assert "1/s" in axes[0].get_ylabel() and axes[-1].get_xlabel() == "t [s]"


def test_lpv_and_pole_zero_figures() -> None:
    art = fake_artifacts()
    with style():
        fig = plots.fig_lpv(art["lpv_predictions"], "overfit")
        pz = plots.fig_pole_zero(art["lpv_frozen"])
        empty = plots.fig_lpv(art["lpv_predictions"].iloc[0:0], "min_aic")
    assert len(fig.axes) == 3 * 2
    assert "(held out)" in fig.axes[3].get_title(loc="left")
    assert "deg" in fig.axes[0].get_ylabel()
    panels = [ax for ax in pz.axes if ax.get_label() != "<colorbar>"]
    n_points = sum(len(c.get_offsets()) for c in panels[0].collections)
    frozen = art["lpv_frozen"]
    assert n_points == int((frozen["gust_model"] == "min_aic").sum())
    assert len(empty.axes) == 1 and not empty.axes[0].axison


def test_pole_zero_map_shows_p_in_the_unit_of_the_lpv_model_file() -> None:
    """The colour bar says rad, as the model file's scheduling.units does (issue 12), and the colour range is
    the frozen p values themselves (not converted to degrees)."""
    import pandas as pd

    from svgpipe.report import plots
    from svgpipe.report.style import style

    frozen = pd.DataFrame({"gust_model": "min_aic", "p": [0.1, 0.1, 1.2, 1.2], "kind": ["pole", "zero_dCL"] * 2,
                           "re": [-10.0, -3.0, -12.0, 4.0], "im": [0.0, 0.0, 0.0, 0.0]})
    with style():
        fig = plots.fig_pole_zero(frozen, gust_models=("min_aic",))
    labels = [ax.get_ylabel() for ax in fig.axes] + [ax.get_xlabel() for ax in fig.axes]
    assert any("[rad]" in lab for lab in labels) and not any("[deg]" in lab for lab in labels)
    limits = [coll.get_clim() for ax in fig.axes for coll in ax.collections if coll.get_array() is not None]
    assert limits and all(lo == 0.1 and hi == 1.2 for lo, hi in limits)
