"""Stage ``report``: ``report/index.html`` and its figures from the run's artifacts (see :mod:`svgpipe.report`).

The same code renders the report from a finished run directory (``svgpipe report RUN_DIR`` ->
:func:`svgpipe.report.build.render_run`); warnings and stage timings come from the run manifest
(``ctx.globals["manifest"]``, optional).
"""

from __future__ import annotations

from typing import Any

from pydantic import Field

from svgpipe.pipeline.registry import Params, StageContext, stage
from svgpipe.report.files import REPORT_FILES, REPORT_INPUTS


class ReportParams(Params):
    """Config section ``report``."""

    dpi: int = Field(110, ge=50, le=300)
    """resolution of the PNG figures (``svgpipe report`` uses the default 110)"""


@stage(
    name="report",
    inputs=dict(REPORT_INPUTS),
    outputs=tuple(f"report:{name}" for name in REPORT_FILES),
    params=ReportParams,
    uses=("manifest",),
)
def report_stage(inputs: dict[str, Any], params: ReportParams, ctx: StageContext) -> dict[str, Any]:
    """The HTML report (Fig. 5-11 analogues, equations, errors, warnings, timings) from the artifacts."""
    manifest = ctx.globals.get("manifest")
    if manifest is None:
        ctx.warn("no run manifest: the report shows no warnings or stage timings")
    from svgpipe.report.build import build_report  # lazy: matplotlib costs CLI start-up on every run

    files = build_report(inputs, manifest, dpi=params.dpi)
    return {f"report:{name}": content for name, content in files.items()}
