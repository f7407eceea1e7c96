"""The pipeline's stages, one module each. Importing this package DECLARES them (in flow order) without importing
their modules: reading a config and a pipeline knows every stage's name, inputs, outputs and ``uses``, and a
stage's module (with its libraries: pandas, scipy, the solvers) is imported when the run first needs its params
or its function (:class:`svgpipe.pipeline.registry.Stage`). ``svgpipe run --until ingest`` imports the ingest
stage's module only. Each module's ``@stage`` decorator must declare what is declared here (checked as it
registers; :func:`load_all` imports them all).
"""

from __future__ import annotations

import importlib

from svgpipe.models.names import GUST_MODEL_FILES, LPV_MODEL_FILES
from svgpipe.pipeline.registry import REGISTRY, declare
from svgpipe.report.files import CONTROL_FILES, MODEL_COPIES, REPORT_FILES, REPORT_INPUTS

_GUST_MODELS = {"min_aic": "sindy-grid/models:gust_min_aic.json", "overfit": "sindy-grid/models:gust_overfit.json"}

declare(name="ingest", module="svgpipe.stages.ingest", inputs={"data": "source:data"},
        outputs=("timeseries.parquet", "cases.parquet", "ingest.json"), uses=("reference", "structure"))
declare(name="steady", module="svgpipe.stages.steady",
        inputs={"timeseries": "ingest/timeseries.parquet", "cases": "ingest/cases.parquet"},
        outputs=("deltas.parquet", "steady.json"))
declare(name="differentiate", module="svgpipe.stages.differentiate",
        inputs={"deltas": "steady/deltas.parquet", "cases": "ingest/cases.parquet"},
        outputs=("derivatives.parquet", "differentiate.json"), uses=("reference", "structure", "seed"))
declare(name="library", module="svgpipe.stages.library",
        inputs={"derivatives": "differentiate/derivatives.parquet", "cases": "ingest/cases.parquet",
                "differentiation": "differentiate/differentiate.json"},
        outputs=("features.parquet", "library.json"), uses=("reference",))
declare(name="sindy-grid", module="svgpipe.stages.sindy_grid",
        inputs={"features": "library/features.parquet", "library": "library/library.json",
                "derivatives": "differentiate/derivatives.parquet", "cases": "ingest/cases.parquet"},
        outputs=("grid.parquet", "scores.parquet", "predictions.parquet", "selection.json",
                 "models:gust_min_aic.json", "models:gust_overfit.json"),
        uses=("reference", "structure", "seed", "provenance"))
declare(name="residuals", module="svgpipe.stages.residuals",
        inputs={"derivatives": "differentiate/derivatives.parquet", "cases": "ingest/cases.parquet", **_GUST_MODELS},
        outputs=("residuals.parquet",), uses=("reference",))
declare(name="lti", module="svgpipe.stages.lti", inputs={"residuals": "residuals/residuals.parquet"},
        outputs=("lti.json", "predictions.parquet"))
declare(name="lpv", module="svgpipe.stages.lpv",
        inputs={"residuals": "residuals/residuals.parquet", "derivatives": "differentiate/derivatives.parquet",
                "lti": "lti/lti.json", **_GUST_MODELS},
        outputs=("sweep.parquet", "selection.parquet", "predictions.parquet", "frozen.parquet",
                 "frozen_signals.parquet", "lpv.json", "models:svg_lpv_min_aic.json", "models:svg_lpv_overfit.json"),
        uses=("reference", "structure", "provenance"))
declare(name="control", module="svgpipe.stages.control",
        inputs={"data": "source:data", "cases": "ingest/cases.parquet", "min_aic": _GUST_MODELS["min_aic"],
                "lpv": "lpv/models:svg_lpv_min_aic.json"},
        outputs=("closed_loop.parquet", "control.json", "models:controller.json"))
declare(name="export", module="svgpipe.stages.export",
        inputs={**_GUST_MODELS, "lpv_min_aic": "lpv/models:svg_lpv_min_aic.json?",
                "lpv_overfit": "lpv/models:svg_lpv_overfit.json?", "steady": "steady/steady.json?"},
        outputs=("models:index.json",
                 *(f"models:{n}.{ext}" for n in GUST_MODEL_FILES.values() for ext in ("txt", "tex")),
                 *(f"models:{n}.{ext}?" for n in LPV_MODEL_FILES.values() for ext in ("txt", "tex")),
                 "models:rom_min_aic.mat?", "models:rom_min_aic.fmu?"),
        uses=("provenance",))
declare(name="report", module="svgpipe.stages.report", inputs=dict(REPORT_INPUTS),
        outputs=(*(f"report:{name}" for name in REPORT_FILES),
                 *(f"report:models/{name}?" for name in MODEL_COPIES.values()),
                 *(f"report:{name}?" for name in CONTROL_FILES)),
        uses=("manifest",), warm=("svgpipe.report.build",))  # matplotlib, for the figures

BUILTIN: tuple[str, ...] = tuple(n for n, s in REGISTRY.items() if s.module.startswith(f"{__name__}."))
"""The built-in stages' names, in flow order."""


def load_all() -> None:
    """Import every built-in stage's module (``svgpipe stages``, tests): each checks its declaration."""
    for name in BUILTIN:
        importlib.import_module(REGISTRY[name].module)
