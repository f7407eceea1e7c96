"""MPC step time: ours (condensed LTV QP built once, updated in place in OSQP) vs the same QP written the obvious
way with cvxpy (the problem re-assembled every step, solved by OSQP through cvxpy), same machine, same run.

Setup: the paper's Eq. 14 gust model and the paper-like SVG LPV truth as both design model and plant (nonlinear
structure), dt = 1 ms, default controller settings (10 ms prediction grid, 0.5 s horizon, knots every 2 grid
steps, 30 m preview), upward gusts k = 0.4 and 1.0 (t0 = 0.5 s, 1 s tail); BLAS on one thread. Step times are
wall clock (``perf_counter``), with the thread's CPU time alongside (the machine may be shared). cvxpy: the same
controller with its QP (same linearisation, cost and limits) rebuilt as a cvxpy problem each step, on a shorter
k = 1.0 run (front at 0.2 s, stopped when the gust has passed), timed against ours on the same run; then on 12
of its states both QPs are solved to 1e-9 and their plans compared (the same problem: they must agree).

    .venv/bin/python -m bench.bench_control
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
import warnings
from contextlib import contextmanager
from dataclasses import replace

import numpy as np

from bench.results import record
from svgpipe.control.closed_loop import GustSpec, simulate_closed_loop
from svgpipe.control.mpc import MpcController
from svgpipe.control.plant import CoupledPlant
from svgpipe.control.svg import SvgSubsystem
from svgpipe.ident.lpv.fit import single_threaded_blas
from svgpipe.models.controller_file import ControllerSettings, SolverSettings
from svgpipe.synth.paper_models import paper_eq14_model
from svgpipe.synth.svg_truth import paper_like_svg_truth
from svgpipe.synth.truth import SVG_SCHEDULING_FILTER


def cvxpy_plan(mpc: MpcController, z0, w0, x0, nominal, eps: float) -> np.ndarray | None:
    """The MPC's QP at one state written the obvious way in cvxpy (assembled from scratch), solved by OSQP."""
    import cvxpy as cp

    cqp, w = mpc.cqp, mpc.settings.weights
    theta0 = nominal[0]
    mpc._basis[:, -1] = cqp.e0 * theta0 - nominal[1:]
    y_bar, J = mpc.svg_pred.linearise(w0, x0, nominal, mpc._basis)
    GJ = mpc.wing.Gy @ J
    S, c = GJ[:, :-1], z0 + mpc.wing.Gy @ y_bar.ravel() + GJ[:, -1]
    v = cp.Variable(cqp.K)
    theta = cp.hstack([np.array([theta0]), cqp.E @ v + cqp.e0 * theta0])
    cost = (cp.sum(cp.multiply(cqp.wz, cp.square(c + S @ v))) + cqp.h * w.svg * cp.sum_squares(theta[1:])
            + cqp.h * w.svg_rate * cp.sum_squares(cp.diff(theta) / cqp.h))
    knots = cp.hstack([np.array([theta0]), v])
    prob = cp.Problem(cp.Minimize(cost), [v >= 0, v <= cqp.theta_max, cp.abs(cp.diff(knots)) <= cqp.rate_knot])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        prob.solve(solver=cp.OSQP, eps_abs=eps, eps_rel=eps, polish=False)
    return None if v.value is None else cqp.grid_angles(v.value, theta0)


class CvxpyMpc(MpcController):
    """The same MPC, its QP re-assembled in cvxpy at every step; keeps the QP arguments of each step."""

    def _qp(self, z0, w0, x0, nominal):
        self.calls.append((z0.copy(), w0.copy(), x0.copy(), nominal.copy()))
        plan = cvxpy_plan(self, z0, w0, x0, nominal, self.settings.solver.eps_abs)
        return (nominal, 0, False) if plan is None else (plan, 0, True)

    def reset(self) -> None:
        super().reset()
        self.calls = []


