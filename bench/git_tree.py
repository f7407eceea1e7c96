"""A folder of this repository's files at an earlier commit (``git archive``), for the benchmarks that run
today's path against a previous one in the same run."""

from __future__ import annotations

import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def commit_tree(commit: str, tree: Path, paths: tuple[str, ...] = ("svgpipe",)) -> bool:
    """Extract ``paths`` at ``commit`` into the folder ``tree`` (made if missing); False, with nothing written, when
    this checkout lacks the commit (a source archive, a shallow clone)."""
    archive = subprocess.run(["git", "archive", commit, *paths], cwd=ROOT, capture_output=True)
    if archive.returncode != 0:
        return False
    tree.mkdir(parents=True, exist_ok=True)
    subprocess.run(["tar", "-x", "-C", str(tree)], input=archive.stdout, check=True)
    return True
