"""Config validation: every error names the file, the line and the key path; no tracebacks."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from svgpipe.config import load_config
from svgpipe.errors import InputError


def write(toy: Path, text: str) -> Path:
    path = toy / "bad.yaml"
    path.write_text(text)
    return path


BASE = "pipeline: toy\ndata: data\noutput: runs/toy\n"


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        (BASE + "toy-square:\n  treshold: 0.1\n",
         "bad.yaml:5: toy-square.treshold: unknown key; did you mean 'threshold'?"),
        (BASE + "toy-square:\n  offset: many\n", "bad.yaml:5: toy-square.offset: Input should be a valid number"),
        (BASE + "refrence: {chord: 1}\n", "bad.yaml:4: refrence: unknown key; did you mean 'reference'?"),
        (BASE + "reference: {chord: -1}\n", "bad.yaml:4: reference.chord: Input should be greater than 0"),
        (BASE + "reference: {cord: 1}\n", "bad.yaml:4: reference.cord: unknown key; did you mean 'chord'?"),
        (BASE + "structure: {mode: flying}\n", "bad.yaml:4: structure.mode: Input should be 'free', 'prescribed'"),
        (BASE + "executor: gpu\n", "bad.yaml:4: executor: Value error, expected local, processes:N"),
        ("pipeline: toy\ndata: nowhere\noutput: runs/x\n", "bad.yaml:2: data: data folder"),
        ("pipeline: nope\ndata: data\noutput: runs/x\n", "pipeline 'nope' not found"),
        ("pipeline: toy\ndata: data\n", "bad.yaml: output: required key is missing"),
        (BASE + "toy-square:\n  offset: 1\n  offset: 2\n", "bad.yaml:6: invalid YAML: duplicate key 'offset'"),
        (BASE + "toy-square: [1, 2\n", "bad.yaml:5: invalid YAML"),
    ],
)
def test_config_errors_name_file_line_and_key(toy: Path, text: str, expected: str) -> None:
    with pytest.raises(InputError) as info:
        load_config(write(toy, text))
    assert expected in str(info.value)


def test_yaml_is_loaded_safely(toy: Path) -> None:
    with pytest.raises(InputError, match="invalid YAML"):
        load_config(write(toy, BASE + "toy-square: !!python/object/apply:os.system ['true']\n"))


def test_paths_are_relative_to_the_config(toy: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path.parent)
    cfg = load_config(toy / "toy.yaml")
    assert cfg.data_dir == (toy / "data").resolve()
    assert cfg.output_dir == (toy / "runs" / "toy").resolve()


def cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "svgpipe.cli", *args], capture_output=True, text=True,
                          env={**os.environ})


def test_cli_config_error_is_one_line_exit_2(toy: Path) -> None:
    path = write(toy, BASE + "toy-square:\n  treshold: 0.1\n")
    proc = cli("run", str(path))
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        f"error: {path}:5: toy-square.treshold: unknown key; did you mean 'threshold'?"
    ]
    assert not (toy / "runs").exists()


def test_cli_debug_shows_the_traceback(toy: Path) -> None:
    proc = cli("run", str(write(toy, BASE + "toy-square:\n  treshold: 0.1\n")), "--debug")
    assert proc.returncode != 0
    assert "Traceback" in proc.stderr
