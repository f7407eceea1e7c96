"""Benchmark: the ``sindy-grid`` stage's computation against the naive pysindy + solve_ivp path.

What is compared, on the demo data (``configs/demo.yaml``: 16 gust cases, the 10-term Eq. 13 library)
and the demo's default grid (thresholds logspace(-4, 1, 26) per equation, alphas logspace(-8, 0, 17),
normalize False/True, 2 folds, seed 0):

* OURS: :func:`svgpipe.ident.grid.sindy_grid` called exactly as the stage calls it (per_sample=True,
  :class:`CoupledRomSimulator`, serial map like the ``local`` executor): one Gram/QR factor per fold,
  batched STLSQ, each distinct model simulated once in the batched coupled ROM.
* NAIVE: per grid point and fold a ``pysindy.STLSQ`` fit on the fold's training data (a per-equation
  threshold pair is one pysindy fit per equation), then per grid point, fold and evaluation case a
  ``solve_ivp`` (DOP853, rtol 1e-8) simulation of the coupled ROM
  (:func:`svgpipe.physics.rom.coupled_rom_reference`, the same equations), AIC-hat by
  :mod:`svgpipe.ident.aic`, selection by the lowest mean AIC-hat over folds, refit on all cases.

The full naive default grid (2 x 26 x 26 x 17 points x 2 folds, each with 2 simulations of seconds)
would take days, so: (a) both paths run COMPLETELY on a reduced shared-threshold grid (values taken
from the default axes) and their selected models (hyperparameters, support, coefficients) are
compared, and likewise on a tiny per-equation grid (threshold_CL x threshold_CM around the default
grid's selection); (b) for the default grid the naive cost is extrapolated from a seeded random sample of
(grid point, fold) fits and their simulations. Then ours on a grid with 10x as many points (per-equation
grid: points = 2 x n_thr^2 x n_alpha, so each axis grows by 10^(1/3)) against the default grid.

Both paths run with one BLAS/OpenMP thread (threadpoolctl ``threadpool_limits(1)``): the matrices are
small and threaded BLAS only oversubscribes the 2 cores. Figures go to ``bench/results.json``.

Run: ``.venv/bin/python -m bench.bench_sindy_grid`` from the repo root (~5 min on 2 loaded cores).
Needs the demo's library artifacts: taken from ``runs/demo`` if there, otherwise produced by
``svgpipe run ... --until library`` into a temporary folder.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pysindy as ps
import yaml
from threadpoolctl import threadpool_limits

from bench.results import record
from svgpipe.config import GLOBAL_KEYS, load_config
from svgpipe.ident.aic import aic_from_errors, relative_errors
from svgpipe.ident.cv import Fold, stratified_case_folds
from svgpipe.ident.grid import grid_points
from svgpipe.ident.grid_scoring import CoupledRomSimulator, EvalCase
from svgpipe.ident.library import TARGETS
from svgpipe.ident.selection import GridOutcome, best_point, sindy_grid
from svgpipe.physics.reference import Reference
from svgpipe.physics.rom import coupled_rom_reference
from svgpipe.physics.structure import Structure
from svgpipe.stages.common import case_forcing, iter_cases
from svgpipe.stages.settings import reference_of, structure_of
from svgpipe.stages.sindy_grid import SindyGridParams

ROOT = Path(__file__).resolve().parent.parent
DEMO_CONFIG = ROOT / "configs" / "demo.yaml"
DEMO_RUN = ROOT / "runs" / "demo"

# reduced grid for the complete naive run: shared thresholds, values ON the default axes
# (logspace(-4, 1, 26) has 0.2-decade steps, logspace(-8, 0, 17) 0.5-decade steps)
REDUCED_THRESHOLDS = np.array([1e-2, 10**-1.4, 1e-1, 10**-0.6])
REDUCED_ALPHAS = np.array([1e-6, 10**-3.5])
REDUCED_NORMALIZE = (False, True)
# a small per-equation grid (threshold_CL x threshold_CM, one pysindy fit per equation in the naive path)
# around the default grid's selection, to check the per-equation product grid as well
PER_EQ_THRESHOLDS = np.array([1e-1, 10**-0.6])
PER_EQ_ALPHAS = np.array([10**-3.5])
PER_EQ_NORMALIZE = (True,)
N_SAMPLE_POINTS = 6  # (grid point, fold) samples of the default grid for the naive extrapolation
SAMPLE_SEED = 0
RTOL = 1e-8  # solve_ivp DOP853
ATOL = 1e-10  # states are O(1e-3..1); absolute floor well below the AIC-hat's resolution
COEF_RTOL = 1e-6  # "same coefficients": the unbiased refits agree to least-squares accuracy


# ------------------------------------------------------------------------------------------ inputs
@dataclass(frozen=True)
class Demo:
    """What the stage builds from its inputs: features, evaluation cases, folds and the ROM pieces."""

    terms: list[str]
    features: dict[str, tuple[np.ndarray, np.ndarray]]
    eval_cases: dict[str, EvalCase]
    folds: list[Fold]
    structure: Structure
    ref: Reference
    mode: str
    params: SindyGridParams


def _gust_only_config(folder: Path) -> Path:
    """demo.yaml restricted to the ``gust`` pipeline (independent of the later stages' registration),
    with absolute paths and the output in ``folder``."""
    raw = yaml.safe_load(DEMO_CONFIG.read_text())
    gust = yaml.safe_load((ROOT / "svgpipe" / "pipelines" / "gust.yaml").read_text())["stages"]
    cfg = {k: v for k, v in raw.items() if k in GLOBAL_KEYS or k in gust}
    cfg.update(pipeline=str(ROOT / "svgpipe" / "pipelines" / "gust.yaml"),
               data=str((DEMO_CONFIG.parent / raw["data"]).resolve()), output=str(folder / "run"))
    path = folder / "demo-gust.yaml"
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    return path


def load_demo(tmp: Path) -> Demo:
    """The demo's library artifacts (from runs/demo, else a fresh ``--until library`` run in ``tmp``),
    turned into the stage's objects with the stage's own helpers (same code path as ``sindy_grid_stage``)."""
    cfg_path = _gust_only_config(tmp)
    art = DEMO_RUN / "artifacts"
    if not (art / "library" / "features.parquet").exists():
        print(f"no {art}/library: running the demo pipeline up to 'library' in {tmp}", flush=True)
        cli = str(Path(sys.executable).parent / "svgpipe")
        subprocess.run([cli, "run", str(cfg_path), "--until", "library", "-q"], check=True)
        art = tmp / "run" / "artifacts"
    cfg = load_config(cfg_path)
    ref, settings = reference_of(cfg.globals), structure_of(cfg.globals)
    structure, mode = settings.structure, settings.mode
    params = cfg.params["sindy-grid"]
    assert isinstance(params, SindyGridParams)
    library = json.loads((art / "library" / "library.json").read_text())
    terms, all_ids = list(library["terms"]), list(library["cases"])
    case_ids = [c for c in all_ids if c not in params.holdout]  # held-out cases: neither fitted nor scored
    cases = pd.read_parquet(art / "ingest" / "cases.parquet").set_index("case_id").loc[case_ids]
    features = {cid: (rows[terms].to_numpy(dtype=float), rows[list(TARGETS)].to_numpy(dtype=float))
                for cid, rows in iter_cases(pd.read_parquet(art / "library" / "features.parquet"), case_ids)}
    measured = dict(iter_cases(pd.read_parquet(art / "differentiate" / "derivatives.parquet"), all_ids))
    eval_cases = {cid: EvalCase(cid, rows["t"].to_numpy() - rows["t"].to_numpy()[0],
                                rows[["dCL", "dCM"]].to_numpy(dtype=float), case_forcing(rows, mode=mode))
                  for cid, rows in measured.items()}
    folds = stratified_case_folds(case_ids, cases["sign"].tolist(), cases["k"].tolist(), folds=params.folds,
                                  eval_fraction=params.eval_fraction, seed=int(cfg.globals["seed"]),
                                  k_split=params.k_split)
    return Demo(terms, features, eval_cases, folds, structure, ref, mode, params)


# ---------------------------------------------------------------------------------------- our path
def run_ours(demo: Demo, thresholds: np.ndarray, alphas: np.ndarray, *, normalize: tuple[bool, ...],
             per_equation: bool) -> tuple[float, float, GridOutcome]:
    """Wall and CPU time of ``sindy_grid`` called as the stage calls it (serial map = the local executor).

    CPU time (one thread) is less disturbed than wall time by other jobs on a loaded machine.
    """
    p = demo.params
    sim = CoupledRomSimulator(tuple(demo.terms), demo.structure, demo.ref,
                              {"mode": demo.mode, "outputs": ("dCL", "dCM")})
    t0, c0 = time.perf_counter(), time.process_time()
    out = sindy_grid(demo.features, demo.folds, demo.eval_cases, demo.terms, thresholds, alphas, sim,
                     normalize=normalize, per_equation=per_equation, max_iter=p.max_iter,
                     chunk_size=p.chunk_size, per_sample=p.per_sample)
    return time.perf_counter() - t0, time.process_time() - c0, out


# -------------------------------------------------------------------------------------- naive path
def stacked(demo: Demo, case_ids: Any) -> tuple[np.ndarray, np.ndarray]:
    """Theta and Y of ``case_ids`` stacked and scaled by 1/sqrt(n_samples).

    The stage fits with per_sample=True: STLSQ minimises the MEAN squared residual. pysindy minimises the
    sum, so the same problem is pysindy on the data divided by sqrt(n_samples): the unbiased coefficients
    are unchanged, but normalize_columns' column norms and the ridge term alpha |c|^2 now weigh against
    per-sample quantities, exactly as in our path (see svgpipe.ident.grid.sindy_grid).
    """
    theta = np.vstack([demo.features[c][0] for c in case_ids])
    y = np.vstack([demo.features[c][1] for c in case_ids])
    s = 1.0 / np.sqrt(theta.shape[0])
    return theta * s, y * s


def naive_fit(theta: np.ndarray, y: np.ndarray, thr_cl: float, thr_cm: float, alpha: float,
              normalize: bool, max_iter: int) -> np.ndarray:
    """pysindy STLSQ (unbiased) coefficients (2, n_terms); two thresholds = one pysindy fit per equation.

    ``ps.STLSQ`` is fitted directly on (Theta, Y): ``ps.SINDy(feature_library=IdentityLibrary())`` cannot
    take targets of another width than its state (10 library columns, 2 targets); it would run the same
    optimizer on the same arrays.
    """
    def fit(thr: float, targets: np.ndarray) -> np.ndarray:
        opt = ps.STLSQ(threshold=thr, alpha=alpha, max_iter=max_iter, normalize_columns=normalize,
                       unbias=True)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # ConvergenceWarning / ill-conditioning at tiny alphas
            opt.fit(theta, targets)
        return np.atleast_2d(opt.coef_)

    if thr_cl == thr_cm:
        return fit(thr_cl, y)
    return np.vstack([fit(thr_cl, y[:, :1]), fit(thr_cm, y[:, 1:])])


def naive_errors(demo: Demo, coef: np.ndarray, case: EvalCase) -> float:
    """Relative error of one model on one evaluation case, simulated by solve_ivp (DOP853); inf if it
    diverged."""
    res = coupled_rom_reference(demo.terms, coef[None], [case.forcing], structure=demo.structure,
                                ref=demo.ref, mode=demo.mode, outputs=("dCL", "dCM"), rtol=RTOL, atol=ATOL)
    n = len(case.t)
    if res.diverged.any():
        return float("inf")
    xhat = np.column_stack([res.dCL[0, 0, :n], res.dCM[0, 0, :n]])
    return float(relative_errors([case.t], [case.x], [xhat])[0])


@dataclass(frozen=True)
class NaiveTimes:
    fit: list[float]
    sim: list[float]


def naive_point(demo: Demo, data: tuple[np.ndarray, np.ndarray], fold: Fold, row: pd.Series,
                times: NaiveTimes) -> tuple[float, np.ndarray]:
    """AIC-hat (Eq. 11) of one grid point on one fold, and its coefficients; appends the timings."""
    t0 = time.perf_counter()
    coef = naive_fit(*data, row["threshold_CL"], row["threshold_CM"], row["alpha"], bool(row["normalize"]),
                     demo.params.max_iter)
    times.fit.append(time.perf_counter() - t0)
    errors = []
    for cid in fold.eval:
        t0 = time.perf_counter()
        errors.append(naive_errors(demo, coef, demo.eval_cases[cid]))
        times.sim.append(time.perf_counter() - t0)
    return aic_from_errors(errors, int(np.count_nonzero(coef))), coef


def naive_grid(demo: Demo, points: pd.DataFrame) -> tuple[float, pd.Series, np.ndarray, pd.DataFrame]:
    """The whole naive path on ``points``: wall time, selected hyperparameters, refit coefficients and the
    per-point summary (``mean_aic_hat_raw``: as computed, ``mean_aic_hat``: after the tie grouping).

    Selection: lowest mean AIC-hat over folds (+inf if a fold diverged). Points whose fitted supports are
    the same in every fold are the same model up to round-off; they get that group's lowest AIC-hat so that
    the documented tie-break of our path (smaller d, larger thresholds, larger alpha, normalize first,
    :func:`best_point`) decides between them, instead of solve_ivp round-off.
    """
    times = NaiveTimes([], [])
    t_start = time.perf_counter()
    fold_data = [stacked(demo, f.train) for f in demo.folds]
    aic = np.empty((len(points), len(demo.folds)))
    keys = []
    for k, (_, row) in enumerate(points.iterrows()):
        key = b""
        for f, fold in enumerate(demo.folds):
            aic[k, f], coef = naive_point(demo, fold_data[f], fold, row, times)
            key += (coef != 0).tobytes()
        keys.append(key)
    summary = points.copy()
    summary["mean_aic_hat_raw"] = np.where(np.isfinite(aic).all(axis=1), aic.mean(axis=1), np.inf)
    summary["mean_d"] = [np.frombuffer(k, dtype=bool).sum() / len(demo.folds) for k in keys]
    summary["_support_key"] = keys
    summary["mean_aic_hat"] = summary.groupby("_support_key")["mean_aic_hat_raw"].transform("min")
    best = best_point(summary)
    coef = naive_fit(*stacked(demo, sorted(demo.features)), best["threshold_CL"], best["threshold_CM"],
                     best["alpha"], bool(best["normalize"]), demo.params.max_iter)
    return time.perf_counter() - t_start, best, coef, summary


def naive_extrapolated(demo: Demo, points: pd.DataFrame) -> tuple[float, int, NaiveTimes]:
    """Naive time for all ``points`` x folds, extrapolated from a seeded random sample of (point, fold)."""
    rng = np.random.default_rng(SAMPLE_SEED)
    n_folds = len(demo.folds)
    picks = rng.choice(len(points) * n_folds, size=N_SAMPLE_POINTS, replace=False)
    fold_data = [stacked(demo, f.train) for f in demo.folds]
    times = NaiveTimes([], [])
    sim_per_fold: list[list[float]] = [[] for _ in demo.folds]
    for pick in sorted(picks.tolist()):
        k, f = divmod(pick, n_folds)
        before = len(times.sim)
        naive_point(demo, fold_data[f], demo.folds[f], points.iloc[k], times)
        sim_per_fold[f].extend(times.sim[before:])
    mean_sim = float(np.mean(times.sim))
    total = len(points) * n_folds * float(np.mean(times.fit))
    for f, fold in enumerate(demo.folds):
        per_case = float(np.mean(sim_per_fold[f])) if sim_per_fold[f] else mean_sim
        total += len(points) * len(fold.eval) * per_case
    return total, N_SAMPLE_POINTS, times


# ----------------------------------------------------------------------------------------- compare
def aic_agreement(ours: GridOutcome, naive: pd.DataFrame) -> str:
    """How far the two paths' mean AIC-hat per grid point are apart (batched ROM vs solve_ivp)."""
    keys = ["normalize", "alpha", "threshold_CL", "threshold_CM"]
    both = ours.summary[[*keys, "mean_aic_hat"]].merge(naive[[*keys, "mean_aic_hat_raw"]], on=keys)
    a, b = both["mean_aic_hat"].to_numpy(), both["mean_aic_hat_raw"].to_numpy()
    fin = np.isfinite(a) & np.isfinite(b)
    same_inf = int(np.sum(~np.isfinite(a) & ~np.isfinite(b)))
    worst = float(np.max(np.abs(a[fin] - b[fin]))) if fin.any() else float("nan")
    return (f"mean AIC-hat max |ours - naive| {worst:.1e} over {int(fin.sum())} finite points, "
            f"{same_inf} diverged in both, {len(both) - int(fin.sum()) - same_inf} diverged in one only")


def compare_selection(ours: GridOutcome, best: pd.Series, coef: np.ndarray) -> tuple[bool, str]:
    """Same hyperparameters, same support and coefficients within COEF_RTOL (relative to the largest
    coefficient of each equation)."""
    h = ours.min_aic.hyperparameters
    same_hyper = (h["normalize_columns"] == bool(best["normalize"]) and h["alpha"] == best["alpha"]
                  and h["threshold_CL"] == best["threshold_CL"] and h["threshold_CM"] == best["threshold_CM"])
    ours_coef = ours.min_aic.coefficients * ours.min_aic.support
    same_support = bool(np.array_equal(ours_coef != 0, coef != 0))
    scale = np.maximum(np.abs(coef).max(axis=1, keepdims=True), np.finfo(float).tiny)
    rel = float(np.max(np.abs(ours_coef - coef) / scale))
    same = same_hyper and same_support and rel <= COEF_RTOL
    detail = (f"hyperparameters {'equal' if same_hyper else 'DIFFER'}, support "
              f"{'equal' if same_support else 'DIFFERS'}, max rel coef diff {rel:.1e}")
    return same, detail


@dataclass(frozen=True)
class Comparison:
    """Both paths run completely on one small grid."""

    n_points: int
    t_ours: float
    t_naive: float
    same: bool
    detail: str
    aic_note: str
    ours_hyper: dict[str, Any]
    naive_best: pd.Series


def compare_on(demo: Demo, thresholds: np.ndarray, alphas: np.ndarray, normalize: tuple[bool, ...],
               per_equation: bool) -> Comparison:
    """Ours and the naive path completely on a small grid; their selections compared."""
    t_ours, _, out = run_ours(demo, thresholds, alphas, normalize=normalize, per_equation=per_equation)
    points = grid_points(thresholds, alphas, normalize=normalize, per_equation=per_equation)
    print(f"ours on {len(points)} points ({'per-equation' if per_equation else 'shared'} thresholds): "
          f"{t_ours:.2f} s; naive on {len(points)} points x {len(demo.folds)} folds ...", flush=True)
    t_naive, best, coef, naive_summary = naive_grid(demo, points)
    same, detail = compare_selection(out, best, coef)
    return Comparison(len(points), t_ours, t_naive, same, detail, aic_agreement(out, naive_summary),
                      out.min_aic.hyperparameters, best)


def describe(c: Comparison) -> str:
    h, b = c.ours_hyper, c.naive_best
    return (f"ours {c.t_ours:.2f} s, naive {c.t_naive:.1f} s -> {c.t_naive / c.t_ours:.0f}x; same selection: "
            f"{c.same} ({c.detail}); ours: normalize={h['normalize_columns']} threshold_CL="
            f"{h['threshold_CL']:.3g} threshold_CM={h['threshold_CM']:.3g} alpha={h['alpha']:.3g}; naive: "
            f"normalize={bool(b['normalize'])} threshold_CL={b['threshold_CL']:.3g} threshold_CM="
            f"{b['threshold_CM']:.3g} alpha={b['alpha']:.3g}; {c.aic_note}")


def main() -> None:
    with tempfile.TemporaryDirectory(prefix="bench_sindy_grid_") as tmp, threadpool_limits(1):
        demo = load_demo(Path(tmp))
        p = demo.params
        thr, al, norm = p.threshold.array(), p.alpha.array(), tuple(p.normalize_columns)
        n_samples = sum(th.shape[0] for th, _ in demo.features.values())
        print(f"{len(demo.features)} cases, {n_samples} samples, {len(demo.terms)} terms, "
              f"eval cases per fold {[len(f.eval) for f in demo.folds]}; 1 BLAS thread", flush=True)

        # 1. ours on the default grid and on a 10x grid
        t_ours, cpu_ours, out = run_ours(demo, thr, al, normalize=norm, per_equation=p.per_equation)
        n_pts = len(out.grid.points)
        n_distinct = [len(m) for m in out.grid.models]
        print(f"ours, default grid: {t_ours:.2f} s ({n_pts} points x {len(demo.folds)} folds, "
              f"distinct models per fold {n_distinct})", flush=True)
        grow = 10 ** (1 / 3) if p.per_equation else 10 ** 0.5
        thr10 = np.logspace(np.log10(thr[0]), np.log10(thr[-1]), round(len(thr) * grow))
        al10 = np.logspace(np.log10(al[0]), np.log10(al[-1]), round(len(al) * grow))
        t10, cpu10, out10 = run_ours(demo, thr10, al10, normalize=norm, per_equation=p.per_equation)
        size10 = len(out10.grid.points) / n_pts
        print(f"ours, {size10:.1f}x grid: {t10:.2f} s (CPU {cpu10:.2f} s vs {cpu_ours:.2f} s)", flush=True)

        # 2a. both paths completely on the reduced grids
        red = compare_on(demo, REDUCED_THRESHOLDS, REDUCED_ALPHAS, REDUCED_NORMALIZE, per_equation=False)
        pe = compare_on(demo, PER_EQ_THRESHOLDS, PER_EQ_ALPHAS, PER_EQ_NORMALIZE, per_equation=True)

        # 2b. naive default grid, extrapolated from a sample
        points = grid_points(thr, al, normalize=norm, per_equation=p.per_equation)
        t_naive, n_sample, times = naive_extrapolated(demo, points)
        n_eval = sum(len(f.eval) for f in demo.folds)
        t_dedup = (sum(n_distinct) * np.mean(times.sim) * n_eval / len(demo.folds)
                   + n_pts * len(demo.folds) * np.mean(times.fit))

    record("sindy_grid.demo_default_grid", t_ours, "s", baseline=t_naive,
           baseline_name="pysindy STLSQ per point+fold, solve_ivp per point+fold+case (extrapolated)",
           note=f"{n_pts} points x {len(demo.folds)} folds, {sum(n_distinct)} distinct models; naive "
                f"extrapolated from {n_sample} samples ({n_sample} fits, mean {np.mean(times.fit):.3g} s; "
                f"{len(times.sim)} solve_ivp runs, mean {np.mean(times.sim):.3g} s); target ratio >= 100")
    record("sindy_grid.demo_default_grid_vs_dedup_naive", t_ours, "s", baseline=float(t_dedup),
           baseline_name="naive with one solve_ivp per DISTINCT model and case (extrapolated)",
           note="a kinder baseline: identical supports simulated once, as ours does")
    record("sindy_grid.reduced_grid", red.t_ours, "s", baseline=red.t_naive,
           baseline_name="pysindy + solve_ivp, measured",
           note=f"{red.n_points} shared-threshold points x {len(demo.folds)} folds; "
                f"same_selection={red.same} ({red.detail}; {red.aic_note})")
    # CPU time (one thread) as the cost: single wall-time runs on the shared machine scatter by +-30 %
    record("sindy_grid.grid_10x_cost_ratio", cpu10 / cpu_ours, "x",
           note=f"CPU time, {len(thr10)} thresholds x {len(al10)} alphas = {size10:.1f}x the points "
                f"({cpu10:.2f} s vs {cpu_ours:.2f} s CPU; wall {t10:.2f} s vs {t_ours:.2f} s = "
                f"{t10 / t_ours:.2f}x); target < 2")
    record("sindy_grid.same_selection_reduced", 1.0 if red.same else 0.0, "bool", note=red.detail)
    record("sindy_grid.same_selection_per_equation", 1.0 if pe.same else 0.0, "bool",
           note=f"{pe.n_points} points threshold_CL x threshold_CM (naive: one pysindy fit per equation); "
                f"{pe.detail}; {pe.aic_note}")

    print("\nsummary (1 BLAS thread):")
    print(f"  default grid: ours {t_ours:.1f} s, naive ~{t_naive:.3g} s (extrapolated from {n_sample} "
          f"samples) -> {t_naive / t_ours:.0f}x faster (target >= 100x); vs a deduplicating naive "
          f"{t_dedup / t_ours:.0f}x")
    print(f"  reduced grid ({red.n_points} points, shared thresholds): {describe(red)}")
    print(f"  per-equation grid ({pe.n_points} points): {describe(pe)}")
    print(f"  {size10:.1f}x grid costs {cpu10 / cpu_ours:.2f}x the CPU time, {t10 / t_ours:.2f}x the wall "
          "time (target < 2)")


if __name__ == "__main__":
    main()
