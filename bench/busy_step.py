"""The MPC step with every core but one busy and BLAS free to use every core (no OPENBLAS_NUM_THREADS): what a
controller called by one rank of a parallel CFD solver sees while the other ranks spin in their loops.

Run as a child of ``bench_control`` (``python -m bench.busy_step SECONDS``) with OPENBLAS_NUM_THREADS and
OMP_NUM_THREADS removed from its environment: it starts ``os.cpu_count() - 1`` busy-loop processes (each stops by
itself after SECONDS + 5 s, and is killed at the end), runs the MPC in closed loop on upward gusts (k = 0.4 and
1.0) with its single-threaded step (ours) and with the limiter switched off (today's path before issue 28), and
prints the step times (us; ours also as thread CPU time) and the load average as JSON. On a machine loaded beyond
its cores (load > cores: other users' processes besides the busy loops) the wall-clock p99 is set by the OS
scheduler's time slices, not by the step: compare it with the CPU-time p99.
"""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys
import time

BUSY = "import time\nend = time.time() + {seconds}\nwhile time.time() < end:\n    pass\n"


def busy_processes(n: int, seconds: float) -> list[subprocess.Popen]:
    """n busy-loop processes, each ending by itself after ``seconds``."""
    return [subprocess.Popen([sys.executable, "-c", BUSY.format(seconds=seconds)]) for _ in range(n)]


def step_times(limited: bool, seconds: float, cpu: list[float] | None = None) -> list[float]:
    """Wall times (us) of the MPC's steps on k = 0.4 and 1.0 gusts, within about ``seconds``; their thread CPU
    times (us) appended to ``cpu`` (what the step costs without the time the OS gave the core to others)."""
    from svgpipe.control.closed_loop import GustSpec, simulate_closed_loop
    from svgpipe.control.mpc import MpcController
    from svgpipe.control.plant import CoupledPlant
    from svgpipe.control.svg import SvgSubsystem
    from svgpipe.models.controller_file import ControllerSettings
    from svgpipe.synth.paper_models import paper_eq14_model
    from svgpipe.synth.svg_truth import paper_like_svg_truth
    from svgpipe.synth.truth import SVG_SCHEDULING_FILTER

    gust_model = paper_eq14_model()
    svg = SvgSubsystem(paper_like_svg_truth(), SVG_SCHEDULING_FILTER, gust_model.reference)
    s = ControllerSettings()
    plant = CoupledPlant(gust_model, svg, s.dt)
    out: list[float] = []
    end = time.perf_counter() + seconds
    for k in (0.4, 1.0):
        ctrl = MpcController(gust_model, svg, s)
        if not limited:
            ctrl._threads = contextlib.nullcontext()  # type: ignore[assignment]
        simulate_closed_loop(ctrl, plant, GustSpec(k, 1, t0=0.3, tail=0.5))
        out += [t * 1e6 for t in ctrl.stats.step_times]
        if cpu is not None:
            cpu += [t * 1e6 for t in ctrl.stats.cpu_times]
        if time.perf_counter() > end:
            break
    return out


def main() -> None:
    seconds = float(sys.argv[1]) if len(sys.argv) > 1 else 6.0
    import numpy  # noqa: F401  -- load BLAS before the busy processes start (like a solver would have)
    from threadpoolctl import threadpool_info

    threads = max(i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas")
    busy = busy_processes(max(0, (os.cpu_count() or 1) - 1), seconds + 5.0)
    try:
        time.sleep(0.3)
        ours_cpu: list[float] = []
        ours = step_times(True, seconds / 2, ours_cpu)
        before = step_times(False, seconds / 2)
    finally:
        for p in busy:
            p.kill()
            p.wait()
    print(json.dumps({"ours": ours, "ours_cpu": ours_cpu, "unlimited": before, "busy": len(busy),
                      "blas_threads": threads, "load": os.getloadavg()}))


if __name__ == "__main__":
    main()
