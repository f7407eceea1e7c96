"""Stage ``export`` with LPV models of other and several scheduling signals (what ``lpv`` with ``scheduling: auto``
writes): the equations name every signal with its unit, every matrix block is written, a bad file is refused."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from report_fakes import fake_artifacts  # tests/support (on sys.path via tests/conftest.py)

from svgpipe.errors import InputError
from svgpipe.models.lpv_file import LpvModelFile, Scheduling, lpv_model_to_dict
from svgpipe.pipeline.testing import FakeContext
from svgpipe.stages.export import ExportParams, export_stage
from svgpipe.synth.svg_truth import angle_scheduled_svg_truth, heave_coupled_svg_truth

HEAVE = (("z_K(theta_svg)", "rad"), ("h", "m"))


def _inputs() -> dict:
    art = fake_artifacts()
    heave = heave_coupled_svg_truth().model
    angle = angle_scheduled_svg_truth().model
    return {"min_aic": art["min_aic"], "overfit": art["overfit"],
            "lpv_min_aic": json.loads(json.dumps(lpv_model_to_dict(LpvModelFile(
                heave, scheduling=Scheduling(signals=HEAVE, input=("z_K(theta_svg)", "rad")),
                gust_model="gust_min_aic.json")))),
            "lpv_overfit": json.loads(json.dumps(lpv_model_to_dict(LpvModelFile(
                angle, scheduling=Scheduling(signals=(("theta_svg", "rad"),), input=("z_K(theta_svg)", "rad")),
                gust_model="gust_overfit.json"))))}


def test_equations_name_every_scheduling_signal() -> None:
    """svg_lpv_min_aic (z_K and h): the structure names both, A2 (the heave block) is written out and parses back
    to the model's; svg_lpv_overfit (p = theta_SVG, u = z_K): theta_SVG A1, not the paper's p A_LPV; index.json
    lists the signals."""
    inputs = _inputs()
    out = export_stage(inputs, ExportParams(digits=6), FakeContext({"provenance": {}}))
    txt = out["models:svg_lpv_min_aic.txt"]
    assert "x' = (A0 + z_K(theta_SVG) A1 + h A2) x" in txt and "p2 = h [m]" in txt
    block = re.search(r"^A2 =\n((?:\s+\[.*\]\n)+)", txt, flags=re.M).group(1)
    parsed = [[float(v) for v in ln.strip().strip("[]").split(",")] for ln in block.strip().splitlines()]
    np.testing.assert_allclose(parsed, heave_coupled_svg_truth().model.Ap[1], rtol=1e-5, atol=1e-12)
    assert r"h\,\mathbf{A}_2" in out["models:svg_lpv_min_aic.tex"]
    other = out["models:svg_lpv_overfit.txt"]
    assert "x' = (A0 + theta_SVG A1) x + (B0 + theta_SVG B1) u ;  u = z_K(theta_SVG)" in other
    assert "A_LPV" not in other
    entries = {e["name"]: e for e in out["models:index.json"]["models"]}
    assert [s["name"] for s in entries["svg_lpv_min_aic"]["scheduling"]["signals"]] == ["z_K(theta_svg)", "h"]


def test_a_model_with_unnamed_signals_is_refused() -> None:
    """Two scheduling signals and no names: an InputError naming the file and the key, not a silent first-signal
    export."""
    inputs = _inputs()
    del inputs["lpv_min_aic"]["scheduling"]["signals"]
    with pytest.raises(InputError, match="scheduling.signals") as err:
        export_stage(inputs, ExportParams(), FakeContext({"provenance": {}}))
    assert "svg_lpv_min_aic.json" in str(err.value)
