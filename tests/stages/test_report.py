"""Stage ``report``: the stage and ``svgpipe report RUN_DIR`` (render_run) write the same files."""

from __future__ import annotations

from pathlib import Path

from report.fakes import fake_artifacts, write_fake_run

from svgpipe.pipeline.registry import REGISTRY
from svgpipe.pipeline.testing import FakeContext
from svgpipe.report.build import REPORT_FILES, REPORT_INPUTS, render_run
from svgpipe.stages.report import ReportParams, report_stage


def test_stage_output_equals_render_run(tmp_path: Path) -> None:
    spec = REGISTRY["report"]
    assert spec.outputs == tuple(f"report:{n}" for n in REPORT_FILES)
    assert spec.inputs == REPORT_INPUTS and spec.uses == ("manifest",)
    art = write_fake_run(tmp_path)
    inputs = {k: art[k] for k in REPORT_INPUTS if k in art}
    ctx = FakeContext({"manifest": art["manifest"]})
    out = report_stage(inputs, ReportParams(dpi=60), ctx)
    assert set(out) == set(spec.outputs)
    assert ctx.warnings == []
    render_run(tmp_path, dpi=60)
    for name in REPORT_FILES:
        assert (tmp_path / "report" / name).read_bytes() == out[f"report:{name}"], name


def test_stage_without_manifest_warns() -> None:
    art = fake_artifacts()
    inputs = {k: art[k] for k in ("cases", "scores", "predictions", "min_aic", "overfit")}
    ctx = FakeContext({})
    out = report_stage(inputs, ReportParams(dpi=60), ctx)
    assert ctx.warnings and "manifest" in ctx.warnings[0]
    page = out["report:index.html"].decode()
    assert "No run manifest available" in page and "No SVG cases in this run." in page
    assert all(len(out[f"report:{n}"]) > 0 for n in REPORT_FILES)
