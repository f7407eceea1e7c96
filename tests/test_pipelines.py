"""The built-in pipelines ship inside the package and are found from a config anywhere; a gust-only run
ends with its equations and report (issue 12)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from svgpipe.config import load_config
from svgpipe.errors import InputError
from svgpipe.pipeline.progress import Reporter
from svgpipe.pipeline.runner import Runner
from svgpipe.pipeline.spec import builtin_pipelines, find_pipeline
from svgpipe.synth.generate import synthesize

GRID = ("sindy-grid:\n  folds: 1\n  eval_fraction: 0.4\n  threshold: {logspace: [-3, 1, 5]}\n"
        "  alpha: {values: [1.0e-6]}\n  per_equation: false\n")
INGEST = ("ingest:\n  columns: {CL: cl, CM: cm, h: heave, theta: pitch, theta_svg: svg-angle}\n"
          "  units: {h: m, theta: rad, theta_svg: deg}\nsteady: {source: steady-case}\n")


def test_the_built_in_pipelines_are_package_data() -> None:
    assert {"gust", "gust-svg"} <= set(builtin_pipelines())


def test_a_config_outside_the_checkout_finds_the_built_in_pipeline(tmp_path: Path) -> None:
    (tmp_path / "data").mkdir()
    cfg = tmp_path / "elsewhere" / "c.yaml"
    cfg.parent.mkdir()
    cfg.write_text("pipeline: gust-svg\ndata: ../data\noutput: ../run\n")
    assert find_pipeline("gust-svg", cfg) == "builtin:gust-svg"
    spec = load_config(cfg)
    assert spec.pipeline.stage_names[-2:] == ("export", "report")
    # a pipelines/ folder beside the config overrides the built-in one
    (cfg.parent / "pipelines").mkdir()
    (cfg.parent / "pipelines" / "gust-svg.yaml").write_text("stages: [ingest, steady]\n")
    assert load_config(cfg).pipeline.stage_names == ("ingest", "steady")
    with pytest.raises(InputError, match="'pipeline:' may also be the path of a pipeline file"):
        find_pipeline("nope", cfg)


def test_the_config_hash_does_not_depend_on_how_the_pipeline_is_named(tmp_path: Path) -> None:
    """The provenance hash is the same for `pipeline: gust` and the path of the same file."""
    from svgpipe.pipeline.runner import Runner as R

    (tmp_path / "data").mkdir()
    builtin = Path(__file__).resolve().parents[1] / "svgpipe" / "pipelines" / "gust.yaml"
    hashes = []
    for name in ("gust", str(builtin)):
        cfg = tmp_path / "c.yaml"
        cfg.write_text(f"pipeline: {name}\ndata: data\noutput: run\n")
        hashes.append(R(load_config(cfg))._config_hash())
    assert hashes[0] == hashes[1]


def test_a_gust_only_run_exports_equations_and_a_report(tmp_path: Path) -> None:
    synthesize("paper-eq14", tmp_path / "data", design="reduced")
    cfg = tmp_path / "c.yaml"
    cfg.write_text("pipeline: gust\ndata: data\noutput: run\n" + INGEST + GRID)
    Runner(load_config(cfg), Reporter(quiet=True)).run()
    run = tmp_path / "run"
    index = json.loads((run / "models" / "index.json").read_text())
    assert [m["name"] for m in index["models"]] == ["gust_min_aic", "gust_overfit"]
    assert (run / "models" / "gust_min_aic.tex").read_text().count(r"\dot{C}") >= 2
    assert not (run / "models" / "svg_lpv_min_aic.txt").exists()
    html = (run / "report" / "index.html").read_text()
    assert "gust_min_aic" in html
    manifest = json.loads((run / "manifest.json").read_text())
    assert manifest["stages"]["report"]["status"] == "done"
    assert Runner(load_config(cfg), Reporter(quiet=True)).run().cached[-2:] == ["export", "report"]
