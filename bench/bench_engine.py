"""Engine overhead: the wall time of a no-op rerun of the demo config (every stage cached).

Target (issue 2): under 1 s on 2 cores, interpreter start-up included. For scale, the bare
start-up of ``svgpipe --help`` is recorded beside it.
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import time
from pathlib import Path

from bench.results import record

ROOT = Path(__file__).resolve().parents[1]
SVGPIPE = [sys.executable, "-m", "svgpipe.cli"]


def _time(cmd: list[str], repeat: int = 5) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    config = ROOT / "configs" / "demo.yaml"
    subprocess.run([*SVGPIPE, "run", str(config), "--quiet"], cwd=ROOT, check=True)  # make sure all is cached
    noop = _time([*SVGPIPE, "run", str(config), "--quiet"])
    startup = _time([*SVGPIPE, "--help"])
    record("engine.noop_rerun_demo", noop, "s", note="median of 5, all stages cached, incl. interpreter start-up")
    record("engine.cli_startup", startup, "s", note="svgpipe --help, for scale")


if __name__ == "__main__":
    main()
