"""The command line behaves like one: plain flags, --version/-h, exit codes 2 (user) and 1 (internal),
output-folder checks, and what a failed run leaves behind (issue 12)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from typer.testing import CliRunner

from svgpipe.cli import app
from svgpipe.pipeline.lock import LOCK_NAME

RUNNER = CliRunner()


def _run(*args: str) -> object:
    return RUNNER.invoke(app, list(args))


def test_version_and_short_help() -> None:
    out = _run("--version")
    assert out.exit_code == 0 and out.output.strip().startswith("svgpipe ")
    for args in (["-h"], ["run", "-h"], ["synth", "-h"]):
        res = _run(*args)
        assert res.exit_code == 0 and "Usage:" in res.output
        assert "<bool>" not in res.output  # flags show as flags


def test_force_is_a_plain_flag_that_eats_no_argument(toy: Path) -> None:
    cfg = str(toy / "toy.yaml")
    assert _run("run", cfg, "-q").exit_code == 0
    dry = _run("run", cfg, "--force", "--dry-run")
    assert dry.exit_code == 0, dry.output
    assert "toy-make       run     forced" in dry.output and "toy-square     run     forced" in dry.output
    before = _run("run", "--force", cfg, "-q")  # the flag before the config: the config is not lost
    assert before.exit_code == 0, before.output
    one = _run("run", cfg, "--force-stage", "toy-square", "--dry-run")  # plugin stages: not imported on --dry-run
    assert "toy-make       run?" in one.output and "toy-square     run     forced" in one.output
    bad = _run("run", cfg, "--force-stage", "nope")
    assert bad.exit_code == 2 and "--force-stage nope: no such stage" in bad.output


def _break_helper(toy: Path) -> None:
    (toy / "toypkg" / "helper.py").write_text("def transform(value):\n    raise ZeroDivisionError('boom')\n")


def test_an_internal_error_is_one_line_naming_the_stage_exit_1(toy: Path) -> None:
    _break_helper(toy)
    res = _run("run", str(toy / "toy.yaml"), "-q")
    assert res.exit_code == 1
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    errors = [ln for ln in lines if ln.startswith("error:")]
    assert len(errors) == 1 and "stage 'toy-square'" in errors[0] and "ZeroDivisionError: boom" in errors[0]
    assert "Traceback" not in res.output
    debug = _run("run", str(toy / "toy.yaml"), "-q", "--debug")
    assert debug.exit_code == 1 and "Traceback" in debug.output


def test_a_user_error_exits_2_also_with_debug(toy: Path) -> None:
    (toy / "toy.yaml").write_text((toy / "toy.yaml").read_text().replace("scale: 2.0", "scael: 2.0"))
    for extra in ([], ["--debug"]):
        res = _run("run", str(toy / "toy.yaml"), *extra)
        assert res.exit_code == 2, res.output
        assert "toy-make.scael: unknown key; did you mean 'scale'?" in res.output


def test_a_failed_run_leaves_a_manifest_marking_the_stage_and_no_lock(toy: Path) -> None:
    _break_helper(toy)
    assert _run("run", str(toy / "toy.yaml"), "-q").exit_code == 1
    run_dir = toy / "runs" / "toy"
    assert not (run_dir / LOCK_NAME).exists()
    manifest = json.loads((run_dir / "manifest.json").read_text())
    assert manifest["stages"]["toy-make"]["status"] == "done"
    entry = manifest["stages"]["toy-square"]
    assert entry["status"] == "failed" and "ZeroDivisionError" in entry["error"]
    assert not (run_dir / "artifacts" / "toy-square").exists()  # no half-written artifact
    assert _run("run", str(toy / "toy.yaml"), "-q").exit_code == 1  # and the folder is still a run directory


def test_output_folder_checks(toy: Path) -> None:
    cfg = toy / "toy.yaml"
    other = toy / "someone_elses"
    other.mkdir()
    (other / "notes.txt").write_text("keep me")
    cfg.write_text(cfg.read_text().replace("output: runs/toy", "output: someone_elses"))
    res = _run("run", str(cfg))
    assert res.exit_code == 2 and "not empty and not a svgpipe run directory" in res.output
    assert (other / "notes.txt").read_text() == "keep me" and not (other / "manifest.json").exists()
    for inside in ("data", "data/runs"):
        cfg.write_text(cfg.read_text().split("output:")[0] + f"output: {inside}\ntoy-make:\n  scale: 2.0\n")
        res = _run("run", str(cfg))
        assert res.exit_code == 2 and "inside the data folder" in res.output, res.output


def test_startup_prints_no_deprecation_warning(tmp_path: Path) -> None:
    env = {**os.environ, "PYTHONWARNINGS": "error::DeprecationWarning"}
    cli = Path(sys.executable).with_name("svgpipe")
    for args in (["--version"], ["run", "-h"], ["stages"]):
        proc = subprocess.run([str(cli), *args], capture_output=True, text=True, env=env, cwd=tmp_path)
        assert proc.returncode == 0, proc.stderr
        assert "Warning" not in proc.stderr


def test_the_package_metadata_uses_an_spdx_license() -> None:
    """setuptools >= 77 deprecates the `license = {text = ...}` table (a warning at every install)."""
    import tomllib

    meta = tomllib.loads((Path(__file__).resolve().parents[1] / "pyproject.toml").read_text())
    assert meta["project"]["license"] == "MIT"
    assert any(r.startswith("setuptools>=77") for r in meta["build-system"]["requires"])


def test_long_work_reports_counts_and_time_left_in_a_log(monkeypatch, capsys) -> None:
    """Off a terminal, a long map prints a line every 5 s with the count and the time left, and a last line."""
    from svgpipe.pipeline import progress

    clock = iter(range(0, 1000, 3))  # each item takes 3 s
    monkeypatch.setattr(progress.time, "monotonic", lambda: float(next(clock)))
    reporter = progress.Reporter(interactive=False)
    assert list(reporter.progress("sindy-grid", range(6), None, "ROM simulations")) == list(range(6))
    lines = capsys.readouterr().err.splitlines()
    assert lines[0].startswith("  sindy-grid: ROM simulations: 2/6, about ") and lines[0].endswith(" s left")
    assert lines[-1].startswith("  sindy-grid: ROM simulations: 6/6 done in ")


def test_the_pool_starts_before_the_config_is_validated_and_ends_when_it_is_refused(tmp_path: Path) -> None:
    """`svgpipe run` reads the config's executor before validating it (issue 32: the workers start while the stages
    import); a refused config (exit 2, one line) leaves no started pool behind; unreadable YAML counts as local."""
    from svgpipe.cli import _configured_executor
    from svgpipe.pipeline import executors

    cfg = tmp_path / "bad.yaml"
    cfg.write_text("pipeline: gust\ndata: .\noutput: runs/x\nexecutor: processes:2\nno_such_key: 1\n")
    assert _configured_executor(cfg) == "processes:2"
    for text in ("executor: [processes:2\n", "- a list\n", "data: .\n"):
        (tmp_path / "other.yaml").write_text(text)
        assert _configured_executor(tmp_path / "other.yaml") == "local"
    assert _configured_executor(tmp_path / "missing.yaml") == "local"
    started: list[str] = []
    real = executors.start_executor
    executors.start_executor = lambda spec: (started.append(spec), real(spec))[1]
    try:
        res = _run("run", str(cfg))
    finally:
        executors.start_executor = real
    assert res.exit_code == 2 and res.output.count("error:") == 1, res.output
    assert started == ["processes:2"] and not executors._STARTED
