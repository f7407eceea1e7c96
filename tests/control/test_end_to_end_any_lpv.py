"""End to end (issue 27): ``svgpipe synth`` an LPV truth, then ``svgpipe run`` with ``pipeline: gust-svg-control``
and the DEFAULT LPV selection: the control stage designs its MPC on the LPV model the data selected (before issue
27 it ended with ``ValueError: p has shape (n,), expected (n, 2)``, exit 1) and, on the truth as plant, meets issue
15's figures (>= 90 % of the offline optimum's peak dC_L cut, post-gust RMS of h and dC_L no more than open
loop's); ``svgpipe control`` runs the same controller file. Truths: issue 14's (b) -- p = theta_SVG, u =
z_K(theta_SVG), 3 states -- and (c) -- p = (z_K(theta_SVG), h), 2 states, coupled with the free wing -- on the reduced
design; issue 27's (d) -- p = u = theta_SVG, 3 states, an oscillatory pair and a fast pole -- and (e) -- p =
(z_K(theta_SVG), |theta_SVG'|), u = z_K(theta_SVG), 2 states, the rate in D -- on ``lpv_design("reduced")`` (four
training SVG schedules, three held out), noise-free. A small STLSQ grid keeps each short (~25 s CPU for (b)).
"""

from __future__ import annotations

import json
import textwrap

import pandas as pd
import pytest
from typer.testing import CliRunner

from svgpipe.cli import app
from svgpipe.control import load_controller
from svgpipe.models.gust_file import gust_model_to_dict
from svgpipe.physics.lpv import lpv_to_dict
from svgpipe.synth.generate import synthesize
from svgpipe.synth.paper_models import paper_eq14_model
from svgpipe.synth.svg_truth import (
    angle_scheduled_svg_truth,
    heave_coupled_svg_truth,
    lpv_design,
    lpv_holdout_ids,
    oscillatory_angle_svg_truth,
    rate_scheduled_svg_truth,
)

CONFIG = """\
pipeline: gust-svg-control
data: {data}
output: {output}
ingest:
  columns: {{CL: cl, CM: cm, h: heave, theta: pitch, theta_svg: svg-angle}}
  units: {{h: m, theta: rad, theta_svg: deg}}
steady: {{source: steady-case}}
sindy-grid:
  folds: 1
  eval_fraction: 0.4
  threshold: {{logspace: [-3, 1, 5]}}
  alpha: {{values: [1.0e-6]}}
lti: {{max_order: 2}}
control:
  plant: truth
  gusts: [{{k: 0.4, sign: 1}}, {{k: 1.0, sign: 1}}]
  preview_study: []
  controllers: [open-loop, optimal, mpc]
"""
TRUTHS = {
    "b": (angle_scheduled_svg_truth, "reduced", ["theta_svg"], ""),
    "c": (heave_coupled_svg_truth, "reduced", ["z_K(theta_svg)", "h"], ""),
    "d": (oscillatory_angle_svg_truth, None, ["theta_svg"], "lpv: {holdout: [" + ", ".join(lpv_holdout_ids()) + "]}\n"),
    "e": (rate_scheduled_svg_truth, None, ["z_K(theta_svg)", "|theta_svg'|"],
          "lpv: {holdout: [" + ", ".join(lpv_holdout_ids()) + "]}\n"),
}
"""truth, design (None: ``lpv_design("reduced")``), the scheduling signals the selection must find, extra config."""


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(TRUTHS))
def test_control_stage_designs_on_the_selected_lpv_and_meets_the_figures(tmp_path, name):
    factory, design, signals, extra = TRUTHS[name]
    svg = factory()
    lpv = {**lpv_to_dict(svg.model), "scheduling": {"p": list(svg.scheduling), "u": svg.input}}
    (tmp_path / "truth_in.json").write_text(json.dumps({"gust_model": gust_model_to_dict(paper_eq14_model()),
                                                        "lpv": lpv}))
    synthesize(tmp_path / "truth_in.json", tmp_path / "data", design=design or lpv_design("reduced"), dt=1e-3)
    (tmp_path / "config.yaml").write_text(textwrap.dedent(CONFIG.format(data=tmp_path / "data",
                                                                        output=tmp_path / "run")) + extra)
    result = CliRunner().invoke(app, ["run", str(tmp_path / "config.yaml"), "--quiet"])
    assert result.exit_code == 0, result.output
    run = tmp_path / "run"
    selected = json.loads((run / "models" / "svg_lpv_min_aic.json").read_text())["scheduling"]
    assert [s["name"] for s in selected["signals"]] == signals  # not the paper's form
    body = json.loads((run / "artifacts" / "control" / "control.json").read_text())
    summary = body["summary"]
    assert summary["violations"] == 0 and summary["qp_failures"] == 0
    assert set(summary["mpc_over_optimum_peak_reduction"]) == {"k0.4+", "k1+"}
    assert summary["mpc_over_optimum_min"] >= 0.9
    for r in body["runs"]:
        if r["controller"] == "mpc":
            assert r["rms_h_post_ratio"] <= 1.0 and r["rms_dCL_post_ratio"] <= 1.0, r["gust"]
    ctrl = load_controller(run / "models" / "controller.json")
    assert ctrl.svg_model.svg.signals == tuple(signals)
    out = tmp_path / "mpc.csv"
    r = CliRunner().invoke(app, ["control", str(run), "--gust-k", "2", "--truth", str(tmp_path / "data" / "truth.json"),
                                 "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert pd.read_csv(out)["theta_svg"].max() > 0.5