def busy_machine() -> None:
    """The step with every core but one busy and OPENBLAS_NUM_THREADS unset (:mod:`bench.busy_step`)."""
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")}
    out = subprocess.run([sys.executable, "-m", "bench.busy_step", "4"], env=env, capture_output=True, text=True,
                         check=True, timeout=120).stdout
    r = json.loads(out.strip().splitlines()[-1])
    ours, before = np.asarray(r["ours"]), np.asarray(r["unlimited"])
    where = f"{r['busy']} busy-loop processes on {os.cpu_count()} cores, BLAS {r['blas_threads']} threads by default"
    record("control_mpc_step_busy_median", float(np.median(ours)), "us", baseline=float(np.median(before)),
           baseline_name="BLAS threads not limited in step",
           note=f"{len(ours)} steps; {where}; target < 1000 us")
    cpu = np.asarray(r.get("ours_cpu") or [np.nan])
    where += f"; load {r['load'][0]:.1f}" if "load" in r else ""
    record("control_mpc_step_busy_p99", float(np.percentile(ours, 99)), "us",
           baseline=float(np.percentile(before, 99)), baseline_name="BLAS threads not limited in step",
           note=f"max {ours.max():.0f} us; thread CPU time median {np.median(cpu):.0f} us, p99 "
                f"{np.percentile(cpu, 99):.0f} us; {where}; target < 5000 us")


STUDY_RECORDS = 2 * 2 * 5
"""the turbulence study of issue 28 (bench/turbulence_study.py): 2 plants x 2 intensities x 5 seeds"""
STUDY_ROBUST_RUNS = (10 * 5, 10 * 5 * 2)
"""its robustness part: 10 plant changes x 5 seeds, (open-loop runs, MPC runs: no and perfect preview)"""
STUDY_DURATION = 60.0


def turbulence_evaluation(gust_model, svg, s: ControllerSettings) -> None:
    """Wall time per simulated second of each run of one turbulence record (the study's unit of work: open loop,
    LQR, MPC without, with perfect and with sensed preview, :func:`svgpipe.control.turbulence_study.turbulence_jobs`)
    at dt 1 ms and 5 ms, and what the full study (5 seeds x 60 s, 2 plants, 2 intensities, the robustness runs)
    costs at each on one core, extrapolated from their CPU times (the wall times are the load's too)."""
    from svgpipe.control.campaign import Campaign, make_controller
    from svgpipe.control.disturbance import TurbulenceSpec
    from svgpipe.control.turbulence_study import turbulence_jobs
    from svgpipe.models.controller_file import PreviewSettings
    from svgpipe.physics.turbulence import turbulence_parameters

    sigma, length = turbulence_parameters("moderate", altitude=150.0)
    spec = TurbulenceSpec("von-karman", sigma, length, duration=2.0, seed=0, ramp=0.5, warmup=1.0)
    sensor = (PreviewSettings(noise_std=0.5, delay=0.05, bandwidth=10.0, seed=1),)
    per_s: dict[float, dict[str, float]] = {}
    cpu_s: dict[float, dict[str, float]] = {}  # CPU time: the estimate on one core, whatever else runs
    for dt in (1e-3, 5e-3):
        sd = replace(s, dt=dt)
        c = Campaign(sd, gust_model, svg, gust_model, svg)
        plant = CoupledPlant(gust_model, svg, dt)
        per_s[dt], cpu_s[dt] = {}, {}
        for name, variant, settings in turbulence_jobs(sd, ("open-loop", "lqr", "mpc"), sensor):
            ctrl, _ = make_controller(name, settings, (c.design_gust, c.design_svg), (c.plant_gust, c.plant_svg))
            t0, c0 = time.perf_counter(), time.process_time()
            simulate_closed_loop(ctrl, plant, spec)
            per_s[dt][f"{name}:{variant}"] = (time.perf_counter() - t0) / spec.duration
            cpu_s[dt][f"{name}:{variant}"] = (time.process_time() - c0) / spec.duration
    load = f"load {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores"
    for dt, runs in per_s.items():
        ol = runs["open-loop:"]
        mpc = [v for k, v in runs.items() if k.startswith("mpc:")]
        cpu = cpu_s[dt]
        record_s = sum(cpu.values()) * STUDY_DURATION
        robust = (STUDY_ROBUST_RUNS[0] * cpu["open-loop:"]
                  + STUDY_ROBUST_RUNS[1] * float(np.mean([cpu["mpc:no-preview"], cpu["mpc:perfect"]]))) * STUDY_DURATION
        detail = ", ".join(f"{k.rstrip(':')} {1e3 * v:.0f}" for k, v in runs.items())
        record(f"control_turbulence_eval_per_s_dt{1e3 * dt:g}ms", float(np.mean(mpc)), "s",
               baseline=ol, baseline_name="open loop",
               note=f"wall time per simulated second, mean of the MPC runs (no, perfect, sensed preview), moderate "
                    f"von Karman; ms per simulated s: {detail}; {load}")
        total_min = (STUDY_RECORDS * record_s + robust) / 60
        record(f"control_turbulence_study_estimate_dt{1e3 * dt:g}ms", total_min, "min",
               note=f"the full study of bench/turbulence_study.py on one core (CPU time) extrapolated: {STUDY_RECORDS} "
                    f"records x {record_s:.0f} s + robustness {robust:.0f} s; {load}")


