"""Stage ``report``: the stage and ``svgpipe report RUN_DIR`` (render_run) write the same files."""

from __future__ import annotations

from report_fakes import fake_artifacts  # tests/support (on sys.path via tests/conftest.py)

from svgpipe.pipeline.registry import REGISTRY
from svgpipe.pipeline.testing import FakeContext
from svgpipe.report.build import REPORT_FILES, REPORT_INPUTS
from svgpipe.stages.report import ReportParams, report_stage


def test_stage_declaration() -> None:
    spec = REGISTRY["report"]
    assert spec.outputs == tuple(f"report:{n}" for n in REPORT_FILES)
    assert spec.inputs == REPORT_INPUTS and spec.uses == ("manifest",)
    # byte identity of the stage's files with `svgpipe report RUN_DIR`: tests/report/test_build.py


def test_stage_without_manifest_warns() -> None:
    art = fake_artifacts()
    inputs = {k: art[k] for k in ("cases", "min_aic", "overfit")}
    ctx = FakeContext({})
    out = report_stage(inputs, ReportParams(dpi=60), ctx)
    assert ctx.warnings and "manifest" in ctx.warnings[0]
    page = out["report:index.html"].decode()
    assert "No run manifest available" in page and "No SVG cases in this run." in page
    assert "No gust predictions in this run." in page and "dC_L&#x27; = -0.102 h&#x27;&#x27;/b" in page
    assert all(len(out[f"report:{n}"]) > 0 for n in REPORT_FILES)
