"""The engine: cache hits and misses, resume after a kill, the lock, manifests."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from svgpipe.config import load_config
from svgpipe.errors import SvgpipeError
from svgpipe.pipeline import hashing
from svgpipe.pipeline.lock import run_lock
from svgpipe.pipeline.progress import Reporter
from svgpipe.pipeline.runner import CRASH_ENV, Runner


def run(project: Path, **kwargs):
    cfg = load_config(project / "toy.yaml")
    return Runner(cfg, Reporter(quiet=True)).run(**kwargs)


def artifacts(project: Path, run: str = "toy") -> dict[str, bytes]:
    """Every file of a run directory but the manifest and the lock, by relative path."""
    root = project / "runs" / run
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file() and p.name != "manifest.json" and not p.name.startswith(".")}


def test_first_run_writes_artifacts_and_manifest(toy: Path) -> None:
    summary = run(toy)
    assert summary.ran == ["toy-make", "toy-square"]
    root = toy / "runs" / "toy"
    assert (root / "artifacts" / "toy-make" / "table.parquet").exists()
    summary_json = json.loads((root / "models" / "summary.json").read_text())
    assert summary_json["sum"] == 2.5**2 + 4.5**2 + 6.5**2
    manifest = json.loads((root / "manifest.json").read_text())
    entry = manifest["stages"]["toy-square"]
    assert entry["status"] == "done"
    assert entry["outputs"]["squared.parquet"]["rows"] == 3
    assert entry["warnings"] == ["toy warning"]
    assert entry["notes"] == {"n": 3}
    assert manifest["svgpipe_version"]


def test_unchanged_rerun_is_a_cache_hit(toy: Path) -> None:
    run(toy)
    before = artifacts(toy)
    summary = run(toy)
    assert summary.ran == [] and summary.cached == ["toy-make", "toy-square"]
    assert artifacts(toy) == before


def test_param_change_reruns_only_that_stage(toy: Path) -> None:
    run(toy)
    cfg = (toy / "toy.yaml").read_text().replace("offset: 0.5", "offset: 1.5")
    (toy / "toy.yaml").write_text(cfg)
    assert run(toy).ran == ["toy-square"]


def test_input_change_reruns_downstream(toy: Path) -> None:
    run(toy)
    (toy / "data" / "values.csv").write_text("x\n1\n2\n4\n")
    assert run(toy).ran == ["toy-make", "toy-square"]


def test_same_input_bytes_upstream_rerun_keeps_downstream_cached(toy: Path) -> None:
    run(toy)
    assert run(toy, force_stages=["toy-make"]).ran == ["toy-make"]


def test_helper_module_change_invalidates_the_stage(toy: Path) -> None:
    run(toy)
    helper = toy / "toypkg" / "helper.py"
    helper.write_text(helper.read_text().replace("value * value", "value * value + 0.0"))
    hashing.clear_caches()
    assert run(toy).ran == ["toy-square"]


def test_tampered_output_is_recomputed(toy: Path) -> None:
    run(toy)
    (toy / "runs" / "toy" / "models" / "summary.json").write_text("{}")
    assert run(toy).ran == ["toy-square"]


def test_until_and_only(toy: Path) -> None:
    assert run(toy, until="toy-make").ran == ["toy-make"]
    assert run(toy, only="toy-square").ran == ["toy-square"]
    with pytest.raises(SvgpipeError, match="no such stage"):
        run(toy, until="toy-nope")


def test_only_without_inputs_says_what_to_run(toy: Path) -> None:
    with pytest.raises(SvgpipeError, match="run stage 'toy-make' first"):
        run(toy, only="toy-square")


def test_dry_run_writes_nothing(toy: Path) -> None:
    run(toy, dry_run=True)
    assert not (toy / "runs" / "toy" / "manifest.json").exists()


def test_lock_refuses_a_second_run(toy: Path) -> None:
    with run_lock(toy / "runs" / "toy"), pytest.raises(SvgpipeError, match="another svgpipe run"):
        run(toy)


def test_lock_via_cli_exits_2(toy: Path) -> None:
    with run_lock(toy / "runs" / "toy"):
        proc = subprocess.run([sys.executable, "-m", "svgpipe.cli", "run", str(toy / "toy.yaml")],
                              capture_output=True, text=True, env={**os.environ})
    assert proc.returncode == 2
    assert "another svgpipe run" in proc.stderr
    assert "Traceback" not in proc.stderr


@pytest.mark.parametrize("crash", ["toy-make", "toy-make:manifest", "toy-square"])
def test_resume_after_kill_gives_identical_artifacts(toy: Path, crash: str) -> None:
    cli = [sys.executable, "-m", "svgpipe.cli", "run", str(toy / "toy.yaml")]
    killed = subprocess.run(cli, env={**os.environ, CRASH_ENV: crash}, capture_output=True, text=True)
    assert killed.returncode == 137
    resumed = subprocess.run(cli, capture_output=True, text=True)
    assert resumed.returncode == 0, resumed.stderr
    # the last stage completed before the kill is not recomputed
    made_it = crash in ("toy-make:manifest", "toy-square")
    assert ("toy-make       cached" in resumed.stderr) == made_it, resumed.stderr
    manifest = json.loads((toy / "runs" / "toy" / "manifest.json").read_text())
    assert all(entry["status"] == "done" for entry in manifest["stages"].values())
    interrupted = artifacts(toy)
    # an uninterrupted run elsewhere
    (toy / "toy.yaml").write_text((toy / "toy.yaml").read_text().replace("runs/toy", "runs/clean"))
    clean = subprocess.run(cli, capture_output=True, text=True)
    assert clean.returncode == 0
    assert artifacts(toy, "clean") == interrupted


def test_same_data_and_config_elsewhere_give_identical_artifacts(toy: Path, tmp_path_factory) -> None:
    run(toy)
    elsewhere = tmp_path_factory.mktemp("elsewhere") / "project"
    shutil.copytree(toy, elsewhere, ignore=shutil.ignore_patterns("runs"))
    run(elsewhere)
    assert artifacts(elsewhere) == artifacts(toy)


def test_inspect_lists_stages_in_run_order_with_row_counts(toy: Path) -> None:
    from svgpipe.pipeline.inspect import describe_run

    run(toy)
    text = describe_run(toy / "runs" / "toy")
    lines = [line for line in text.splitlines() if line.startswith("toy-")]
    assert [line.split()[0] for line in lines] == ["toy-make", "toy-square"]
    assert all(" done " in line for line in lines)
    assert "artifacts/toy-square/squared.parquet" in text and "3 rows" in text
    assert "warning: toy warning" in text


def test_inspect_of_a_folder_without_manifest_is_a_user_error(tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, "-m", "svgpipe.cli", "inspect", str(tmp_path)], capture_output=True,
                          text=True)
    assert proc.returncode == 2 and "no manifest.json here" in proc.stderr and "Traceback" not in proc.stderr