@contextmanager
def previous_closed_loop_path():
    """The closed-loop path before issue 28's speed-up (stop 37): the stepping plant's LPV step by the batch
    ``lpv_step_maps`` one step at a time, OSQP through its public ``update``/``warm_start``/``solve``, the MPC's
    gust-grid indices rebuilt every period."""
    from svgpipe.control.svg import MagnusStep
    from svgpipe.physics.lpv import lpv_step_maps

    call, setup, grid = MagnusStep.__call__, MpcController._setup_qp, MpcController._grid_plan

    def batch_step(self, s0, s1):
        ss = np.stack([s0, s1])
        Phi, g = lpv_step_maps(self.m, self._t, ss[:, :-1], ss[:, -1])
        return Phi[0], g[0]

    def public_osqp(self, settings):
        setup(self, settings)
        self._direct = None

    def uncached(self, n):
        self._plans.clear()
        return grid(self, n)

    MagnusStep.__call__, MpcController._setup_qp, MpcController._grid_plan = batch_step, public_osqp, uncached
    try:
        yield
    finally:
        MagnusStep.__call__, MpcController._setup_qp, MpcController._grid_plan = call, setup, grid


def closed_loop_record(gust_model, svg, s: ControllerSettings, duration: float = 4.0) -> None:
    """CPU time of one record of the robustness study (open loop, MPC without and with perfect preview, on the
    ``all-low`` plant: every plant change and measurement noise; severe von Karman, dt 5 ms): ours vs the
    previous path (:func:`previous_closed_loop_path`), alternated twice in the same run (best of each), and the
    two records' metrics compared (they must be equal: the fast path is bit-identical)."""
    from svgpipe.control.campaign import Campaign
    from svgpipe.control.disturbance import TurbulenceSpec
    from svgpipe.control.robustness import PERTURBATIONS, perturbed
    from svgpipe.control.turbulence_study import run_turbulence
    from svgpipe.physics.turbulence import turbulence_parameters

    sd = replace(s, dt=5e-3)
    pg, ps, noise = perturbed(gust_model, svg, next(p for p in PERTURBATIONS if p.name == "all-low"))
    c = Campaign(sd, gust_model, svg, pg, ps)
    sigma, length = turbulence_parameters("severe", altitude=150.0)
    spec = TurbulenceSpec("von-karman", sigma, length, duration=duration, seed=1, name="severe")

    def fly() -> tuple[float, list[dict]]:
        c0 = time.process_time()
        runs = run_turbulence(c, spec, (), controllers=("open-loop", "mpc"), noise=(noise, 1))
        return time.process_time() - c0, [r.metrics for r in runs]

    fly()  # imports and caches (the turbulence record, the solvers) out of the timing
    ours, previous, worst = [], [], 0.0
    for _ in range(2):
        t, m_ours = fly()
        ours.append(t)
        with previous_closed_loop_path():
            t, m_prev = fly()
        previous.append(t)
        for a, b in zip(m_ours, m_prev, strict=True):
            for k, v in a.items():
                if isinstance(v, float) and not k.startswith("step_time") and np.isfinite(v):
                    worst = max(worst, abs(v - b[k]) / max(abs(b[k]), 1e-300))
    load = os.getloadavg()
    record("control_turbulence_record_cpu_dt5ms", min(ours), "s", baseline=min(previous),
           baseline_name="previous path (batch LPV step per plant step, OSQP's public calls)",
           note=f"CPU time of one {duration:g} s record (open loop + 2 MPC runs, all-low plant, severe, dt 5 ms), "
                f"best of 2 alternated; ratio previous / ours {min(previous) / min(ours):.2f}; metrics' largest "
                f"relative difference {worst:.1g} (bit-identical: 0); load {load[0]:.1f} {load[1]:.1f} on "
                f"{os.cpu_count()} cores")


