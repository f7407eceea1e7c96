"""End to end on a synthetic dataset (paper Eq. 14 truth, Fluent warts): the real pipeline's artifacts.

- ``load_model`` on the exported min-AIC model simulates a gust exactly as the pipeline did
  (``predictions.parquet`` of sindy-grid, the ROM from zero initial condition).
- The full run writes ``report/index.html`` and every figure, referencing only files in the run directory,
  and ``svgpipe report RUN_DIR`` (render_run) reproduces them byte for byte.
"""

from __future__ import annotations

import textwrap
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from svgpipe.config import load_config
from svgpipe.models.loaded import load_model
from svgpipe.pipeline.progress import Reporter
from svgpipe.pipeline.runner import Runner
from svgpipe.report.build import REPORT_FILES, render_run
from svgpipe.synth.generate import synthesize

PIPELINE = """\
description: end-to-end test of export + report
plugins: [svgpipe.stages, svgpipe.stages.export, svgpipe.stages.report]
stages: [ingest, steady, differentiate, library, sindy-grid, residuals, lti, lpv, export, report]
"""

CONFIG = """\
pipeline: e2e
data: data
output: run
seed: 0
ingest:
  columns: {CL: cl, CM: cm, h: heave, theta: pitch, theta_svg: svg-angle}
  units: {h: m, theta: rad, theta_svg: deg}
steady:
  source: steady-case
sindy-grid:
  threshold: {logspace: [-4, 1, 6]}
  alpha: {logspace: [-8, 0, 5]}
  normalize_columns: [false]
  per_equation: false
lpv:
  states: 2
  sweep: [2]
  holdout: [svg_step45]
report:
  dpi: 60
"""


@pytest.fixture(scope="module")
def project(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("e2e")
    (root / "pipelines").mkdir()
    (root / "pipelines" / "e2e.yaml").write_text(PIPELINE)
    (root / "e2e.yaml").write_text(textwrap.dedent(CONFIG))
    synthesize("paper-eq14", root / "data", warts=True, noise=1e-4, seed=0, design="full")
    return root


@pytest.mark.slow
def test_exported_model_simulates_like_the_pipeline(project: Path) -> None:
    cfg = load_config(project / "e2e.yaml")
    Runner(cfg, Reporter(quiet=True)).run(until="sindy-grid")
    run = cfg.output_dir
    model = load_model(run / "models" / "gust_min_aic.json")
    cases = pd.read_parquet(run / "artifacts" / "ingest" / "cases.parquet").set_index("case_id")
    pred = pd.read_parquet(run / "artifacts" / "sindy-grid" / "predictions.parquet")
    checked = 0
    for cid in ("gust_k0p4_pos", "gust_k2_neg"):
        c = cases.loc[cid]
        rows = pred[(pred["case_id"] == cid) & (pred["model"] == "min_aic")].sort_values("t")
        t = rows["t"].to_numpy()
        sim = model.simulate(k=float(c["k"]), sign=int(c["sign"]), amplitude=abs(float(c["gust_amplitude"])),
                             gust_t0=float(c["gust_t0"]) - t[0], dt=float(c["dt"]), duration=t[-1] - t[0])
        assert len(sim) == len(rows)
        for sig in ("dCL", "dCM"):
            expected = rows[sig].to_numpy()
            np.testing.assert_allclose(sim[sig].to_numpy(), expected, rtol=0, atol=1e-6 * np.abs(expected).max())
        checked += 1
    assert checked == 2


class _Refs(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.refs: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.refs += [v for k, v in attrs if k in ("src", "href") and v and not v.startswith("#")]


@pytest.mark.slow
def test_full_run_writes_the_report(project: Path) -> None:
    cfg = load_config(project / "e2e.yaml")
    Runner(cfg, Reporter(quiet=True)).run()
    run = cfg.output_dir
    report = run / "report"
    before = {name: (report / name).read_bytes() for name in REPORT_FILES}
    assert all(len(b) > 0 for b in before.values())
    parser = _Refs()
    parser.feed(before["index.html"].decode())
    for ref in parser.refs:
        target = (report / ref).resolve()
        assert target.is_relative_to(run.resolve()) and target.is_file(), ref
    for name in ("index.json", "gust_min_aic.txt", "gust_min_aic.tex", "svg_lpv_min_aic.tex"):
        assert (run / "models" / name).stat().st_size > 0
    render_run(run, dpi=60)
    for name in REPORT_FILES:
        assert (report / name).read_bytes() == before[name], name
