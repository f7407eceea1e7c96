"""LPV (Eq. 18) simulation and output-error fit on a demo-size SVG dataset, against the fit before issue 14.

Dataset: ``paper_like_svg_truth`` driven by the demo's four SVG schedules (``synth.design.paper_design``: slow
and fast 90 deg, a 45 deg step, a 60 deg ramp; dt = 1 ms, noise 5e-4 on the residual loads), decimated by 4
and with the 45 deg step held out, as the ``lpv`` stage fits it (3 training cases, ~1400 samples). Figures:
- one LPV simulation of one case: ours (4th-order Magnus + own batched expm + blocked scan) vs solve_ivp
  (DOP853, rtol 1e-10, p and u interpolated linearly), with the deviation;
- the two kernels against their library / naive versions: batched expm vs scipy.linalg.expm on the stack,
  the blocked scan vs a Python loop;
- one residual evaluation of the fit (all cases) vs the naive residual (solve_ivp per case);
- ``fit_lpv`` with 2 and 3 states against today's fit on the same data in the same run: the code of commit
  ``BASELINE_COMMIT`` (finite-difference Jacobians, one simulation per case), loaded from git, median of
  ``--repeat`` runs for 2 states, one run for 3; the wall-time ratio (and in the note the CPU-time ratio, which
  the load of a shared machine disturbs less), both fits' evaluations, and the largest difference of their
  held-out predictions (the same optimum within fit tolerance);
- with ``--selection``: ``select_lpv_records`` over all candidate signals and 1..3 states (the new search);
- the whole ``lpv`` stage on the demo's artifacts (``svgpipe run configs/demo.yaml --until lti`` into a temporary
  folder): today's stage (the code of ``STAGE_BASELINE_COMMIT``, extracted by ``git archive`` and imported in a
  subprocess with its own svgpipe) with the demo's lpv section of that commit (states 2, sweep 1..4) against ours
  with ``scheduling: paper, states: 2`` (the same model), each in a fresh subprocess, interleaved, median of
  ``--stage-repeat`` (default 1); wall and CPU time of the stage call only (no imports), its parts, the largest
  difference of the exported matrices and validation errors; and ours with the defaults (``scheduling: auto,
  states: auto``);
- the default search with its pieces on a process pool of 2 against the serial search of ``SEARCH_BASELINE_COMMIT``
  (``lpv_stage_demo_auto_parallel``, issue 32), with the check that both export the same matrices; in the same
  interleaved runs the stage of ``SPEED_BASELINE_COMMIT`` on the same pool (``lpv_stage_demo_auto_speed``: the fit's
  regrouped kernels, same exported bytes);
- with ``--serial-cpu`` (not in ``make bench``: two more stage runs of ~20 s CPU each): the default search in
  the stage's process (no pool) against the same at ``REPEAT_BASELINE_COMMIT``, the commit before the stage
  stopped repeating computations (``lpv_stage_demo_auto_serial_cpu``: CPU time, the load disturbs it less than
  wall time), with the check that both export the same matrices and validation errors;
- with ``--jobs``: the default search on a pool of 2 with the pieces of every (input, state count) under way (fits,
  predicted costs, backward paths) sent together, against ``JOBS_BASELINE_COMMIT`` (one work item per input and
  state count): wall and CPU time and how busy the two cores were (``lpv_stage_demo_auto_jobs``).

    .venv/bin/python -m bench.bench_lpv [--dt 1e-3] [--repeat 3] [--stage-repeat 1] [--selection] [--no-stage]
    .venv/bin/python -m bench.bench_lpv --stage-only      # just the stage comparison
    .venv/bin/python -m bench.bench_lpv --stage-only --no-stage --truths all   # issue 27's truths only
    .venv/bin/python -m bench.bench_lpv --stage-only --parallel-only --truths none   # issue 32's figure only
    .venv/bin/python -m bench.bench_lpv --stage-only --no-stage --serial-cpu --truths none   # the CPU cut only
    .venv/bin/python -m bench.bench_lpv --stage-only --no-stage --jobs --truths none   # the search's pieces on the pool

With ``--truths`` (default ``d``): the whole stage with its defaults on issue 27's truths (``_truths``).
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import scipy.linalg
from scipy.integrate import solve_ivp

from bench.git_tree import commit_tree
from bench.results import record
from svgpipe.physics.indicial import kuessner_filter
from svgpipe.physics.lpv import affine_recurrence, batched_expm, simulate_lpv
from svgpipe.physics.reference import Reference
from svgpipe.synth.design import paper_design
from svgpipe.synth.svg_truth import paper_like_svg_truth

BASELINE_COMMIT = "acd1851"
"""The last commit before the exact Jacobians and the stacked simulation (issue 14 / 17)."""
STAGE_BASELINE_COMMIT = "c501223"
"""The last commit before the stage was wired to the selection (its lpv stage and ident code: "today")."""
SEARCH_BASELINE_COMMIT = "456c6e4"
"""The last commit before the LPV search went through the executor (issue 32): its stage is the serial search."""
REPEAT_BASELINE_COMMIT = "d89939c"
"""The last commit before the lpv stage computed once what it repeated (the output solve, the sensitivities of
the group importance, the penalty, the found models' simulations of the early stop and scores, the Kuessner
filter): its stage exports the same files."""
SPEED_BASELINE_COMMIT = "bd75241"
"""The last commit before the LPV fit's kernels were regrouped (issue 32: fewer BLAS calls per sample, freed memory
kept): its stage, on the same pool, must export the same bytes."""
JOBS_BASELINE_COMMIT = "6457eeb"
"""The last commit before the LPV search sent its fits, predicted costs and backward paths to the executor piece by
piece (issue 32: one work item per (input, state count) before): its stage, on the same pool, must export the same
bytes."""
STAGE_BASELINE_PARAMS = {"states": 2, "sweep": [1, 2, 3, 4], "holdout": ["svg_step45"]}
"""configs/demo.yaml's lpv section at ``STAGE_BASELINE_COMMIT``."""
HELD_OUT = "svg_step45"
DECIMATE = 4
ROOT = Path(__file__).resolve().parent.parent


