"""The ``lpv`` stage's exported files for the demo dataset (``configs/demo.yaml``: data/demo, the default search on
``processes:2``) are the ones recorded in ``tests/support/demo_lpv_files.json``: the two LPV model files (their
``provenance`` aside), ``lpv.json`` and the five Parquet tables. A change of the search's speed (issue 32: how its
pieces are scheduled, batched or sent to other processes) must leave them as they are, byte for byte.

Byte for byte holds within one environment only: another numpy, scipy, pysindy or OSQP release moves the last
digits of the gust model the lpv stage starts from (2026-12-25: every hash changed on a fresh install, the
selections did not). So the record holds, besides each file's SHA-256, the environment it was made in and each
file's numbers: in the recorded environment the hashes must match; in another one, every string, integer and
boolean must match exactly and every number to ``RTOL`` (the model files' and ``lpv.json``'s numbers one by one,
a table's float columns by their sum, sum of squares, minimum and maximum), and the test says which environment
differs.

The record holds the hashes of the stage's inputs too (the model files' ``provenance.data_hashes``): if an earlier
stage's output changed in the recorded environment (another default of sindy-grid, say), the lpv files are
expected to change, and the test says so; then the record is written again from a demo run whose selection was
checked by hand::

    PYTHONPATH=$PWD python tests/stages/test_lpv_demo_files.py runs/demo    # after `svgpipe run configs/demo.yaml`
"""

from __future__ import annotations

import hashlib
import json
import math
import platform
import subprocess
import sys
from importlib.metadata import version
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

ROOT = Path(__file__).resolve().parents[2]
RECORD = ROOT / "tests" / "support" / "demo_lpv_files.json"
TABLES = ("sweep", "selection", "predictions", "frozen", "frozen_signals")
PACKAGES = ("numpy", "scipy", "pysindy", "scikit-learn", "pandas", "pyarrow", "osqp", "control")
RTOL = 1e-6
"""Relative tolerance of a number across environments (round-off of another release is ~1e-12 here)."""
ATOL = 1e-9
"""Absolute floor: entries that are round-off around zero (an LPV matrix's 1e-15 off-diagonals)."""


def environment() -> dict[str, str]:
    """Python's and the numerical packages' versions."""
    return {"python": platform.python_version(), **{name: version(name) for name in PACKAGES}}


def _digest(obj: object) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True).encode()).hexdigest()


def _frame_numbers(frame: pd.DataFrame) -> dict:
    """A table's columns: non-float ones by a hash of their values, float ones by four statistics."""
    out: dict = {"shape": list(frame.shape), "columns": list(frame.columns)}
    for name in frame.columns:
        col = frame[name]
        if pd.api.types.is_float_dtype(col):
            x = col.to_numpy(dtype=float)
            finite = x[np.isfinite(x)]
            out[name] = {"n_finite": int(finite.size), "sum": float(finite.sum()),
                         "sum_sq": float((finite ** 2).sum()),
                         "min": float(finite.min()) if finite.size else None,
                         "max": float(finite.max()) if finite.size else None}
        else:
            out[name] = hashlib.sha256(pd.util.hash_pandas_object(col, index=False).to_numpy().tobytes()).hexdigest()
    return out


def digests(run: Path) -> dict:
    """The hashes of a run's lpv files (module docstring), of the lpv stage's inputs, and the files' numbers."""
    out: dict = {"environment": environment(), "numbers": {}}
    for name in ("min_aic", "overfit"):
        model = json.loads((run / "models" / f"svg_lpv_{name}.json").read_text())
        out["inputs"] = model["provenance"]["data_hashes"]
        content = {k: v for k, v in model.items() if k != "provenance"}
        out[f"svg_lpv_{name}.json"] = _digest(content)
        out["numbers"][f"svg_lpv_{name}.json"] = content
    art = run / "artifacts" / "lpv"
    lpv = json.loads((art / "lpv.json").read_text())
    out["lpv.json"] = _digest(lpv)
    out["numbers"]["lpv.json"] = lpv
    for table in TABLES:
        frame = pd.read_parquet(art / f"{table}.parquet")
        content = pd.util.hash_pandas_object(frame, index=True).to_numpy().tobytes()
        out[f"{table}.parquet"] = hashlib.sha256(content + repr(list(frame.columns)).encode()).hexdigest()
        out["numbers"][f"{table}.parquet"] = _frame_numbers(frame)
    return out


