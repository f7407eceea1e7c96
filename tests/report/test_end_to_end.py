"""End to end on a synthetic dataset (paper Eq. 14 truth, Fluent warts): the real pipeline's artifacts.

- ``load_model`` on the exported min-AIC model simulates a gust exactly as the pipeline did
  (``predictions.parquet`` of sindy-grid, the ROM from zero initial condition).
- The full run writes ``report/index.html`` and every figure, referencing only files inside ``report/`` (the
  model files are copied into ``report/models/``), and ``svgpipe report RUN_DIR`` (the report stage rerun
  through the runner) reproduces them byte for byte, recorded in the manifest. The page shows what the run
  produced: the exported models' equations, the selected grid point of the Delta-AIC heatmap (the minimum of
  the scores, marked by the red square at the model's hyperparameters), one decodable figure per image.
"""

from __future__ import annotations

import io
import json
import re
import struct
import textwrap
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from printed_equations import assert_shows, printed_models  # tests/support

from svgpipe.commands.report import rerender_report
from svgpipe.config import load_config
from svgpipe.models.equations import format_number
from svgpipe.models.loaded import load_model
from svgpipe.pipeline.progress import Reporter
from svgpipe.pipeline.runner import Runner
from svgpipe.report import plots
from svgpipe.report.files import REPORT_FILES
from svgpipe.report.style import style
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


def _assert_real_picture(data: bytes, name: str, dpi: int = 60) -> None:
    """A PNG that decodes to a figure: not a placeholder (1.2 in high, one line of text) nor blank."""
    import matplotlib.image

    assert data[:8] == b"\x89PNG\r\n\x1a\n", name
    w, h = struct.unpack(">II", data[16:24])
    img = matplotlib.image.imread(io.BytesIO(data), format="png")
    assert img.shape[:2] == (h, w), name
    rgb = img[..., :3].reshape(-1, 3)
    n_colours = len(np.unique(np.round(rgb * 255).astype(int), axis=0))
    ink = np.mean(np.any(rgb < 0.9, axis=1))
    assert w >= 300 and h > 2 * 1.2 * dpi and n_colours >= 200 and 0.02 < ink < 0.9, (name, h, n_colours, ink)


