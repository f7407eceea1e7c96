"""Assemble the run report from the artifacts the runner hands to the ``report`` stage: the figures (PNG)
and ``index.html``, a fixed set of files (:data:`~svgpipe.report.files.REPORT_FILES`). A missing artifact (e.g.
no SVG cases in a gust-only run) gives a placeholder figure and a note on the page, never an error.

The page is self-contained: inline CSS, no scripts, images referenced by file name next to the page, links
only to files inside ``report/`` (the stage copies the model files it links into ``report/models/``), so the
folder can be mailed or published on its own. The report stage's own manifest entry (its timing) is left out
of the page, so rerendering the same artifacts gives byte-identical files.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from svgpipe.report import html as H
from svgpipe.report import plots
from svgpipe.report.control_plots import control_section
from svgpipe.report.files import REPORT_FILES
from svgpipe.report.lpv_selection_plots import lpv_selection_figures, lpv_selection_section
from svgpipe.report.sections import (
    _gust_histories,
    _gust_models,
    _indicial_and_differentiation,
    _overview,
    _run_log,
    _selection,
    _svg,
)
from svgpipe.report.style import png_bytes, style
from svgpipe.report.tables import gust_equation_set


def _figures(data: Mapping[str, Any], dpi: int) -> dict[str, bytes]:
    out: dict[str, bytes] = {}
    with style():
        out["fig5_delta_aic.png"] = png_bytes(plots.fig_delta_aic(data.get("scores")), dpi)
        eq_rows = []
        for key, title in (("min_aic", "min-AIC model (cf. paper Eq. 14)"), ("overfit", "overfit model (cf. Eq. 16)")):
            if data.get(key):
                eq_rows.append((title, gust_equation_set(data[key], key).mathtext_rows))
        if eq_rows:
            out["eq_gust_models.png"] = png_bytes(plots.fig_equations(eq_rows), dpi, tight=True)
        else:
            out["eq_gust_models.png"] = png_bytes(plots.placeholder("no gust models in this run"), dpi)
        out["fig6_loads.png"] = png_bytes(plots.fig_gust_histories(data.get("predictions"), data.get("cases")), dpi)
        out["fig7_load_rates.png"] = png_bytes(
            plots.fig_gust_histories(data.get("predictions"), data.get("cases"), derivatives=True), dpi)
        out["fig9_lti_fit.png"] = png_bytes(plots.fig_lti_fit(data.get("lti_predictions")), dpi)
        out["fig10_lpv_min_aic.png"] = png_bytes(plots.fig_lpv(data.get("lpv_predictions"), "min_aic"), dpi)
        out["fig11_lpv_overfit.png"] = png_bytes(plots.fig_lpv(data.get("lpv_predictions"), "overfit"), dpi)
        out["fig_frozen_pole_zero.png"] = png_bytes(plots.fig_pole_zero(data.get("lpv_frozen")), dpi)
        out["fig_indicial.png"] = png_bytes(_indicial(data.get("min_aic")), dpi)
    return {**out, **lpv_selection_figures(data, dpi)}


def _indicial(model: Mapping[str, Any] | None) -> Any:
    """The min-AIC model's Wagner and Kuessner functions (fitted or the classical ones) against the exact ones."""
    if not model:
        return plots.placeholder("no gust model in this run")
    from svgpipe.models.gust_file import gust_model_from_dict
    from svgpipe.report.indicial_plots import indicial_figure

    gm = gust_model_from_dict(model)
    return indicial_figure({"wagner": gm.wagner, "kuessner": gm.kuessner}, label="min-AIC model")


def build_report(data: Mapping[str, Any], manifest: Mapping[str, Any] | None = None, *, dpi: int = 110,
                 model_files: tuple[str, ...] = ()) -> dict[str, bytes]:
    """The report files (name -> bytes, names of :data:`REPORT_FILES`) from artifacts.

    data: artifact name (keys of :data:`REPORT_INPUTS`) -> DataFrame / dict, or absent/None when missing.
    manifest: the run manifest (``manifest.json`` as a dict) for warnings and timings; optional.
    model_files: the model files copied next to the page (``models/<name>``), which the page links.
    """
    files = _figures(data, dpi)
    version = (manifest or {}).get("svgpipe_version") or ((data.get("index") or {}).get("provenance") or {}).get(
        "svgpipe_version", "?")
    page = H.Page("svgpipe run report",
                  f"SINDYc gust-load models chosen by AIC-hat and an LPV model of the SVG loads; svgpipe {version}. "
                  "Loads are increments from the steady state; h positive up, C_M about the elastic axis.")
    _overview(page, data, manifest, model_files)
    _selection(page, data)
    _gust_models(page, data)
    _indicial_and_differentiation(page, data)
    _gust_histories(page, data)
    _svg(page, data)
    lpv_selection_section(page, data)
    control_section(page, data)
    _run_log(page, manifest)
    files["index.html"] = page.render().encode("utf-8")
    return {name: files[name] for name in REPORT_FILES}
