"""The ``report`` stage's glue against its docstring, typed in: the section's default and limits, what it hands the
report builders (the manifest, the dpi, the model files present, the run's map with its label), the copies of the
model files byte for byte under ``report:models/``, and the warning without a manifest word for word (issue 33).
The builders are replaced here by recorders: what they draw is tests/report's."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

import svgpipe.report.build as build
import svgpipe.report.control_plots as control_plots
from svgpipe.pipeline.testing import FakeContext
from svgpipe.report.files import MODEL_COPIES
from svgpipe.stages.report import ReportParams, report_stage


def test_the_stage_as_registered():
    from svgpipe.pipeline.registry import REGISTRY

    st = REGISTRY["report"]
    assert st.implementation is report_stage and st.params_model is ReportParams


def test_the_section_s_default_and_limits():
    assert ReportParams().dpi == 110
    assert ReportParams(dpi=50).dpi == 50 and ReportParams(dpi=300).dpi == 300
    for bad in (49, 301):
        with pytest.raises(ValidationError):
            ReportParams(dpi=bad)


@pytest.fixture
def recorded(monkeypatch: pytest.MonkeyPatch) -> dict:
    seen: dict = {}

    def fake_build(inputs, manifest, *, dpi, model_files, map):  # noqa: A002, ANN001, ANN202
        seen.update(inputs=inputs, manifest=manifest, dpi=dpi, model_files=model_files,
                    mapped=map(lambda x: x + 1, [1, 2]))
        return {"index.html": b"<html>", "fig.png": b"png"}

    def fake_control(inputs, dpi):  # noqa: ANN001, ANN202
        seen["control_dpi"] = dpi
        return {"control.html": b"<ctl>"}

    monkeypatch.setattr(build, "build_report", fake_build)
    monkeypatch.setattr(control_plots, "control_report", fake_control)
    return seen


def test_the_builders_get_the_manifest_the_dpi_the_models_present_and_the_run_s_map(recorded):
    keys = list(MODEL_COPIES)
    assert len(keys) >= 2
    models = {keys[0]: b'{"a": 1}', keys[1]: None}
    inputs = {"cases": "table", **models}
    ctx = FakeContext({"manifest": {"stages": {}}})
    out = report_stage(inputs, ReportParams(dpi=75), ctx)
    assert recorded["inputs"] is inputs and recorded["manifest"] == {"stages": {}}
    assert recorded["dpi"] == 75 and recorded["control_dpi"] == 75
    assert recorded["model_files"] == (MODEL_COPIES[keys[0]],)
    assert recorded["mapped"] == [2, 3] and ctx.mapped == ["report figures"]
    assert out == {"report:index.html": b"<html>", "report:fig.png": b"png", "report:control.html": b"<ctl>",
                   f"report:models/{MODEL_COPIES[keys[0]]}": b'{"a": 1}'}
    assert ctx.warnings == []


def test_without_a_manifest_one_warning_word_for_word(recorded):
    ctx = FakeContext({})
    report_stage({}, ReportParams(), ctx)
    assert recorded["manifest"] is None and recorded["model_files"] == () and recorded["dpi"] == 110
    assert ctx.warnings == ["no run manifest: the report shows no warnings or stage timings"]