def _best_of(fn, repeat: int = 5) -> float:
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _load(name: str, source: str) -> ModuleType:
    path = Path(tempfile.mkdtemp(prefix="bench_lpv_")) / f"{name}.py"
    path.write_text(source)
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def _today_layout(source: str) -> str:
    """An earlier commit's ident module with its other svgpipe imports moved to today's layout (issue 29's
    ``tools/module_moves.json``, applied by ``tools/rewrite_imports.py``)."""
    tool = _load("bench_rewrite_imports", (ROOT / "tools" / "rewrite_imports.py").read_text())
    moves = tool.Moves.load(ROOT / "tools" / "module_moves.json")
    return tool.rewrite_python(source, ROOT / "svgpipe" / "ident" / "lpv_fit.py", moves)


def baseline_fit_module() -> ModuleType | None:
    """Today's ``svgpipe.ident.lpv.fit`` (with its ``svgpipe.physics.lpv``) from ``BASELINE_COMMIT``, or None
    outside a git checkout that has it."""
    try:
        def show(path: str) -> str:
            return subprocess.run(["git", "show", f"{BASELINE_COMMIT}:{path}"], cwd=ROOT, capture_output=True,
                                  text=True, check=True).stdout
        _load("bench_baseline_physics_lpv", show("svgpipe/physics/lpv.py"))
        fit_src = show("svgpipe/ident/lpv_fit.py").replace("from svgpipe.physics.lpv import",
                                                          "from bench_baseline_physics_lpv import")
        return _load("bench_baseline_lpv_fit", _today_layout(fit_src))
    except (OSError, subprocess.CalledProcessError):
        return None


def demo_cases(dt: float, noise: float = 5e-4) -> dict[str, tuple[np.ndarray, ...]]:
    """(t, p, u, y) per demo SVG schedule at full rate: the paper-like truth from rest, noisy outputs."""
    truth, ref = paper_like_svg_truth(), Reference()
    rng = np.random.default_rng(0)
    out = {}
    for case in paper_design().svg:
        t = np.arange(0.0, case.duration(ref.b, ref.u_inf) + dt / 2, dt)
        deg, rate = case.schedule.angle(t)
        p, _ = kuessner_filter(t, np.deg2rad(deg), ref, y_dot=np.deg2rad(rate))
        y, _ = simulate_lpv(truth, t, p, p)
        out[case.case_id] = (t, p, p.copy(), y + noise * rng.normal(size=y.shape))
    return out


def _solve_ivp_lpv(model, t, p, u):
    def rhs(tau, x):
        pk, uk = np.interp(tau, t, p), np.interp(tau, t, u)
        return (model.A0 + pk * model.A1) @ x + (model.B0[:, 0] + pk * model.B1[:, 0]) * uk

    sol = solve_ivp(rhs, (t[0], t[-1]), np.zeros(model.n_x), t_eval=t, method="DOP853", rtol=1e-10, atol=1e-13)
    x = sol.y.T
    return x @ model.C0.T + p[:, None] * (x @ model.C1.T) + u[:, None] @ model.D0.T + (p * u)[:, None] @ model.D1.T