def main() -> None:
    closed_loop_record(paper_eq14_model(), SvgSubsystem(paper_like_svg_truth(), SVG_SCHEDULING_FILTER,
                                                        paper_eq14_model().reference), ControllerSettings())
    busy_machine()
    gust_model = paper_eq14_model()
    svg = SvgSubsystem(paper_like_svg_truth(), SVG_SCHEDULING_FILTER, gust_model.reference)
    s = ControllerSettings()
    plant = CoupledPlant(gust_model, svg, s.dt)
    wall, cpu, iters = [], [], []
    turbulence_evaluation(gust_model, svg, s)
    with single_threaded_blas():
        for k in (0.4, 1.0):
            ctrl = MpcController(gust_model, svg, s)
            simulate_closed_loop(ctrl, plant, GustSpec(k, 1))
            wall += ctrl.stats.step_times
            cpu += ctrl.stats.cpu_times
            iters += ctrl.stats.iterations
        short = GustSpec(1.0, 1, t0=0.2, tail=1e-9)
        ours = MpcController(gust_model, svg, s)
        simulate_closed_loop(ours, plant, short)
        cx = CvxpyMpc(gust_model, svg, s)
        t0 = time.perf_counter()
        simulate_closed_loop(cx, plant, short)
        cx_wall = time.perf_counter() - t0
        tight = MpcController(gust_model, svg, replace(s, solver=SolverSettings(1e-9, 1e-9, 20000)))
        diffs = []
        for args in cx.calls[:: max(1, len(cx.calls) // 12)]:
            mine, _, _ = tight._qp(*args)
            theirs = cvxpy_plan(tight, *args, eps=1e-9)
            diffs.append(float(np.max(np.abs(mine - theirs))))
    t, c = np.asarray(wall) * 1e6, np.asarray(cpu) * 1e6
    record("control_mpc_step_median", float(np.median(t)), "us",
           note=f"{len(t)} steps (k = 0.4, 1.0 up, 30 m preview, dt 1 ms); CPU time median {np.median(c):.0f} us; "
                f"QP iterations mean {np.mean(iters):.1f}; target < 1000 us")
    record("control_mpc_step_p99", float(np.percentile(t, 99)), "us",
           note=f"max {t.max():.0f} us; CPU time p99 {np.percentile(c, 99):.0f} us, max {c.max():.0f} us; "
                "target < 5000 us on one core")
    ours_t, cx_t = np.asarray(ours.stats.step_times) * 1e6, np.asarray(cx.stats.step_times) * 1e6
    record("control_mpc_step_vs_cvxpy", float(np.median(ours_t)), "us", baseline=float(np.median(cx_t)),
           baseline_name="cvxpy, re-assembled every step",
           note=f"median over {len(cx_t)} steps of a k = 1.0 run (cvxpy run {cx_wall:.1f} s); on {len(diffs)} of its "
                f"states the two QPs' plans (to 1e-9) differ by at most {np.degrees(max(diffs)):.2g} deg")


if __name__ == "__main__":
    main()
