"""Assemble the run report from the artifacts the runner hands to the ``report`` stage: the figures (PNG)
and ``index.html``, a fixed set of files (:data:`~svgpipe.report.files.REPORT_FILES`). A missing artifact (e.g.
no SVG cases in a gust-only run) gives a placeholder figure and a note on the page, never an error.

The page is self-contained: inline CSS, no scripts, images referenced by file name next to the page, links
only to files inside ``report/`` (the stage copies the model files it links into ``report/models/``), so the
folder can be mailed or published on its own. The report stage's own manifest entry (its timing) is left out
of the page, so rerendering the same artifacts gives byte-identical files.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from functools import partial
from typing import Any

from svgpipe.report import html as H
from svgpipe.report import plots
from svgpipe.report.control_plots import control_section
from svgpipe.report.files import REPORT_FILES
from svgpipe.report.lpv_selection_plots import lpv_selection_jobs, lpv_selection_section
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
from svgpipe.report.uncertainty_plots import uncertainty_jobs, uncertainty_section

MapFn = Callable[[Callable[[Any], Any], list[Any]], list[Any]]

FigureJob = tuple[str, Callable[..., Any], tuple[Any, ...], bool]
"""(file name, a module-level function building the Figure, its arguments, crop to the content)."""


def _figure_jobs(data: Mapping[str, Any]) -> list[FigureJob]:
    """Every figure of the page as a job that a worker process can run (each gets only the artifacts it draws)."""
    eq_rows = []
    for key, title in (("min_aic", "min-AIC model (cf. paper Eq. 14)"), ("overfit", "overfit model (cf. Eq. 16)")):
        if data.get(key):
            eq_rows.append((title, gust_equation_set(data[key], key).mathtext_rows))
    pred, cases, lpv_pred = data.get("predictions"), data.get("cases"), data.get("lpv_predictions")
    return [
        ("fig5_delta_aic.png", plots.fig_delta_aic, (data.get("scores"),), False),
        ("eq_gust_models.png", plots.fig_equations, (eq_rows,), True) if eq_rows else
        ("eq_gust_models.png", plots.placeholder, ("no gust models in this run",), False),
        ("fig6_loads.png", plots.fig_gust_histories, (pred, cases), False),
        ("fig7_load_rates.png", partial(plots.fig_gust_histories, derivatives=True), (pred, cases), False),
        ("fig9_lti_fit.png", plots.fig_lti_fit, (data.get("lti_predictions"),), False),
        ("fig10_lpv_min_aic.png", plots.fig_lpv, (lpv_pred, "min_aic"), False),
        ("fig11_lpv_overfit.png", plots.fig_lpv, (lpv_pred, "overfit"), False),
        ("fig_frozen_pole_zero.png", plots.fig_pole_zero, (data.get("lpv_frozen"),), False),
        ("fig_indicial.png", _indicial, (data.get("min_aic"),), False),
        *lpv_selection_jobs(data),
        *uncertainty_jobs(data),
    ]


def render_figure(job: tuple[FigureJob, int]) -> bytes:
    """One figure job's PNG at ``dpi`` (the work item of the executor's map)."""
    (_, build, args, tight), dpi = job
    with style():
        return png_bytes(build(*args), dpi, tight=tight)


#: the figures that take longest to render (many panels, long histories), first; the others follow in page order
HEAVY_FIRST: tuple[str, ...] = ("fig7_load_rates.png", "fig6_loads.png", "fig9_lti_fit.png", "fig5_delta_aic.png",
                                "fig11_lpv_overfit.png", "fig10_lpv_min_aic.png")


def _figures(data: Mapping[str, Any], dpi: int, map: MapFn | None = None) -> dict[str, bytes]:
    """The page's figures, rendered through ``map`` (the run's executor: in parallel with ``processes:N``). The
    longest jobs are handed out first (:data:`HEAVY_FIRST`), so that no worker is left with a long figure at the
    end while the other idles; the result is in page order."""
    jobs = _figure_jobs(data)
    rank = {name: i for i, name in enumerate(HEAVY_FIRST)}
    order = sorted(range(len(jobs)), key=lambda i: (rank.get(jobs[i][0], len(rank)), i))
    rendered = (map or _serial)(render_figure, [(jobs[i], dpi) for i in order])
    by_name = {jobs[i][0]: png for i, png in zip(order, rendered, strict=True)}
    return {job[0]: by_name[job[0]] for job in jobs}


def _serial(func: Callable[[Any], Any], items: list[Any]) -> list[Any]:
    return [func(item) for item in items]


def _indicial(model: Mapping[str, Any] | None) -> Any:
    """The min-AIC model's Wagner and Kuessner functions (fitted or the classical ones) against the exact ones."""
    if not model:
        return plots.placeholder("no gust model in this run")
    from svgpipe.models.gust_file import gust_model_from_dict
    from svgpipe.report.indicial_plots import indicial_figure

    gm = gust_model_from_dict(model)
    return indicial_figure({"wagner": gm.wagner, "kuessner": gm.kuessner}, label="min-AIC model")


def build_report(data: Mapping[str, Any], manifest: Mapping[str, Any] | None = None, *, dpi: int = 110,
                 model_files: tuple[str, ...] = (), map: MapFn | None = None) -> dict[str, bytes]:
    """The report files (name -> bytes, names of :data:`REPORT_FILES`) from artifacts.

    data: artifact name (keys of :data:`REPORT_INPUTS`) -> DataFrame / dict, or absent/None when missing.
    manifest: the run manifest (``manifest.json`` as a dict) for warnings and timings; optional.
    model_files: the model files copied next to the page (``models/<name>``), which the page links.
    map: ``map(func, items) -> list`` that renders the figures (the stage passes its executor's; default serial).
    """
    files = _figures(data, dpi, map)
    version = (manifest or {}).get("svgpipe_version") or ((data.get("index") or {}).get("provenance") or {}).get(
        "svgpipe_version", "?")
    page = H.Page("svgpipe run report",
                  f"SINDYc gust-load models chosen by AIC-hat and an LPV model of the SVG loads; svgpipe {version}. "
                  "Loads are increments from the steady state; h positive up, C_M about the elastic axis.")
    _overview(page, data, manifest, model_files)
    _selection(page, data)
    _gust_models(page, data)
    uncertainty_section(page, data)
    _indicial_and_differentiation(page, data)
    _gust_histories(page, data)
    _svg(page, data)
    lpv_selection_section(page, data)
    control_section(page, data)
    _run_log(page, manifest)
    files["index.html"] = page.render().encode("utf-8")
    return {name: files[name] for name in REPORT_FILES}
