"""Re-apply mutmut's survivors one by one against test files written since the run (docs/MUTANTS.md's triage).

    .venv/bin/python tools/reapply_survivors.py runs/mutants/control.svg.survivors.txt \\
        --tests tests/control/test_svg_definitions.py [--ids 12 13 40] [--timeout 180] [--tree /tmp/chk]

Each mutant's diff (as ``tools/mutants.py`` saved it from ``mutmut show``) is applied with ``patch`` to a scratch
copy of the package and the tests (``--tree``, made fresh from this checkout), the test files are run (``pytest -x``,
no xdist, no cache), and the copy is restored with ``patch -R``. A mutant is *killed* when the tests fail,
*killed (timeout)* when they run past ``--timeout`` s (an infinite loop), *survived* when they pass, and *skip* when
its diff no longer applies (the line changed since the run: a mutmut rerun must cover it). One line per mutant.

Not part of CI or ``make mutants``: a tool for the person triaging survivors. It never touches this checkout.
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PYTEST = ("-x", "-q", "-p", "no:xdist", "-p", "no:cacheprovider", "-m", "not slow", "--no-header")


def complete_last_hunk(diff: str) -> str:
    """The diff with its last hunk's line counts made those of its body: the survivors file is written stripped
    (``tools/mutants.py``), which drops trailing empty context lines (mutmut's diff of a file's last line counts
    one past the end), and ``patch`` refuses a hunk shorter than its header says."""
    lines = diff.rstrip("\n").split("\n")
    heads = [i for i, line in enumerate(lines) if line.startswith("@@")]
    m = re.match(r"@@ -(\d+)(?:,\d+)? \+(\d+)(?:,\d+)? @@(.*)$", lines[heads[-1]]) if heads else None
    if m is None:
        return diff
    body = lines[heads[-1] + 1:]
    old = sum(1 for line in body if not line.startswith("+"))
    new = sum(1 for line in body if not line.startswith("-"))
    lines[heads[-1]] = f"@@ -{m.group(1)},{old} +{m.group(2)},{new} @@{m.group(3)}"
    return "\n".join(lines) + "\n"


def read_survivors(path: Path) -> dict[int, str]:
    """Mutant id -> its unified diff, from a ``*.survivors.txt`` file."""
    parts = re.split(r"^# mutant (\d+)\n", path.read_text(), flags=re.M)
    return {int(parts[i]): complete_last_hunk(parts[i + 1].strip() + "\n") for i in range(1, len(parts) - 1, 2)}


def fresh_tree(tree: Path) -> None:
    """A scratch copy of svgpipe/, tests/, pipelines/, configs/ and pyproject.toml (the tests import svgpipe from the
    cwd; end-to-end tests read the pipelines and configs beside it)."""
    if tree.exists():
        shutil.rmtree(tree)
    tree.mkdir(parents=True)
    for name in ("svgpipe", "tests", "pipelines", "configs"):
        if (ROOT / name).is_dir():
            shutil.copytree(ROOT / name, tree / name, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy2(ROOT / "pyproject.toml", tree / "pyproject.toml")


def _patch(tree: Path, diff: str, *reverse: str) -> bool:
    with tempfile.NamedTemporaryFile("w", suffix=".diff", delete=False) as f:
        f.write(diff)
    rc = subprocess.run(["patch", "-p0", "--silent", "--no-backup-if-mismatch", "-r", "-", *reverse, "-i", f.name],
                        cwd=tree, capture_output=True).returncode
    Path(f.name).unlink()
    return rc == 0


def verdict(tree: Path, tests: list[str], timeout: float) -> str:
    """killed / killed (timeout) / survived for the mutant applied in ``tree``."""
    env = {"PYTHONDONTWRITEBYTECODE": "1", "PATH": "/usr/bin:/bin"}
    try:
        rc = subprocess.run([sys.executable, "-m", "pytest", *PYTEST, *tests], cwd=tree, env=env,
                            capture_output=True, timeout=timeout).returncode
    except subprocess.TimeoutExpired:
        return "killed (timeout)"
    return "survived" if rc == 0 else "killed"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("survivors", type=Path)
    ap.add_argument("--tests", nargs="+", required=True)
    ap.add_argument("--ids", nargs="*", type=int, help="only these mutants (default: every survivor in the file)")
    ap.add_argument("--timeout", type=float, default=180.0)
    ap.add_argument("--tree", type=Path, default=Path(tempfile.gettempdir()) / "svgpipe-reapply")
    args = ap.parse_args(argv)
    diffs = read_survivors(args.survivors)
    ids = args.ids or sorted(diffs)
    fresh_tree(args.tree)
    if verdict(args.tree, args.tests, args.timeout) != "survived":  # every mutant would count as killed
        print(f"the tests fail without a mutant in {args.tree}: fix them (or the scratch copy) first", file=sys.stderr)
        return 1
    tally: dict[str, int] = {}
    for i in ids:
        diff = diffs[i]
        if not _patch(args.tree, diff):
            result = "skip (no longer applies)"
        else:
            try:
                result = verdict(args.tree, args.tests, args.timeout)
            finally:
                if not _patch(args.tree, diff, "-R"):
                    fresh_tree(args.tree)  # never test the next mutant on top of this one
        tally[result.split()[0]] = tally.get(result.split()[0], 0) + 1
        first = next((ln for ln in diff.splitlines() if ln.startswith("+") and not ln.startswith("+++")), "")
        print(f"{i:5d} {result:25s} {first[:100]}", flush=True)
    print(", ".join(f"{k} {v}" for k, v in sorted(tally.items())))
    return 0


if __name__ == "__main__":
    sys.exit(main())
