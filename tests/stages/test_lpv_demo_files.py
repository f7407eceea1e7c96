"""The ``lpv`` stage's exported files for the demo dataset (``configs/demo.yaml``: data/demo, the default search on
``processes:2``) are the ones recorded in ``tests/support/demo_lpv_files.json``: the two LPV model files (their
``provenance`` aside), ``lpv.json`` and the five Parquet tables, each by a SHA-256 of its content. A change of the
search's speed (issue 32: how its pieces are scheduled, batched or sent to other processes) must leave them as they
are, byte for byte.

The record holds the hashes of the stage's inputs too (the model files' ``provenance.data_hashes``): if an earlier
stage's output changed (another default of sindy-grid, say), the lpv files are expected to change, and the test says
so; then the record is written again from a demo run whose selection was checked by hand::

    PYTHONPATH=$PWD python tests/stages/test_lpv_demo_files.py runs/demo    # after `svgpipe run configs/demo.yaml`
"""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from pathlib import Path

import pandas as pd
import yaml

ROOT = Path(__file__).resolve().parents[2]
RECORD = ROOT / "tests" / "support" / "demo_lpv_files.json"
TABLES = ("sweep", "selection", "predictions", "frozen", "frozen_signals")


def _digest(obj: object) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True).encode()).hexdigest()


def digests(run: Path) -> dict:
    """The hashes of a run's lpv files (module docstring) and of the lpv stage's inputs."""
    out: dict = {}
    for name in ("min_aic", "overfit"):
        model = json.loads((run / "models" / f"svg_lpv_{name}.json").read_text())
        out["inputs"] = model["provenance"]["data_hashes"]
        out[f"svg_lpv_{name}.json"] = _digest({k: v for k, v in model.items() if k != "provenance"})
    art = run / "artifacts" / "lpv"
    out["lpv.json"] = _digest(json.loads((art / "lpv.json").read_text()))
    for table in TABLES:
        frame = pd.read_parquet(art / f"{table}.parquet")
        content = pd.util.hash_pandas_object(frame, index=True).to_numpy().tobytes()
        out[f"{table}.parquet"] = hashlib.sha256(content + repr(list(frame.columns)).encode()).hexdigest()
    return out


def test_the_demo_s_lpv_files_are_the_recorded_ones(tmp_path: Path) -> None:
    raw = yaml.safe_load((ROOT / "configs" / "demo.yaml").read_text())
    raw.update(data=str((ROOT / "configs" / raw["data"]).resolve()), output=str(tmp_path / "run"))
    (tmp_path / "demo.yaml").write_text(yaml.safe_dump(raw, sort_keys=False))
    subprocess.run([sys.executable, "-m", "svgpipe", "run", str(tmp_path / "demo.yaml"), "--until", "lpv", "-q"],
                   check=True, cwd=ROOT)
    recorded, found = json.loads(RECORD.read_text()), digests(tmp_path / "run")
    assert found["inputs"] == recorded["inputs"], (
        "the lpv stage's inputs changed (an earlier stage's output): its files are expected to change; check the "
        "new selection and write the record again (module docstring)")
    changed = [k for k in recorded if found[k] != recorded[k]]
    assert not changed, f"the demo's lpv files changed: {changed}"


if __name__ == "__main__":
    RECORD.write_text(json.dumps(digests(Path(sys.argv[1])), indent=1, sort_keys=True) + "\n")
    print(f"wrote {RECORD}")
