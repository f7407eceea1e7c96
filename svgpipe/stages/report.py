"""Stage ``report``: ``report/index.html``, its figures and copies of the model files it links, from the run's
artifacts (see :mod:`svgpipe.report`), so that ``report/`` can be mailed or published on its own.

``svgpipe report RUN_DIR`` reruns this stage through the runner (its outputs stay in the manifest); warnings
and stage timings come from the run manifest (``ctx.globals["manifest"]``, optional).
"""

from __future__ import annotations

from typing import Any

from pydantic import Field

from svgpipe.pipeline.registry import Params, StageContext, stage
from svgpipe.report.files import CONTROL_FILES, MODEL_COPIES, REPORT_FILES, REPORT_INPUTS


class ReportParams(Params):
    """Config section ``report``."""

    dpi: int = Field(110, ge=50, le=300)
    """resolution of the PNG figures (``svgpipe report`` uses the default 110)"""


@stage(
    name="report",
    inputs=dict(REPORT_INPUTS),
    outputs=(*(f"report:{name}" for name in REPORT_FILES),
             *(f"report:models/{name}?" for name in MODEL_COPIES.values()),  # copies of what the run has
             *(f"report:{name}?" for name in CONTROL_FILES)),  # the closed-loop page, in runs with control
    params=ReportParams,
    uses=("manifest",),
)
def report_stage(inputs: dict[str, Any], params: ReportParams, ctx: StageContext) -> dict[str, Any]:
    """The HTML report (Fig. 5-11 analogues, equations, errors, warnings, timings) from the artifacts."""
    manifest = ctx.globals.get("manifest")
    if manifest is None:
        ctx.warn("no run manifest: the report shows no warnings or stage timings")
    from svgpipe.report.build import build_report  # lazy: matplotlib costs CLI start-up on every run
    from svgpipe.report.control_plots import control_report

    copies = {name: inputs[key] for key, name in MODEL_COPIES.items() if inputs.get(key) is not None}
    files = build_report(inputs, manifest, dpi=params.dpi, model_files=tuple(copies),
                         map=lambda f, items: ctx.map(f, items, label="report figures"))
    files |= control_report(inputs, params.dpi)
    return {**{f"report:{name}": content for name, content in files.items()},
            **{f"report:models/{name}": content for name, content in copies.items()}}