def _kernels(cases: dict, load: str) -> None:
    from svgpipe.ident.lpv.core import single_threaded_blas  # here: _stage_worker also runs on an older svgpipe

    truth = paper_like_svg_truth()
    t, p, u, _ = cases["svg_step90"]
    n_t = len(t)
    with single_threaded_blas():
        t_ours = _best_of(lambda: simulate_lpv(truth, t, p, u))
        t0 = time.perf_counter()
        y_ref = _solve_ivp_lpv(truth, t, p, u)
        t_ivp = time.perf_counter() - t0
        dev = float(np.max(np.abs(simulate_lpv(truth, t, p, u)[0] - y_ref)) / np.max(np.abs(y_ref)))
        record("lpv_simulate_one_case", t_ours * 1e3, "ms", baseline=t_ivp * 1e3, baseline_name="solve_ivp DOP853",
               note=f"{n_t} samples, 2 states; max deviation {dev:.1e} of peak vs solve_ivp rtol 1e-10; {load}")
        rng = np.random.default_rng(0)
        M = rng.normal(size=(n_t, 3, 3)) * 0.04
        t_expm = _best_of(lambda: batched_expm(M))
        t_scipy = _best_of(lambda: scipy.linalg.expm(M), repeat=2)
        record("lpv_batched_expm", t_expm * 1e3, "ms", baseline=t_scipy * 1e3, baseline_name="scipy.linalg.expm",
               note=f"stack of {n_t} 3x3 matrices; {load}")
        Phi = np.eye(2) * 0.99 + 0.001 * rng.normal(size=(n_t, 2, 2))
        g = rng.normal(size=(n_t, 2))

        def loop():
            x = np.zeros((n_t + 1, 2))
            for k in range(n_t):
                x[k + 1] = Phi[k] @ x[k] + g[k]
            return x

        t_scan = _best_of(lambda: affine_recurrence(Phi, g, np.zeros(2)))
        t_loop = _best_of(loop, repeat=2)
        record("lpv_blocked_scan", t_scan * 1e3, "ms", baseline=t_loop * 1e3, baseline_name="python loop",
               note=f"x[k+1] = Phi[k] x[k] + g[k], {n_t} steps, 2 states; {load}")
        t_res = _best_of(lambda: [simulate_lpv(truth, *c[:3]) for c in cases.values()])
        t0 = time.perf_counter()
        for tt, pp, uu, _ in cases.values():
            _solve_ivp_lpv(truth, tt, pp, uu)
        t_res_ivp = time.perf_counter() - t0
        record("lpv_residual_all_cases", t_res * 1e3, "ms", baseline=t_res_ivp * 1e3,
               baseline_name="solve_ivp per case", note=f"{len(cases)} demo SVG cases at full rate; {load}")


def _fits(cases: dict, repeat: int, load: str) -> None:
    """Our fit_lpv against today's on the stage's data (3 training cases decimated by 4, 45 deg held out)."""
    from svgpipe.ident.lpv.fit import fit_lpv, predict_lpv  # here: _stage_worker also runs on an older svgpipe

    base = baseline_fit_module()
    train = [tuple(a[::DECIMATE] for a in c) for name, c in cases.items() if name != HELD_OUT]
    held = [cases[HELD_OUT]]
    desc = f"{len(train)} cases x {sum(len(c[0]) for c in train)} samples (demo schedules, 1 ms / {DECIMATE})"
    for n, runs in ((2, repeat), (3, 1)):
        ours, theirs, cpu_ours, cpu_theirs, fit_new, fit_old = [], [], [], [], None, None
        for _ in range(runs):  # interleaved, so that both see the same machine load
            t0, c0 = time.perf_counter(), time.process_time()
            fit_new = fit_lpv(train, n, max_nfev=400)
            ours.append(time.perf_counter() - t0)
            cpu_ours.append(time.process_time() - c0)
            if base is not None:
                t0, c0 = time.perf_counter(), time.process_time()
                fit_old = base.fit_lpv(train, n, max_nfev=400)
                theirs.append(time.perf_counter() - t0)
                cpu_theirs.append(time.process_time() - c0)
        assert fit_new is not None
        y_new, e_new = predict_lpv(fit_new, held)
        note = (f"{desc}; ours {fit_new.n_function_evals} residual + {fit_new.n_jacobian_evals} exact-Jacobian "
                f"evaluations, held-out NRMSE dCL {e_new[0, 0]:.2e} dCM {e_new[0, 1]:.2e}")
        if base is None or fit_old is None:
            record(f"lpv_fit_{n}_states", float(np.median(ours)), "s", note=note + f"; no baseline ({load})")
            continue
        y_old, _ = base.predict_lpv(fit_old, held)
        diff = float(np.max(np.abs(y_new[0] - y_old[0])) / np.max(np.abs(y_old[0])))
        note += (f"; today's fit ({BASELINE_COMMIT}) {fit_old.n_function_evals} evaluations (finite-difference "
                 f"Jacobians); held-out predictions differ by {diff:.1e} of peak, AIC {fit_new.aic:.3f} vs "
                 f"{fit_old.aic:.3f}; median of {runs}; CPU time {np.median(cpu_ours):.3f} s vs "
                 f"{np.median(cpu_theirs):.3f} s, ratio {np.median(cpu_theirs) / np.median(cpu_ours):.1f}x; {load}")
        record(f"lpv_fit_{n}_states", float(np.median(ours)), "s", baseline=float(np.median(theirs)),
               baseline_name=f"fit_lpv at {BASELINE_COMMIT}", note=note)


def _selection(cases: dict, load: str) -> None:
    from svgpipe.ident.lpv.library import SvgRecord
    from svgpipe.ident.lpv.select import SelectionOptions, select_lpv_records

    truth_records = []
    for case in paper_design().svg:
        if case.case_id != HELD_OUT:
            t, _, _, y = cases[case.case_id]
            truth_records.append(SvgRecord(t, y, np.deg2rad(case.schedule.angle(t)[0])))
    t0 = time.perf_counter()
    sel = select_lpv_records(truth_records, decimate=DECIMATE, options=SelectionOptions(states=(1, 2, 3)))
    elapsed = time.perf_counter() - t0
    record("lpv_selection_1_to_3_states", elapsed, "s",
           note=f"{len(sel.signals)} candidate signals (no heave/pitch), {len(sel.candidates)} distinct models "
                f"scored; selected {sel.selected.fit.support.label(sel.signals)} with {sel.selected.n_states} "
                f"states; {load}")


