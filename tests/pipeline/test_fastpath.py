"""A no-op rerun is decided from file hashes alone, and only when the full decision would agree (issue 17)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from svgpipe.config import load_config
from svgpipe.pipeline.fastpath import nothing_to_do
from svgpipe.pipeline.progress import Reporter
from svgpipe.pipeline.runner import Runner


def _run(toy: Path, **kw):
    return Runner(load_config(toy / "toy.yaml"), Reporter(quiet=True)).run(**kw)


def test_after_a_complete_run_nothing_is_to_do_and_the_runner_agrees(toy: Path) -> None:
    cfg = toy / "toy.yaml"
    assert nothing_to_do(cfg) is None  # never ran
    _run(toy)
    run_dir, names = nothing_to_do(cfg)
    assert run_dir == (toy / "runs" / "toy").resolve() and names == ["toy-make", "toy-square"]
    assert _run(toy).cached == names


def test_any_change_falls_back_to_the_full_decision(toy: Path) -> None:
    cfg = toy / "toy.yaml"
    _run(toy)
    data = toy / "data" / "values.csv"
    data.write_text(data.read_text() + "4\n")
    assert nothing_to_do(cfg) is None
    _run(toy)
    assert nothing_to_do(cfg) is not None
    cfg.write_text(cfg.read_text() + "# a comment\n")
    assert nothing_to_do(cfg) is None  # the text changed: the full decision says (here: all cached again)
    assert _run(toy).ran == []
    assert nothing_to_do(cfg) is not None
    helper = toy / "toypkg" / "helper.py"
    helper.write_text(helper.read_text() + "\n# changed\n")
    assert nothing_to_do(cfg) is None  # a module the stages import changed
    _run(toy)
    (toy / "runs" / "toy" / "models" / "summary.json").write_text("{}")
    assert nothing_to_do(cfg) is None  # an output changed on disk


def test_a_partial_run_invalidates_the_run_key(toy: Path) -> None:
    cfg = toy / "toy.yaml"
    _run(toy)
    text = cfg.read_text()
    cfg.write_text(text.replace("offset: 0.5", "offset: 1.5"))
    _run(toy, only="toy-square")
    cfg.write_text(text)  # back to the text of the complete run, but toy-square's outputs are the edited ones
    assert nothing_to_do(cfg) is None
    assert _run(toy).ran == ["toy-square"]


def test_the_no_op_rerun_imports_no_stage_module_nor_pandas(toy: Path) -> None:
    _run(toy)
    checkout = Path(__file__).resolve().parents[2]  # this checkout's svgpipe, not the one installed in the venv
    env = {**os.environ, "PYTHONPATH": f"{toy}{os.pathsep}{checkout}"}
    proc = subprocess.run([sys.executable, "-X", "importtime", "-m", "svgpipe", "run", str(toy / "toy.yaml")],
                          capture_output=True, text=True, env=env, cwd=toy)
    assert proc.returncode == 0, proc.stderr
    assert "nothing to do: all 2 stages cached" in proc.stderr
    imported = {line.split("|")[-1].strip() for line in proc.stderr.splitlines() if line.startswith("import time")}
    assert not {"pandas", "numpy", "typer", "pydantic", "toypkg.make", "svgpipe.stages"} & imported


def test_a_damaged_manifest_is_a_doubt_not_a_crash(toy: Path) -> None:
    """An output record without its size: the no-op check says "not sure" (None), and the runner decides."""
    import json

    cfg = toy / "toy.yaml"
    _run(toy)
    manifest_path = toy / "runs" / "toy" / "manifest.json"
    manifest = json.loads(manifest_path.read_text())
    for entry in manifest["stages"].values():
        for out in entry["outputs"].values():
            del out["bytes"]
    manifest_path.write_text(json.dumps(manifest))
    assert nothing_to_do(cfg) is None
    summary = _run(toy)
    assert summary.ran == ["toy-make", "toy-square"]  # the records could not be trusted: the stages reran
    assert nothing_to_do(cfg) is not None


def test_the_run_key_records_the_data_hash_the_run_used(toy: Path) -> None:
    """The runner's run key is the fastpath's key of the same config, data and code."""
    import json

    from svgpipe.pipeline.fastpath import RUN_KEY, run_key
    from svgpipe.pipeline.hashing import hash_tree
    from svgpipe.pipeline.sources import pipeline_text

    _run(toy)
    manifest = json.loads((toy / "runs" / "toy" / "manifest.json").read_text())
    recorded = manifest[RUN_KEY]
    cfg = load_config(toy / "toy.yaml")

    text = (toy / "toy.yaml").read_text(encoding="utf-8")
    key = run_key(text, pipeline_text(cfg.pipeline.source), cfg.data_dir, recorded["modules"])
    assert key == recorded["key"]
    assert run_key(text, pipeline_text(cfg.pipeline.source), cfg.data_dir, recorded["modules"],
                   data_hash=hash_tree(cfg.data_dir)) == key


def test_the_background_data_hash_is_hash_tree_of_that_folder(toy: Path, monkeypatch) -> None:
    from svgpipe.pipeline import hashing

    pending = hashing.TreeHashInBackground(toy / "data")
    assert pending.result(toy / "data" / ".") == hashing.hash_tree(toy / "data")
    assert pending.result(toy) is None  # another folder: the caller hashes its own

    def unreadable(path: Path) -> str:
        raise PermissionError(f"cannot read {path}")

    monkeypatch.setattr(hashing, "hash_file", unreadable)
    failed = hashing.TreeHashInBackground(toy / "data")
    try:
        failed.result(toy / "data")
    except PermissionError as exc:
        assert "values.csv" in str(exc)  # raised in the caller's thread, as hash_tree would have
    else:
        raise AssertionError("the hashing error was lost")


def _count_data_hashes(monkeypatch) -> list[Path]:
    """Every hash_tree of the run, wherever it is called from (the background thread, the runner, the key)."""
    from svgpipe.pipeline import fastpath, hashing, runner

    calls: list[Path] = []
    real = hashing.hash_tree

    def counting(root: Path) -> str:
        calls.append(root)
        return real(root)

    for module in (hashing, fastpath, runner):
        monkeypatch.setattr(module, "hash_tree", counting)
    return calls


def _data_changed_after_a_run(toy: Path, monkeypatch) -> tuple[Path, list[Path]]:
    """A complete run, then a changed data file (a rerun has work to do); the hash counter from then on."""
    _run(toy)
    data = toy / "data" / "values.csv"
    data.write_text(data.read_text() + "4\n")
    return toy / "toy.yaml", _count_data_hashes(monkeypatch)


def test_a_rerun_with_work_to_do_hashes_the_data_once(toy: Path, monkeypatch) -> None:
    """The no-op check, the stage keys and the run key share one hash of the dataset (it was hashed twice)."""
    from typer.testing import CliRunner

    from svgpipe.cli import app

    cfg, calls = _data_changed_after_a_run(toy, monkeypatch)
    res = CliRunner().invoke(app, ["run", str(cfg), "-q"])
    assert res.exit_code == 0, res.output
    assert len(calls) == 1
    assert nothing_to_do(cfg) is not None  # and the key it recorded is that of the changed data


def test_the_console_script_hands_its_data_hash_to_the_cli(toy: Path, monkeypatch) -> None:
    import pytest

    from svgpipe import __main__ as console
    from svgpipe.pipeline import fastpath

    cfg, calls = _data_changed_after_a_run(toy, monkeypatch)
    monkeypatch.setattr(sys, "argv", ["svgpipe", "run", str(cfg), "-q"])
    with pytest.raises(SystemExit) as done:
        console.main()
    assert done.value.code == 0
    assert len(calls) == 1 and not fastpath._KEPT  # taken once, not left for a later command
    assert nothing_to_do(cfg) is not None
