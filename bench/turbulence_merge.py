"""Merge pieces of the turbulence study (``bench/turbulence_study.py --out PIECE.json``, run in parallel or one
after another) into one study file: ``python -m bench.turbulence_merge STUDY.json PIECE.json ...``.

Rows of each part (``turbulence``, ``robustness``) are appended unless STUDY.json already holds a row of the same
record and run (plant or plant change, intensity, seed, dt, controller, variant: the first one is kept, a
duplicate whose ratios differ is reported, and an equal one adds the metrics the kept row lacks); each piece's
settings go under ``settings[part][PIECE file name]`` with the number of rows it added.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

KEY = ("plant", "case", "intensity", "seed", "dt", "controller", "variant")


def row_key(r: dict) -> tuple:
    return tuple(r.get(k) for k in KEY)


def same(a: object, b: object) -> bool:
    """Equal, NaN equal to NaN (a ratio to a zero open-loop value)."""
    return a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b))


def merge(study: dict, piece: dict, name: str) -> list[str]:
    """Add ``piece``'s rows and settings to ``study`` in place; returns notes on duplicates that differ."""
    notes = []
    for part in ("turbulence", "robustness"):
        if part not in piece:
            continue
        rows = study.setdefault(part, [])
        have = {row_key(r): r for r in rows}
        added = 0
        for r in piece[part]:
            old = have.get(row_key(r))
            if old is None:
                rows.append(r)
                have[row_key(r)] = r
                added += 1
            elif any(not same(old.get(k), v) for k, v in r.items() if k.endswith("_ratio") and k in old):
                notes.append(f"{name}: {row_key(r)} differs from the row kept")
            else:  # the same run again: keep the metrics the kept row lacks (e.g. peak_dCL_up/down, stop 36 on)
                extra = {k: v for k, v in r.items() if k not in old}
                old.update(extra)
                notes += [f"{name}: {row_key(r)} equal to the row kept; added {', '.join(extra)}"] if extra else []
        kept = study.setdefault("settings", {}).setdefault(part, {})
        if added or name not in kept:  # a piece merged again adds nothing and keeps its first entry
            kept[name] = {**piece.get("settings", {}).get(part, {}), "rows_added": added}
    return notes


def main() -> None:
    ap = argparse.ArgumentParser(prog="python -m bench.turbulence_merge", description=__doc__.split("\n\n")[0])
    ap.add_argument("study", type=Path, help="the study file, written (created if it does not exist)")
    ap.add_argument("pieces", type=Path, nargs="+", help="pieces written by bench/turbulence_study.py --out")
    args = ap.parse_args()
    out = args.study
    study = json.loads(out.read_text()) if out.exists() else {}
    for p in args.pieces:
        for note in merge(study, json.loads(p.read_text()), p.name):
            print(note)
    out.write_text(json.dumps(study, indent=1) + "\n")
    for part in ("turbulence", "robustness"):
        if part in study:
            print(f"{out}: {part}: {len(study[part])} rows")


if __name__ == "__main__":
    main()