def _stage_worker(run: Path, params: str) -> None:
    """In a subprocess: the ``lpv`` stage (whichever svgpipe is on the path) on the run's artifacts, timed
    without imports; prints one JSON line (times, parts, models, validation)."""
    import json

    import pandas as pd
    import yaml

    import svgpipe.stages.lpv as mod
    from svgpipe.pipeline.testing import FakeContext

    parts: dict[str, float] = {}

    def timed(func, name):
        def call(*a, **k):
            t0 = time.perf_counter()
            try:
                return func(*a, **k)
            finally:
                parts[name] = parts.get(name, 0.0) + time.perf_counter() - t0
        return call

    for name in ("sweep_states", "fit_lpv", "_validate", "frozen_poles_zeros"):  # today's stage's parts
        if hasattr(mod, name):
            setattr(mod, name, timed(getattr(mod, name), name))
    a = run / "artifacts"
    inputs = {"residuals": pd.read_parquet(a / "residuals" / "residuals.parquet"),
              "derivatives": pd.read_parquet(a / "differentiate" / "derivatives.parquet"),
              "lti": json.loads((a / "lti" / "lti.json").read_text()),
              **{k: json.loads((run / "models" / f"gust_{k}.json").read_text()) for k in ("min_aic", "overfit")}}
    import svgpipe.models.gust_file as gust_file

    for k in ("min_aic", "overfit"):  # a baseline before the gust files' uncertainty block refuses the key
        if "uncertainty" not in gust_file._TOP_KEYS:
            inputs[k].pop("uncertainty", None)
    cfg = yaml.safe_load((ROOT / "configs" / "demo.yaml").read_text())
    params_dict = json.loads(params)
    workers = int(params_dict.pop("_workers", 0))
    ctx: Any = FakeContext({"reference": cfg["reference"], "structure": cfg["structure"]})
    if workers:  # the run's context with a process pool, started before the clock (a run shares it between stages)
        from svgpipe.pipeline.executors import ProcessExecutor
        from svgpipe.pipeline.progress import Reporter
        from svgpipe.pipeline.runner import RunContext

        ctx = RunContext(stage="lpv", reporter=Reporter(quiet=True), executor=ProcessExecutor(workers),
                         globals=ctx.globals)
        ctx.map(abs, [1, 2])
    t0, c0 = time.perf_counter(), time.process_time()
    out = mod.lpv(inputs, mod.LpvParams(**params_dict), ctx)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    children = 0.0
    if workers:  # the workers' CPU time, once they have exited
        import resource

        ctx.executor.close()
        usage = resource.getrusage(resource.RUSAGE_CHILDREN)
        children = usage.ru_utime + usage.ru_stime
    models = {k: {m: out[f"models:svg_lpv_{k}.json"][m] for m in ("A0", "A1", "B0", "B1", "C0", "C1", "D0", "D1")
                  if m in out[f"models:svg_lpv_{k}.json"]} for k in ("min_aic", "overfit")}
    summary = out["lpv.json"]
    print(json.dumps({"wall": wall, "cpu": cpu, "cpu_workers": children,
                      "parts": ctx.notes.get("timings_s") or parts, "models": models,
                      "validation": {k: v["validation"] for k, v in summary.items()},
                      "scheduling": {k: [v.get("scheduling", {}).get("signals"), v["n_states"]]
                                     for k, v in summary.items()}}))