@pytest.fixture(scope="session")  # session: survives the worker switching modules in between
def project(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("e2e")
    (root / "pipelines").mkdir()
    (root / "pipelines" / "e2e.yaml").write_text(PIPELINE)
    (root / "e2e.yaml").write_text(textwrap.dedent(CONFIG))
    synthesize("paper-eq14", root / "data", warts=True, noise=1e-4, seed=0, design="full")
    return root


@pytest.mark.slow
@pytest.mark.xdist_group("report-e2e")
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
            # the file's model integrates the known 1-cos gust exactly, the pipeline the measured gust linear
            # between its samples (measured data stay as they are): second order in dt, <= 2e-4 of the peak at k = 2
            np.testing.assert_allclose(sim[sig].to_numpy(), expected, rtol=0, atol=3e-4 * np.abs(expected).max())
        checked += 1
    assert checked == 2


class _Refs(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.refs: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.refs += [v for k, v in attrs if k in ("src", "href") and v and not v.startswith("#")]


@pytest.fixture(scope="session")
def full_run(project: Path) -> Path:
    """The whole e2e pipeline, run once for the module's tests."""
    cfg = load_config(project / "e2e.yaml")
    Runner(cfg, Reporter(quiet=True)).run()
    return cfg.output_dir


@pytest.mark.slow
@pytest.mark.xdist_group("report-e2e")
def test_full_run_writes_the_report(full_run: Path) -> None:
    run = full_run
    report = run / "report"
    before = {name: (report / name).read_bytes() for name in REPORT_FILES}
    assert all(len(b) > 0 for b in before.values())
    parser = _Refs()
    parser.feed(before["index.html"].decode())
    for ref in parser.refs:
        if ref.startswith("#"):
            continue
        target = (report / ref).resolve()
        assert target.is_relative_to(report.resolve()) and target.is_file(), ref  # report/ stands on its own
    for name in ("index.json", "gust_min_aic.txt", "gust_min_aic.tex", "svg_lpv_min_aic.tex"):
        assert (run / "models" / name).stat().st_size > 0
    page = before["index.html"].decode()
    # one figure per image, each a real picture
    pngs = sorted(n for n in REPORT_FILES if n.endswith(".png"))
    assert len(pngs) == 12 and sorted(re.findall(r'<img src="([^"]+)"', page)) == pngs
    for name in pngs:
        _assert_real_picture(before[name], name)
    # the equations on the page and in the exported .txt are the model files' (min-AIC first, then overfit)
    models = {k: json.loads((run / "models" / f"gust_{k}.json").read_text()) for k in ("min_aic", "overfit")}
    shown = printed_models(page)
    assert len(shown) == 2
    assert_shows(shown[0], models["min_aic"])
    assert_shows(shown[1], models["overfit"])
    assert printed_models((run / "models" / "gust_min_aic.txt").read_text()) == [shown[0]]
    # the heatmap's selected cell: the scores' minimum (Delta AIC = 0), the model's hyperparameters, shown in
    # the page's table and marked by the red square of Fig. 5
    scores = pd.read_parquet(run / "artifacts" / "sindy-grid" / "scores.parquet")
    sel = scores[scores["selected"].astype(bool)]
    assert len(sel) == 1
    sel = sel.iloc[0]
    assert sel["delta_aic"] == 0.0 and sel["mean_aic_hat"] == scores["mean_aic_hat"].min()
    hyper = models["min_aic"]["metadata"]["hyperparameters"]
    # per_equation false: one alpha for both equations
    assert (hyper["alpha_CL"], hyper["alpha_CM"], hyper["threshold_CL"], hyper["threshold_CM"]) == pytest.approx(
        (sel["alpha"], sel["alpha"], sel["threshold_CL"], sel["threshold_CM"]), rel=1e-12)
    table = page[page.index("selected grid point"):]
    cells = re.findall(r"<td>([^<]*)</td>", table[:table.index("</table>")])
    assert cells[1] == format_number(float(sel["threshold"])) and cells[4] == format_number(float(sel["alpha"]))
    with style():
        fig = plots.fig_delta_aic(scores)
    squares = [ln for ax in fig.axes for ln in ax.get_lines() if ln.get_marker() == "s"]
    assert len(squares) == 1
    assert (squares[0].get_xdata()[0], squares[0].get_ydata()[0]) == (sel["threshold"], sel["alpha"])
    assert rerender_report(run) == report / "index.html"
    for name in REPORT_FILES:
        assert (report / name).read_bytes() == before[name], name
    manifest = json.loads((run / "manifest.json").read_text())
    assert manifest["stages"]["report"]["status"] == "done"
    assert Runner(load_config(run.parent / "e2e.yaml"), Reporter(quiet=True)).run().ran == []


@pytest.mark.slow
@pytest.mark.xdist_group("report-e2e")
def test_the_report_in_a_real_browser(full_run: Path, tmp_path: Path) -> None:
    """report/ opened in headless Chromium (Debian's chromium and chromium-driver, installed by `make test`):
    no console error, every image decodes (naturalWidth > 0), every link resolves -- after the folder is
    copied somewhere else on its own, as when it is mailed or published."""
    import shutil

    from browser import open_page  # tests/support

    copy = tmp_path / "mailed"
    shutil.copytree(full_run / "report", copy)
    with open_page(copy / "index.html") as driver:
        assert driver.title == "svgpipe run report"
        images = driver.execute_script(
            "return Array.from(document.images).map(i => [i.getAttribute('src'), i.complete, i.naturalWidth])")
        assert len(images) == 12 and all(done and width > 0 for _, done, width in images), images
        links = driver.execute_script("return Array.from(document.links).map(a => a.getAttribute('href'))")
        anchors = set(driver.execute_script("return Array.from(document.querySelectorAll('[id]')).map(e => e.id)"))
        files = [h for h in links if not h.startswith("#")]
        assert files and all((copy / h).is_file() for h in files), files
        assert all(h[1:] in anchors for h in links if h.startswith("#"))
        for href in files:  # each link loads in the browser too
            driver.get((copy / href).resolve().as_uri())
            assert "ERR_FILE_NOT_FOUND" not in driver.page_source, href
        errors = [e for e in driver.get_log("browser") if e.get("level") == "SEVERE"]
        assert errors == []

