"""The report page rendered from a small run directory: every file exists, the page is self-contained."""

from __future__ import annotations

import json
import struct
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import urlparse

import numpy as np
import pytest
from report_fakes import fake_artifacts, write_fake_run  # tests/support (on sys.path via tests/conftest.py)

from svgpipe.errors import InputError
from svgpipe.pipeline.store import encode, output_path
from svgpipe.pipeline.testing import FakeContext
from svgpipe.report.build import (
    REPORT_FILES,
    REPORT_INPUTS,
    build_report,
    gust_case_errors,
    lpv_case_errors,
    nrmse,
    render_run,
)
from svgpipe.stages.export import ExportParams, export_stage
from svgpipe.stages.report import ReportParams, report_stage


class _Refs(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.refs: list[str] = []
        self.tags: set[str] = set()

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.tags.add(tag)
        for key, value in attrs:
            if key in ("src", "href") and value is not None:
                self.refs.append(value)


def _png_size(data: bytes) -> tuple[int, int]:
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", data[16:24])


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A run with every artifact the report reads, including the export stage's outputs, rendered once by
    ``render_run`` (from disk) and once by the report stage (from the in-memory artifacts, as the runner would)."""
    run = tmp_path_factory.mktemp("run")
    art = write_fake_run(run)
    out = export_stage({k: art[k] for k in ("min_aic", "overfit", "lpv_min_aic", "lpv_overfit")}, ExportParams(),
                       FakeContext({"provenance": {"config_hash": "c" * 64, "data_hash": "d" * 64,
                                                   "svgpipe_version": "0.1.0", "inputs": {}}}))
    for name, value in out.items():
        path = output_path(run, "export", name)
        path.write_bytes(encode(name, value))
    written = render_run(run, dpi=60)
    assert sorted(p.name for p in written) == sorted(REPORT_FILES)
    inputs = {k: art[k] for k in REPORT_INPUTS if k in art} | {"index": out["models:index.json"]}
    ctx = FakeContext({"manifest": art["manifest"]})
    stage_files = report_stage(inputs, ReportParams(dpi=60), ctx)
    assert ctx.warnings == []
    (run / "stage_output.json").write_text(json.dumps({k: v.hex() for k, v in stage_files.items()}))
    return run


def test_stage_writes_what_render_run_writes(run_dir: Path) -> None:
    """The report stage (artifacts in memory, manifest in run order) and `svgpipe report RUN_DIR` (artifacts and
    manifest read back from disk, keys sorted) produce byte-identical files."""
    stage_files = {k: bytes.fromhex(v) for k, v in json.loads((run_dir / "stage_output.json").read_text()).items()}
    assert set(stage_files) == {f"report:{n}" for n in REPORT_FILES}
    for name in REPORT_FILES:
        assert (run_dir / "report" / name).read_bytes() == stage_files[f"report:{name}"], name


def test_page_and_every_image_exist_and_are_non_empty(run_dir: Path) -> None:
    for name in REPORT_FILES:
        path = run_dir / "report" / name
        assert path.exists() and path.stat().st_size > 0, name
        if name.endswith(".png"):
            w, h = _png_size(path.read_bytes())
            assert w >= 300 and h >= 60, (name, w, h)
    # the multi-panel figures are not placeholders: they have one row of panels per k / per SVG case
    _, h6 = _png_size((run_dir / "report" / "fig6_loads.png").read_bytes())
    assert h6 > 3 * 1.2 * 60  # three k rows, each taller than a whole placeholder figure (1.2 in at 60 dpi)


def test_page_references_only_files_in_the_run_directory(run_dir: Path) -> None:
    page = (run_dir / "report" / "index.html").read_text(encoding="utf-8")
    parser = _Refs()
    parser.feed(page)
    assert "script" not in parser.tags and "http://" not in page and "https://" not in page
    files = [r for r in parser.refs if not r.startswith("#")]
    assert files, "the page references no files"
    root = run_dir.resolve()
    for ref in files:
        url = urlparse(ref)
        assert not url.scheme and not url.netloc and not ref.startswith("/"), ref
        target = (run_dir / "report" / url.path).resolve()
        assert target.is_relative_to(root), ref
        assert target.is_file(), ref
    images = {r for r in files if r.endswith(".png")}
    assert images == {n for n in REPORT_FILES if n.endswith(".png")}
    assert "../models/gust_min_aic.tex" in files and "../models/index.json" in files


def test_page_content(run_dir: Path) -> None:
    page = (run_dir / "report" / "index.html").read_text(encoding="utf-8")
    art = fake_artifacts()
    # every gust and SVG case appears in the error tables
    for cid in art["cases"]["case_id"]:
        if cid != "steady":
            assert f"<td class=\"l\">{cid}</td>" in page, cid
    # warnings and timings from the manifest; the report stage's own timing is left out
    for w in art["manifest"]["stages"]["ingest"]["warnings"]:
        assert w in page
    assert "<td class=\"l\">sindy-grid</td><td class=\"l\">done</td><td>3.10</td>" in page
    assert "9.90" not in page
    # equations in the paper's notation, beside the overfit ones
    assert "dC_L&#x27; = -0.102 h&#x27;&#x27;/b + 6.40 z_K&#x27;(u_g/u_inf)" in page
    assert "57.8 theta&#x27;" in page
    assert "A_LTI =" in page and "(held out)" not in page  # held-out is in the figure and the table
    assert ">yes<" in page  # the held-out SVG case in the LPV table


def test_case_errors_are_the_nrmse_of_the_predictions() -> None:
    """The per-case errors shown equal sqrt(sum (CFD - ROM)^2 / sum CFD^2) recomputed from the raw arrays."""
    art = fake_artifacts()
    pred = art["predictions"]
    stripped = {k: {**art[k], "metadata": {}} for k in ("min_aic", "overfit")}
    computed = gust_case_errors(pred, stripped).set_index(["case_id", "model"])
    stored = gust_case_errors(pred, {k: art[k] for k in ("min_aic", "overfit")}).set_index(["case_id", "model"])
    for (cid, model), row in computed.iterrows():
        g = pred[pred["case_id"] == cid]
        meas, rom = g[g["model"] == "measured"], g[g["model"] == model]
        for sig in ("dCL", "dCM"):
            y, yhat = meas[sig].to_numpy(), rom[sig].to_numpy()
            expected = np.sqrt(np.sum((y - yhat) ** 2) / np.sum(y**2))
            assert row[sig] == pytest.approx(expected, rel=1e-12)
            assert stored.loc[(cid, model), sig] == pytest.approx(expected, rel=1e-9)
    lpv = lpv_case_errors(art["lpv_predictions"])
    # rom_lpv is 0.98 x measured in the fake run: NRMSE exactly 0.02
    np.testing.assert_allclose(lpv["rom_lpv_dCL"], 0.02, rtol=1e-9)
    assert lpv["held_out"].sum() == 2  # svg_step45 for both gust models
    assert nrmse(np.ones(3), np.array([1.0, np.nan, 1.0])) == np.inf


def test_missing_artifacts_give_placeholders(tmp_path: Path) -> None:
    skip = ("lti", "lti_predictions", "lpv_sweep", "lpv_predictions", "lpv_frozen", "lpv_min_aic", "lpv_overfit",
            "scores", "grid", "predictions")
    write_fake_run(tmp_path, skip=skip)
    (tmp_path / "manifest.json").unlink()
    render_run(tmp_path, dpi=50)
    page = (tmp_path / "report" / "index.html").read_text()
    assert "No SVG cases in this run." in page and "No run manifest available" in page
    assert "No gust predictions in this run." in page
    for name in REPORT_FILES:
        assert (tmp_path / "report" / name).stat().st_size > 0


def test_render_run_errors(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="not a run directory"):
        render_run(tmp_path / "nope")
    with pytest.raises(InputError, match="no artifacts"):
        render_run(tmp_path)


def test_static_nl_table_accepts_summary_rows() -> None:
    """lti.json's static_nl as ident.static_nl.summary_table rows ([{"model": ..., ...}]) or as a dict."""
    rows = [{"model": "lti", "mean_nrmse": 0.2, "aic": -3.0}, {"model": "hammerstein_poly", "mean_nrmse": 0.05,
                                                                "aic": -9.5, "improvement_vs_lti": 0.75}]
    lti = {"min_aic": {"order": 2, "cases": {}, "static_nl": rows},
           "overfit": {"order": 2, "cases": {}, "static_nl": {"wiener": {"mean_nrmse": 0.1}}}}
    page = build_report({"lti": lti}, None, dpi=40)["index.html"].decode()
    assert "<td class=\"l\">hammerstein_poly</td><td class=\"l\">aic = -9.50, improvement_vs_lti = 0.750, " \
           "mean_nrmse = 5.0 %</td>" in page
    assert "<td class=\"l\">overfit</td><td class=\"l\">wiener</td>" in page