def _stage_runs(tree: Path | None, run: Path, params: dict) -> dict:
    """``_stage_worker`` in a fresh python whose svgpipe is the one in ``tree`` (default: ours) -- first on the
    path, before this checkout (which provides ``bench``) and the installed package."""
    import json

    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    env.pop("PYTHONPATH", None)
    code = (f"import sys; sys.path[:0] = [{str(tree or ROOT)!r}, {str(ROOT)!r}]; import svgpipe; "
            f"assert svgpipe.__file__.startswith({str(tree or ROOT)!r}), svgpipe.__file__; "
            "from bench.bench_lpv import _stage_worker; from pathlib import Path; "
            f"_stage_worker(Path({str(run)!r}), {json.dumps(params)!r})")
    out = subprocess.run([sys.executable, "-c", code], cwd=run, env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def _stage(repeat: int, parallel_only: bool = False) -> None:
    """Today's lpv stage against ours on the demo's artifacts (module docstring); ``parallel_only``: only
    ``_search_speed``."""
    import yaml

    tmp = Path(tempfile.mkdtemp(prefix="bench_lpv_stage_"))
    raw = yaml.safe_load((ROOT / "configs" / "demo.yaml").read_text())
    raw.update(pipeline=str(ROOT / "svgpipe" / "pipelines" / "gust-svg.yaml"),
               data=str((ROOT / "configs" / raw["data"]).resolve()), output=str(tmp / "run"))
    (tmp / "demo.yaml").write_text(yaml.safe_dump(raw, sort_keys=False))
    cli = str(Path(sys.executable).parent / "svgpipe")
    subprocess.run([cli, "run", str(tmp / "demo.yaml"), "--until", "lti", "-q"], check=True)
    if parallel_only:
        _search_speed(tmp, "load average {:.1f} {:.1f} {:.1f} on {} cores".format(*os.getloadavg(), os.cpu_count()),
                      repeat)
        return
    tree = tmp / "baseline"
    _commit_tree(STAGE_BASELINE_COMMIT, tree)
    paper = {"scheduling": "paper", "states": 2, "holdout": ["svg_step45"]}
    base, ours = [], []
    for _ in range(repeat):  # interleaved, so that both see the same machine load
        base.append(_stage_runs(tree, tmp / "run", STAGE_BASELINE_PARAMS))
        ours.append(_stage_runs(None, tmp / "run", paper))
    load = "load average {:.1f} {:.1f} {:.1f} on {} cores".format(*os.getloadavg(), os.cpu_count())
    med = {k: float(np.median([r[k] for r in rs])) for k, rs in (("wall", base), ("cpu", base))}
    mine = {k: float(np.median([r[k] for r in ours])) for k in ("wall", "cpu")}
    diff = max(float(np.max(np.abs(np.array(v) - np.array(base[0]["models"][g][m])) /
                               max(np.max(np.abs(np.array(base[0]["models"][g][m]))), 1e-300)))
               for g in ours[0]["models"] for m, v in ours[0]["models"][g].items())
    vdiff = max(abs(v - base[0]["validation"][g][c][k]) for g in ours[0]["validation"]
                for c, e in ours[0]["validation"][g].items() for k, v in e.items() if k.startswith("rom_"))

    def parts(r: dict) -> str:
        return ", ".join(f"{k} {v:.2f} s" for k, v in sorted(r["parts"].items()))

    record("lpv_stage_demo_paper_form", mine["wall"], "s", baseline=med["wall"],
           baseline_name=f"lpv stage at {STAGE_BASELINE_COMMIT} (demo: states 2, sweep 1..4)",
           note=f"scheduling: paper, states: 2 on the demo's artifacts, median of {repeat} interleaved subprocess "
                f"runs, stage call only; CPU {mine['cpu']:.2f} s vs {med['cpu']:.2f} s (ratio "
                f"{med['cpu'] / mine['cpu']:.1f}x); ours: {parts(ours[0])}; today's: {parts(base[0])}; exported "
                f"matrices differ by {diff:.1e} relative, validation NRMSE by {vdiff:.1e}; {load}")
    auto = _search_speed(tmp, load, repeat)  # ours with the defaults on processes:2, beside the serial search
    record("lpv_stage_demo_auto", auto["wall"], "s", baseline=med["wall"],
           baseline_name=f"lpv stage at {STAGE_BASELINE_COMMIT} (demo: states 2, sweep 1..4)",
           note=f"the defaults (scheduling: auto, states: auto, sweep 1..4, bic-eff) on processes:2; selected "
                f"{auto['scheduling']['min_aic']}; CPU {auto['cpu']:.2f} s; {parts(auto)}; {load}")


def _search_speed(tmp: Path, load: str, repeat: int = 1) -> dict:
    """The default search (``scheduling: auto, states: auto``, the demo's 4 schedules, 45 deg held out) with the
    pieces of work on a process pool of 2 (ours) against the serial search of ``SEARCH_BASELINE_COMMIT``, each in
    a fresh subprocess, on the same artifacts, interleaved ``repeat`` times (medians); both exported models'
    matrices must be identical. Returns our median run."""
    tree = tmp / "search_baseline"
    _commit_tree(SEARCH_BASELINE_COMMIT, tree)
    speed_tree = tmp / "speed_baseline"
    _commit_tree(SPEED_BASELINE_COMMIT, speed_tree)
    bases, ours_runs, speed_runs, loads = [], [], [], [os.getloadavg()]
    for _ in range(repeat):  # interleaved, so that both see the same machine load
        bases.append(_stage_runs(tree, tmp / "run", {"holdout": [HELD_OUT]}))
        speed_runs.append(_stage_runs(speed_tree, tmp / "run", {"holdout": [HELD_OUT], "_workers": 2}))
        ours_runs.append(_stage_runs(None, tmp / "run", {"holdout": [HELD_OUT], "_workers": 2}))
        loads.append(os.getloadavg())
    _speed_record(speed_runs, ours_runs, loads)
    base = sorted(bases, key=lambda r: r["wall"])[len(bases) // 2]
    ours = sorted(ours_runs, key=lambda r: r["wall"])[len(ours_runs) // 2]
    walls = (f"walls ours {[round(r['wall'], 1) for r in ours_runs]} s, "
             f"baseline {[round(r['wall'], 1) for r in bases]} s")
    same = all(ours["models"][g][m] == base["models"][g][m] for g in base["models"] for m in base["models"][g])
    parts = ", ".join(f"{k} {v:.2f} s" for k, v in sorted(ours["parts"].items()))
    record("lpv_stage_demo_auto_parallel", ours["wall"], "s", baseline=base["wall"],
           baseline_name=f"serial search at {SEARCH_BASELINE_COMMIT}",
           note=f"the defaults on the demo's artifacts, ours on processes:2 (pool started before the clock), stage "
                f"call only; selected {ours['scheduling']['min_aic']} (baseline {base['scheduling']['min_aic']}); "
                f"exported matrices {'identical' if same else 'DIFFERENT'}; CPU {ours['cpu']:.2f} s in the stage's "
                f"process + {ours['cpu_workers']:.2f} s in the workers (their imports included) vs "
                f"{base['cpu']:.2f} s; "
                f"ours: {parts}; {walls}; median of {repeat}; "
                f"{load}")
    return ours


def _speed_record(base_runs: list[dict], ours_runs: list[dict], loads: list[tuple[float, ...]]) -> None:
    """``lpv_stage_demo_auto_speed``: the default search on processes:2, ours against ``SPEED_BASELINE_COMMIT``
    (interleaved runs of ``_search_speed``), medians; the exported matrices and validation errors must be the
    same."""
    base = sorted(base_runs, key=lambda r: r["wall"])[len(base_runs) // 2]
    ours = sorted(ours_runs, key=lambda r: r["wall"])[len(ours_runs) // 2]
    same = all(r["models"] == base_runs[0]["models"] and r["validation"] == base_runs[0]["validation"]
               for r in base_runs + ours_runs)

    def cpu(r: dict) -> float:
        return r["cpu"] + r["cpu_workers"]

    def parts(r: dict) -> str:
        return ", ".join(f"{k} {v:.2f} s" for k, v in sorted(r["parts"].items()))

    record("lpv_stage_demo_auto_speed", ours["wall"], "s", baseline=base["wall"],
           baseline_name=f"the same stage at {SPEED_BASELINE_COMMIT}",
           note=f"the defaults on the demo's artifacts, both on processes:2 (pools started before the clock), stage "
                f"call only; wall ratio {base['wall'] / ours['wall']:.2f}x, CPU (stage process + workers, their "
                f"imports included) {cpu(ours):.1f} s vs {cpu(base):.1f} s ({cpu(base) / cpu(ours):.2f}x); walls ours "
                f"{[round(r['wall'], 1) for r in ours_runs]} s, baseline {[round(r['wall'], 1) for r in base_runs]} "
                f"s; ours: {parts(ours)}; baseline: {parts(base)}; exported matrices and validation "
                f"{'identical' if same else 'DIFFERENT'}; median of {len(ours_runs)}; load average "
                f"{min(x[0] for x in loads):.1f}-{max(x[0] for x in loads):.1f} (1 min) on {os.cpu_count()} cores")


def _demo_artifacts(prefix: str) -> Path:
    """A temporary folder with the demo's run up to ``lti`` (``tmp/run``): the lpv stage's inputs."""
    import yaml

    tmp = Path(tempfile.mkdtemp(prefix=prefix))
    raw = yaml.safe_load((ROOT / "configs" / "demo.yaml").read_text())
    raw.update(pipeline=str(ROOT / "svgpipe" / "pipelines" / "gust-svg.yaml"),
               data=str((ROOT / "configs" / raw["data"]).resolve()), output=str(tmp / "run"))
    (tmp / "demo.yaml").write_text(yaml.safe_dump(raw, sort_keys=False))
    subprocess.run([str(Path(sys.executable).parent / "svgpipe"), "run", str(tmp / "demo.yaml"), "--until", "lti",
                    "-q"], check=True)
    return tmp


def _commit_tree(commit: str, tree: Path) -> None:
    """This repository's ``svgpipe`` at ``commit`` extracted into the new folder ``tree``."""
    if not commit_tree(commit, tree):
        raise SystemExit(f"bench_lpv: this checkout has no commit {commit} to compare with (a shallow clone?)")


def _jobs(repeat: int = 1) -> None:
    """``lpv_stage_demo_auto_jobs``: the default search on processes:2 with its pieces of work (fits, predicted
    costs, backward paths of every (input, state count) under way) sent to the pool together, against
    ``JOBS_BASELINE_COMMIT`` (one work item per (input, state count)), each in a fresh subprocess on the same demo
    artifacts, interleaved ``repeat`` times (medians); wall time, CPU time (stage process + workers) and the share
    of the two cores' wall time that was busy; the exported matrices and validation errors must be identical."""
    tmp = _demo_artifacts("bench_lpv_jobs_")
    tree = tmp / "jobs_baseline"
    _commit_tree(JOBS_BASELINE_COMMIT, tree)
    loads, bases, ours = [os.getloadavg()], [], []
    for _ in range(repeat):  # interleaved, so that both see the same machine load
        bases.append(_stage_runs(tree, tmp / "run", {"holdout": [HELD_OUT], "_workers": 2}))
        ours.append(_stage_runs(None, tmp / "run", {"holdout": [HELD_OUT], "_workers": 2}))
        loads.append(os.getloadavg())
    base = sorted(bases, key=lambda r: r["wall"])[len(bases) // 2]
    mine = sorted(ours, key=lambda r: r["wall"])[len(ours) // 2]
    same = all(r["models"] == bases[0]["models"] and r["validation"] == bases[0]["validation"] for r in bases + ours)

    def cpu(r: dict) -> float:
        return r["cpu"] + r["cpu_workers"]

    def busy(r: dict) -> str:
        return f"{100 * cpu(r) / (2 * r['wall']):.0f} %"

    record("lpv_stage_demo_auto_jobs", mine["wall"], "s", baseline=base["wall"],
           baseline_name=f"the same stage at {JOBS_BASELINE_COMMIT}",
           note=f"the defaults on the demo's artifacts, both on processes:2 (pools started before the clock), stage "
                f"call only; wall ratio {base['wall'] / mine['wall']:.2f}x, CPU (stage process + workers, their "
                f"imports included) {cpu(mine):.1f} s vs {cpu(base):.1f} s ({cpu(base) / cpu(mine):.2f}x), the two "
                f"cores busy {busy(mine)} of the wall time vs {busy(base)}; walls ours "
                f"{[round(r['wall'], 1) for r in ours]} s, baseline {[round(r['wall'], 1) for r in bases]} s; "
                f"selected {mine['scheduling']['min_aic']}; exported matrices and validation "
                f"{'identical' if same else 'DIFFERENT'}; median of {repeat}; load average "
                f"{min(x[0] for x in loads):.1f}-{max(x[0] for x in loads):.1f} (1 min) on {os.cpu_count()} cores")
    print(f"lpv stage, demo, processes:2: wall {mine['wall']:.1f} s vs {base['wall']:.1f} s at "
          f"{JOBS_BASELINE_COMMIT} ({base['wall'] / mine['wall']:.2f}x), CPU {cpu(mine):.1f} s vs {cpu(base):.1f} s "
          f"({cpu(base) / cpu(mine):.2f}x), cores busy {busy(mine)} vs {busy(base)}; "
          f"{'identical' if same else 'DIFFERENT'} exports; load {loads}")


def _serial_cpu(repeat: int = 1) -> None:
    """The default search in the stage's process (no pool: every fit, score and check counted in one CPU time)
    with ours against ``REPEAT_BASELINE_COMMIT``, each in a fresh subprocess on the same demo artifacts,
    interleaved ``repeat`` times (medians of the CPU time); the exported matrices and validation errors must be
    identical."""
    import yaml

    tmp = Path(tempfile.mkdtemp(prefix="bench_lpv_serial_"))
    raw = yaml.safe_load((ROOT / "configs" / "demo.yaml").read_text())
    raw.update(pipeline=str(ROOT / "svgpipe" / "pipelines" / "gust-svg.yaml"),
               data=str((ROOT / "configs" / raw["data"]).resolve()), output=str(tmp / "run"))
    (tmp / "demo.yaml").write_text(yaml.safe_dump(raw, sort_keys=False))
    subprocess.run([str(Path(sys.executable).parent / "svgpipe"), "run", str(tmp / "demo.yaml"), "--until", "lti",
                    "-q"], check=True)
    tree = tmp / "repeat_baseline"
    _commit_tree(REPEAT_BASELINE_COMMIT, tree)
    loads, bases, ours = [os.getloadavg()], [], []
    for _ in range(repeat):  # interleaved, so that both see the same machine load
        bases.append(_stage_runs(tree, tmp / "run", {"holdout": [HELD_OUT]}))
        ours.append(_stage_runs(None, tmp / "run", {"holdout": [HELD_OUT]}))
        loads.append(os.getloadavg())
    base = sorted(bases, key=lambda r: r["cpu"])[len(bases) // 2]
    mine = sorted(ours, key=lambda r: r["cpu"])[len(ours) // 2]
    same = all(r["models"] == bases[0]["models"] and r["validation"] == bases[0]["validation"] for r in bases + ours)
    load = (f"load average {min(x[0] for x in loads):.1f}-{max(x[0] for x in loads):.1f} (1 min) on "
            f"{os.cpu_count()} cores")
    record("lpv_stage_demo_auto_serial_cpu", mine["cpu"], "s", baseline=base["cpu"],
           baseline_name=f"the same search at {REPEAT_BASELINE_COMMIT}",
           note=f"the defaults on the demo's artifacts, no pool, CPU time of the stage call (no imports); ratio "
                f"{base['cpu'] / mine['cpu']:.2f}x; CPU ours {[round(r['cpu'], 1) for r in ours]} s, baseline "
                f"{[round(r['cpu'], 1) for r in bases]} s; walls ours {[round(r['wall'], 1) for r in ours]} s, "
                f"baseline {[round(r['wall'], 1) for r in bases]} s; selected {mine['scheduling']['min_aic']}; "
                f"exported matrices and validation {'identical' if same else 'DIFFERENT'}; median of {repeat}; "
                f"{load}")


TRUTH_CONFIG = """\
pipeline: {pipeline}
data: {data}
output: {output}
reference: {{chord: 3.54, span: 0.708, u_inf: 70.0, rho: 1.225}}
ingest:
  columns: {{CL: cl, CM: cm, h: heave, theta: pitch, theta_svg: svg-angle}}
  units: {{h: m, theta: rad, theta_svg: deg}}
steady: {{source: steady-case}}
sindy-grid:
  threshold: {{logspace: [-4, 1, 11]}}
  alpha: {{logspace: [-8, 0, 5]}}
lti: {{order: 2, static_nl_states: 1}}
"""
TRUTHS = {"d": ("oscillatory_angle_svg_truth", 0.0), "d-noise": ("oscillatory_angle_svg_truth", 5e-4),
          "e": ("rate_scheduled_svg_truth", 0.0), "f": ("paper_form_svg_truth", 0.0)}
"""Issue 27's truths (``synth.svg_truth``) and their noise: ``--truths`` names which get the stage timed."""


def _truths(names: list[str], dt: float) -> None:
    """The lpv stage with its defaults on issue 27's truths: ``svgpipe synth`` (Fluent warts, ``lpv_design``: the
    paper's gust cases, four training and three held-out SVG schedules) and ``svgpipe run --until lti`` into a
    temporary folder, then the stage call alone in a fresh subprocess (``_stage_worker``, as for the demo);
    the note has the selected structure and the held-out NRMSEs of the coupled ROM against the measured loads."""
    import json

    from svgpipe.models.gust_file import gust_model_to_dict
    from svgpipe.physics.lpv import lpv_to_dict
    from svgpipe.synth import svg_truth
    from svgpipe.synth.generate import synthesize
    from svgpipe.synth.paper_models import paper_eq14_model

    held = list(svg_truth.lpv_holdout_ids())
    for name in names:
        factory, noise = TRUTHS[name]
        svg = getattr(svg_truth, factory)()
        tmp = Path(tempfile.mkdtemp(prefix=f"bench_lpv_truth_{name}_"))
        lpv = {**lpv_to_dict(svg.model), "scheduling": {"p": list(svg.scheduling), "u": svg.input}}
        (tmp / "truth.json").write_text(json.dumps({"gust_model": gust_model_to_dict(paper_eq14_model()),
                                                    "lpv": lpv}))
        synthesize(tmp / "truth.json", tmp / "data", warts=True, noise=noise, dt=dt,
                   design=svg_truth.lpv_design("full"))
        (tmp / "config.yaml").write_text(TRUTH_CONFIG.format(
            pipeline=ROOT / "svgpipe" / "pipelines" / "gust-svg.yaml", data=tmp / "data", output=tmp / "run"))
        subprocess.run([str(Path(sys.executable).parent / "svgpipe"), "run", str(tmp / "config.yaml"), "--until",
                        "lti", "-q"], check=True)
        r = _stage_runs(None, tmp / "run", {"holdout": held})
        val = r["validation"]["min_aic"]
        worst = max(max(val[c]["rom_lpv_dCL"], val[c]["rom_lpv_dCM"]) for c in held)
        load = "load average {:.1f} {:.1f} {:.1f} on {} cores".format(*os.getloadavg(), os.cpu_count())
        record(f"lpv_stage_truth_{name}", r["wall"], "s",
               note=f"truth {factory} noise {noise:g}, p = {list(svg.scheduling)}, u = {svg.input}, "
                    f"{svg.model.n_x} states; selected {r['scheduling']['min_aic']}; held-out coupled-ROM NRMSE "
                    f"(vs measured) at most {100 * worst:.2f} %; CPU {r['cpu']:.2f} s; {load}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--dt", type=float, default=1e-3)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--stage-repeat", type=int, default=1, help="runs of each stage (today's takes ~17 s)")
    ap.add_argument("--selection", action="store_true")
    ap.add_argument("--no-stage", action="store_true")
    ap.add_argument("--stage-only", action="store_true")
    ap.add_argument("--parallel-only", action="store_true",
                    help="only the default search on processes:2 against the serial one (issue 32)")
    ap.add_argument("--serial-cpu", action="store_true",
                    help="the default search without a pool against REPEAT_BASELINE_COMMIT's, CPU time")
    ap.add_argument("--jobs", action="store_true",
                    help="the search's pieces sent to the pool together against JOBS_BASELINE_COMMIT's items")
    ap.add_argument("--stage-worker", nargs=2, metavar=("RUN", "PARAMS"))
    ap.add_argument("--truths", default="d", help="issue 27's truths timed (comma list of d, d-noise, e, f; "
                                                  "all; none)")
    args, _ = ap.parse_known_args()
    if args.stage_worker:
        _stage_worker(Path(args.stage_worker[0]), args.stage_worker[1])
        return
    if not args.stage_only:
        cases = demo_cases(args.dt)
        load = "load average {:.1f} {:.1f} {:.1f} on {} cores".format(*os.getloadavg(), os.cpu_count())
        _kernels(cases, load)
        _fits(cases, args.repeat, load)
        if args.selection:
            _selection(cases, load)
    if not args.no_stage:
        _stage(args.stage_repeat, parallel_only=args.parallel_only)
    if args.serial_cpu:
        _serial_cpu(args.stage_repeat)
    if args.jobs:
        _jobs(args.stage_repeat)
    names = list(TRUTHS) if args.truths == "all" else [n for n in args.truths.split(",") if n and n != "none"]
    if names:
        _truths(names, args.dt)


if __name__ == "__main__":
    main()