def differences(found: object, recorded: object, where: str = "") -> list[str]:
    """Where two JSON-like values differ: strings, integers, booleans and structure exactly, numbers to RTOL."""
    if isinstance(recorded, dict) and isinstance(found, dict):
        if found.keys() != recorded.keys():
            return [f"{where}: keys {sorted(set(found) ^ set(recorded))}"]
        return [d for k in recorded for d in differences(found[k], recorded[k], f"{where}/{k}")]
    if isinstance(recorded, list) and isinstance(found, list):
        if len(found) != len(recorded):
            return [f"{where}: length {len(found)} != {len(recorded)}"]
        return [d for i, (f, r) in enumerate(zip(found, recorded, strict=True))
                for d in differences(f, r, f"{where}[{i}]")]
    numbers = (int, float)
    if (isinstance(recorded, float) or isinstance(found, float)) and isinstance(found, numbers) \
            and isinstance(recorded, numbers) and not isinstance(found, bool) and not isinstance(recorded, bool):
        same = (math.isnan(found) and math.isnan(recorded)) or math.isclose(found, recorded, rel_tol=RTOL,
                                                                              abs_tol=ATOL)
        return [] if same else [f"{where}: {found!r} != {recorded!r}"]
    return [] if (type(found) is type(recorded) and found == recorded) else [f"{where}: {found!r} != {recorded!r}"]


def test_differences_sees_a_changed_string_integer_or_number_and_forgives_round_off() -> None:
    base = {"a": [1.0, 2.0, 6e-15], "n": 2, "s": "z_K", "ok": True}
    assert differences(base, base) == []
    assert differences({**base, "a": [1.0 + 1e-12, 2.0, -3e-15]}, base) == []
    assert differences({**base, "a": [1.0 + 1e-4, 2.0, 6e-15]}, base) == ["/a[0]: 1.0001 != 1.0"]
    assert differences({**base, "n": 3}, base) == ["/n: 3 != 2"]
    assert differences({**base, "s": "z_W"}, base) == ["/s: 'z_W' != 'z_K'"]
    assert differences({**base, "ok": False}, base) == ["/ok: False != True"]
    assert differences({**base, "a": [1.0, 2.0]}, base) == ["/a: length 2 != 3"]


def test_the_demo_s_lpv_files_are_the_recorded_ones(tmp_path: Path) -> None:
    raw = yaml.safe_load((ROOT / "configs" / "demo.yaml").read_text())
    raw.update(data=str((ROOT / "configs" / raw["data"]).resolve()), output=str(tmp_path / "run"))
    (tmp_path / "demo.yaml").write_text(yaml.safe_dump(raw, sort_keys=False))
    subprocess.run([sys.executable, "-m", "svgpipe", "run", str(tmp_path / "demo.yaml"), "--until", "lpv", "-q"],
                   check=True, cwd=ROOT)
    recorded, found = json.loads(RECORD.read_text()), digests(tmp_path / "run")
    files = [k for k in recorded if k not in ("inputs", "environment", "numbers")]
    if found["environment"] == recorded["environment"]:
        assert found["inputs"] == recorded["inputs"], (
            "the lpv stage's inputs changed (an earlier stage's output): its files are expected to change; check "
            "the new selection and write the record again (module docstring)")
        changed = [k for k in files if found[k] != recorded[k]]
        assert not changed, f"the demo's lpv files changed: {changed}"
    else:
        other = {k: (v, found["environment"].get(k)) for k, v in recorded["environment"].items()
                 if found["environment"].get(k) != v}
        diff = differences(found["numbers"], recorded["numbers"])
        assert not diff, (f"the demo's lpv files differ from the record beyond round-off (environment differs from "
                          f"the record's: {other}): {diff[:10]}")


if __name__ == "__main__":
    RECORD.write_text(json.dumps(digests(Path(sys.argv[1])), indent=1, sort_keys=True) + "\n")
    print(f"wrote {RECORD}")
