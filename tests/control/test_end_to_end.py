"""End to end: `svgpipe run` with the gust-svg-control pipeline (the identification stages cached from the
session's run), the `svgpipe control` command on its controller file, and `svgpipe report` redoing its page."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from svgpipe.cli import app
from svgpipe.control import load_controller

pytestmark = pytest.mark.xdist_group("control")

CONTROL = """\
control:
  plant: truth
  gusts: [{k: 1.0, sign: 1}, {k: 1.0, sign: -1}]
  preview_study: [0.0]
"""


@pytest.fixture(scope="session")
def run(identified, tmp_path_factory):
    """A copy of the session's identified run, taken through the control, export and report stages."""
    folder = tmp_path_factory.mktemp("control_e2e")
    shutil.copytree(identified.folder / "run", folder / "run")
    (folder / "config.yaml").write_text(
        (identified.folder / "config.yaml").read_text().replace("data: data", f"data: {identified.folder / 'data'}")
        + CONTROL)
    result = CliRunner().invoke(app, ["run", str(folder / "config.yaml"), "--quiet"])
    assert result.exit_code == 0, result.output
    return folder / "run"


@pytest.mark.slow
def test_svgpipe_run_with_the_control_pipeline(run):
    manifest = json.loads((run / "manifest.json").read_text())
    assert manifest["stages"]["control"]["status"] == "done"
    assert manifest["stages"]["sindy-grid"]["status"] == "done"  # identification came from the cache
    body = json.loads((run / "artifacts" / "control" / "control.json").read_text())
    assert body["plant"] == "truth" and body["summary"]["violations"] == 0 and body["summary"]["qp_failures"] == 0
    assert body["summary"]["mpc_over_optimum_peak_reduction"]["k1+"] >= 0.9
    hist = pd.read_parquet(run / "artifacts" / "control" / "closed_loop.parquet")
    assert set(hist["controller"]) == {"open-loop", "on-off", "optimal", "mpc"}
    index = (run / "report" / "index.html").read_text()
    assert 'id="control"' in index and 'href="control.html"' in index
    assert (run / "report" / "control.html").stat().st_size > 1000
    ctrl = load_controller(run / "models" / "controller.json")
    assert ctrl.preview_steps == 430 and ctrl.dt == pytest.approx(1e-3)


@pytest.mark.slow
def test_svgpipe_control_command_and_report(run, identified, tmp_path):
    out = tmp_path / "mpc.csv"
    r = CliRunner().invoke(app, ["control", str(run), "--gust-k", "2", "--gust-sign", "+", "--preview-distance",
                                 "10", "--truth", str(identified.folder / "data" / "truth.json"), "--out", str(out)])
    assert r.exit_code == 0, r.output
    table = pd.read_csv(out)
    assert list(table.columns) == ["t", "u_g", "dCL", "dCM", "h", "theta", "theta_svg"]
    assert table["theta_svg"].max() > 0.5 and np.all(np.diff(table["theta_svg"]) <= np.radians(0.9) + 1e-12)
    flat = tmp_path / "ol.parquet"
    r = CliRunner().invoke(app, ["control", str(run), "--gust-k", "2", "--controller", "open-loop", "--out", str(flat)])
    assert r.exit_code == 0 and pd.read_parquet(flat)["theta_svg"].eq(0).all()
    assert pd.read_parquet(flat)["dCL"].abs().max() > table["dCL"].abs().max()
    for args, message in ((["--gust-k", "-1"], "--gust-k must be > 0"),
                          (["--gust-k", "1", "--controller", "pid"], "--controller pid"),
                          (["--gust-k", "1", "--gust-sign", "up"], "--gust-sign up")):
        r = CliRunner().invoke(app, ["control", str(run), *args, "--out", str(tmp_path / "x.csv")])
        assert r.exit_code == 2 and message in r.output
    r = CliRunner().invoke(app, ["control", str(tmp_path), "--gust-k", "1", "--out", str(tmp_path / "x.csv")])
    assert r.exit_code == 2 and "controller.json" in r.output
    before = (run / "report" / "control.html").read_bytes()
    (run / "report" / "control.html").unlink()
    assert CliRunner().invoke(app, ["report", str(run)]).exit_code == 0
    assert (run / "report" / "control.html").read_bytes() == before  # the same page from the artifacts
