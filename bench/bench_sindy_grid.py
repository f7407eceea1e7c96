"""Benchmark: the ``sindy-grid`` computation on the demo data, ours against today's path and the naive loop.

Data: ``configs/demo.yaml`` (16 gust cases, dt = 1 ms) run up to ``library`` with ``library: {degree: 2}``
(65 candidate terms); the degree-1 library is its 10 linear columns. Grid: the demo's (thresholds
logspace(-4, 1, 26) per equation, alphas logspace(-8, 0, 17), normalize False/True, 2 folds, seed 0).

* OURS: :func:`svgpipe.ident.sindy.selection.sindy_grid` called as the stage calls it, screened scoring (every model
  scored with the linear part of the ROM, only the contenders simulated nonlinearly; serial map, 1 BLAS
  thread);
* FULL: the same with ``screening=False`` (every distinct model simulated nonlinearly): run whole at degree 1,
  where its selection and its grid-table rows are compared with ours; at degree 2 timed on a seeded sample of
  work items and extrapolated;
* TODAY: the integrator before this change (``bench/legacy_rom.py``, full scoring, every model to the end,
  every nonlinear term evaluated for every model), timed on a seeded sample of work items and extrapolated
  by the number of items (its errors on the sample are checked against ours: equal at degree 1, to 1e-9 at
  degree 2, where ours sums the quadratic terms in one product);
* NAIVE: per grid point and fold a ``pysindy.STLSQ`` fit and per evaluation case a ``solve_ivp`` (DOP853,
  rtol 1e-8) simulation, run completely on a tiny shared-threshold grid (Eq. 11, the naive path's criterion)
  to compare the selected models, and its time extrapolated to the demo grid.

The criterion is the config's (``sindy-grid.criterion``) at degree 1 and Eq. 11 at degree 2 (issue 21's setting;
an effective-sample criterion there first searches the fold's reference model among thousands of near-equal
ones, ~4x the time, and would take most of ``make bench``'s budget).

Every timing figure is a ratio against its baseline measured in the same run (``bench.results``).
Run: ``.venv/bin/python -m bench.bench_sindy_grid`` from the repo root; ``... --per-equation-alpha`` records only
``sindy_grid.d1_per_equation_alpha_vs_shared`` (the grid with one alpha per equation, the default, against one alpha
for both, each run whole: too long for this module's ``make bench`` budget).
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
import warnings
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pysindy as ps
import yaml
from threadpoolctl import threadpool_limits

from bench.legacy_rom import LegacySimulator
from bench.results import record
from svgpipe.config import GLOBAL_KEYS, load_config
from svgpipe.ident.sindy.criteria import aic_from_errors, relative_errors
from svgpipe.ident.sindy.folds import Fold, stratified_case_folds
from svgpipe.ident.sindy.grid import case_lsq, fold_lsq, grid_points, stlsq_grid
from svgpipe.ident.sindy.library import TARGETS, library_terms
from svgpipe.ident.sindy.scoring import ScoreTask, score_task
from svgpipe.ident.sindy.selection import GridOutcome, sindy_grid
from svgpipe.ident.sindy.simulator import CoupledRomSimulator, EvalCase
from svgpipe.ident.sindy.stlsq import LsqData
from svgpipe.physics.rom import coupled_rom_reference
from svgpipe.stages.common import case_forcing, iter_cases
from svgpipe.stages.settings import reference_of, structure_of
from svgpipe.stages.sindy_grid import SindyGridParams

ROOT = Path(__file__).resolve().parent.parent
DEMO_CONFIG = ROOT / "configs" / "demo.yaml"
SAMPLE_ITEMS = 1  # work items (chunks of the stage's chunk_size models) per fold timed on the sampled paths
TINY_THRESHOLDS = np.array([1e-1, 10**-0.6])  # the complete naive comparison: values on the default axis
TINY_ALPHAS = np.array([10**-3.5])
RTOL, ATOL = 1e-8, 1e-10  # naive solve_ivp
D2_CRITERION = "eq11"


@dataclass(frozen=True)
class Demo:
    terms: list[str]
    features: dict[str, tuple[np.ndarray, np.ndarray]]
    eval_cases: dict[str, EvalCase]
    folds: list[Fold]
    simulator: CoupledRomSimulator
    params: SindyGridParams

    def degree1(self) -> Demo:
        keep = [self.terms.index(t) for t in library_terms(True, 1, True, False)]
        terms = [self.terms[j] for j in keep]
        feats = {c: (th[:, keep], y) for c, (th, y) in self.features.items()}
        return replace(self, terms=terms, features=feats, simulator=replace(self.simulator, terms=tuple(terms)))


def load_demo(tmp: Path) -> tuple[Demo, Path]:
    """The demo run up to ``library`` at degree 2 in ``tmp``, turned into the stage's objects."""
    raw = yaml.safe_load(DEMO_CONFIG.read_text())
    gust = yaml.safe_load((ROOT / "svgpipe" / "pipelines" / "gust.yaml").read_text())["stages"]
    cfg = {k: v for k, v in raw.items() if k in GLOBAL_KEYS or k in gust}
    cfg.update(pipeline=str(ROOT / "svgpipe" / "pipelines" / "gust.yaml"), output=str(tmp / "run"),
               data=str((DEMO_CONFIG.parent / raw["data"]).resolve()), library={"degree": 2})
    cfg_path = tmp / "demo-d2.yaml"
    cfg_path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    subprocess.run([sys.executable, "-m", "svgpipe", "run", str(cfg_path), "--until", "library", "-q"], check=True)
    art = tmp / "run" / "artifacts"
    config = load_config(cfg_path)
    ref, settings = reference_of(config.globals), structure_of(config.globals)
    params = config.params["sindy-grid"]
    library = json.loads((art / "library" / "library.json").read_text())
    terms, ids = list(library["terms"]), list(library["cases"])
    cases = pd.read_parquet(art / "ingest" / "cases.parquet").set_index("case_id").loc[ids]
    columns, targets = library.get("columns", terms), library.get("targets", list(TARGETS))  # the formulation's
    features = {cid: (rows[columns].to_numpy(dtype=float), rows[targets].to_numpy(dtype=float))
                for cid, rows in iter_cases(pd.read_parquet(art / "library" / "features.parquet"), ids)}
    measured = dict(iter_cases(pd.read_parquet(art / "differentiate" / "derivatives.parquet"), ids))
    evals = {cid: EvalCase(cid, rows["t"].to_numpy() - rows["t"].to_numpy()[0],
                           rows[["dCL", "dCM"]].to_numpy(dtype=float), case_forcing(rows, mode=settings.mode))
             for cid, rows in measured.items()}
    folds = stratified_case_folds(ids, cases["sign"].tolist(), cases["k"].tolist(), folds=params.folds,
                                  eval_fraction=params.eval_fraction, seed=int(config.globals["seed"]),
                                  k_split=params.k_split)
    sim = CoupledRomSimulator(tuple(terms), settings.structure, ref, {"mode": settings.mode, "outputs": ("dCL", "dCM")})
    return Demo(terms, features, evals, folds, sim, params), cfg_path


def run_grid(demo: Demo, *, screening: bool, thresholds: np.ndarray | None = None) -> tuple[float, GridOutcome]:
    """Wall time of ``sindy_grid`` as the stage calls it (serial map = the local executor)."""
    p = demo.params
    t0 = time.perf_counter()
    out = sindy_grid(demo.features, demo.folds, demo.eval_cases, demo.terms,
                     p.threshold.array() if thresholds is None else thresholds, p.alpha.array(), demo.simulator,
                     normalize=tuple(p.normalize_columns), per_equation=p.per_equation,
                     per_equation_alpha=p.per_equation and p.per_equation_alpha, max_iter=p.max_iter,
                     chunk_size=p.chunk_size, per_sample=p.per_sample, criterion=p.criterion, screening=screening)
    return time.perf_counter() - t0, out


def fold_data(demo: Demo) -> list[LsqData]:
    data = case_lsq(demo.features)
    out = []
    for f in demo.folds:
        lsq = fold_lsq(data, f.train)
        out.append(LsqData(lsq.factor / np.sqrt(sum(demo.features[c][0].shape[0] for c in f.train)), lsq.n_terms))
    return out


def sampled_scoring(demo: Demo, simulators: dict[str, Any], seed: int = 0) -> dict[str, float]:
    """Full-scoring time of each simulator over ALL distinct models, extrapolated from SAMPLE_ITEMS seeded work
    items per fold (the stage's chunks), with the STLSQ grid time added; checks the sampled AIC-hat agree."""
    p = demo.params
    t0 = time.perf_counter()
    grid = stlsq_grid(fold_data(demo), demo.terms, p.threshold.array(), p.alpha.array(),
                      normalize=tuple(p.normalize_columns), per_equation=p.per_equation, max_iter=p.max_iter)
    t_stlsq = time.perf_counter() - t0
    rng = np.random.default_rng(seed)
    total = {name: t_stlsq for name in simulators}
    for f, models in enumerate(grid.models):
        n_items = -(-len(models) // p.chunk_size)
        cases = tuple(demo.eval_cases[c] for c in demo.folds[f].eval)
        for item in rng.choice(n_items, size=min(SAMPLE_ITEMS, n_items), replace=False):
            chunk = models[item * p.chunk_size:(item + 1) * p.chunk_size]
            args = (f, 0, np.stack([m.coefficients for m in chunk]), np.array([m.d for m in chunk]), cases)
            errors = []
            for name, sim in simulators.items():
                t0 = time.perf_counter()
                errors.append(score_task(ScoreTask(*args, sim, criterion=p.criterion,
                                                   models=np.arange(len(chunk)))).errors)
                total[name] += (time.perf_counter() - t0) * n_items / min(SAMPLE_ITEMS, n_items)
            for e in errors[1:]:  # same simulations: equal errors (degree 2: the quadratic terms summed otherwise)
                fin = np.isfinite(errors[0])
                assert np.array_equal(fin, np.isfinite(e)) and np.allclose(e[fin], errors[0][fin], rtol=1e-9)
    return total


def naive_fit(theta: np.ndarray, y: np.ndarray, row: pd.Series, max_iter: int) -> np.ndarray:
    """pysindy STLSQ (unbiased); two thresholds or alphas = one fit per equation."""
    def fit(thr: float, targets: np.ndarray, alpha: float) -> np.ndarray:
        opt = ps.STLSQ(threshold=thr, alpha=alpha, max_iter=max_iter, normalize_columns=bool(row["normalize"]),
                       unbias=True)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            opt.fit(theta, targets)
        return np.atleast_2d(opt.coef_)

    if row["threshold_CL"] == row["threshold_CM"] and row["alpha_CL"] == row["alpha_CM"]:
        return fit(row["threshold_CL"], y, row["alpha_CL"])
    return np.vstack([fit(row["threshold_CL"], y[:, :1], row["alpha_CL"]),
                      fit(row["threshold_CM"], y[:, 1:], row["alpha_CM"])])


def naive_point(demo: Demo, fold: Fold, row: pd.Series) -> tuple[float, np.ndarray]:
    """AIC-hat of one (grid point, fold) the naive way: pysindy on the per-sample-scaled data, solve_ivp per case."""
    theta = np.vstack([demo.features[c][0] for c in fold.train])
    y = np.vstack([demo.features[c][1] for c in fold.train])
    s = 1.0 / np.sqrt(theta.shape[0])
    coef = naive_fit(theta * s, y * s, row, demo.params.max_iter)
    errors = []
    for cid in fold.eval:
        case = demo.eval_cases[cid]
        res = coupled_rom_reference(demo.terms, coef[None], [case.forcing], structure=demo.simulator.structure,
                                    ref=demo.simulator.ref, outputs=("dCL", "dCM"), rtol=RTOL, atol=ATOL)
        n = len(case.t)
        xhat = np.column_stack([res.dCL[0, 0, :n], res.dCM[0, 0, :n]])
        errors.append(np.inf if res.diverged.any() else float(relative_errors([case.t], [case.x], [xhat])[0]))
    return aic_from_errors(errors, int(np.count_nonzero(coef))), coef


def naive_tiny(demo: Demo) -> tuple[float, int, bool, str]:
    """Both paths completely on a tiny shared-threshold grid around the demo's selection: the naive path's time
    and its number of (grid point, fold), and whether both select the same point."""
    points = grid_points(TINY_THRESHOLDS, TINY_ALPHAS, normalize=(True,), per_equation=False)
    t0 = time.perf_counter()
    aic = np.array([[naive_point(demo, fold, row)[0] for fold in demo.folds] for _, row in points.iterrows()])
    best = points.iloc[int(np.argmin(np.where(np.isfinite(aic).all(axis=1), aic.mean(axis=1), np.inf)))]
    t_naive = time.perf_counter() - t0
    ours = sindy_grid(demo.features, demo.folds, demo.eval_cases, demo.terms, TINY_THRESHOLDS, TINY_ALPHAS,
                      demo.simulator, normalize=(True,), per_equation=False, max_iter=demo.params.max_iter,
                      chunk_size=demo.params.chunk_size, criterion="eq11").min_aic.hyperparameters
    same = ours["alpha_CL"] == best["alpha_CL"] and ours["threshold_CL"] == best["threshold_CL"]
    return t_naive, aic.size, same, (f"{len(points)} points x {len(demo.folds)} folds; ours threshold "
                                     f"{ours['threshold_CL']:.3g}, naive {best['threshold_CL']:.3g}")


PEAK_SCRIPT = """
import json, resource, sys, time
from dataclasses import replace
from pathlib import Path
from threadpoolctl import threadpool_limits
from bench.bench_sindy_grid import D2_CRITERION, load_demo, run_grid
with threadpool_limits(1):
    demo, _ = load_demo(Path(sys.argv[1]))
    demo = replace(demo, params=demo.params.model_copy(update={"criterion": D2_CRITERION}))
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t, out = run_grid(demo, screening=True)
    after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps({"t": t, "before_kb": before, "after_kb": after, "n_nl": [int(c.sum()) for c in out.scores.complete],
                  "hyper": out.min_aic.hyperparameters}))
"""


def degree2_in_fresh_process(tmp: Path) -> dict[str, Any]:
    """Ours at degree 2 in a fresh process: its wall time and peak resident memory before/after the grid."""
    out = subprocess.run([sys.executable, "-c", PEAK_SCRIPT, str(tmp)], check=True, capture_output=True, text=True,
                         cwd=ROOT).stdout
    return json.loads(out.strip().splitlines()[-1])


def main() -> None:
    with tempfile.TemporaryDirectory(prefix="bench_sindy_grid_") as tmp, threadpool_limits(1):
        d2, _ = load_demo(Path(tmp))
        d1 = d2.degree1()
        d2 = replace(d2, params=d2.params.model_copy(update={"criterion": D2_CRITERION}))
        t1 = record_degree1(d1)
        record_degree2(d2, degree2_in_fresh_process(Path(tmp)))
        # a grid of 10x the points (per-equation: points = 2 n_thr^2 n_alpha, so both axes grow by 10^(1/3))
        p = d1.params
        thr10 = np.logspace(-4, 1, round(len(p.threshold.array()) * 10 ** (1 / 3)))
        alpha10 = type(p.alpha)(logspace=(-8, 0, round(len(p.alpha.array()) * 10 ** (1 / 3))))
        t10, out10 = run_grid(replace(d1, params=p.model_copy(update={"alpha": alpha10})), screening=True,
                              thresholds=thr10)
        record("sindy_grid.d1_grid_10x", t10, "s", baseline=t1, baseline_name="ours on the demo grid",
               note=f"{len(out10.grid.points)} grid points ({sum(len(m) for m in out10.grid.models)} distinct models) "
                    "vs the demo's 22984; ratio < 1: the 10x grid costs 1/ratio times as much")
        # naive: complete on a tiny grid (same selection?), and its timing extrapolated to the demo grid
        t_tiny, n_tiny, same, detail = naive_tiny(d1)
        n_all = len(d1.folds) * len(grid_points(p.threshold.array(), p.alpha.array(), per_equation=True))
        record("sindy_grid.d1_vs_naive", t1, "s", baseline=t_tiny / n_tiny * n_all,
               baseline_name="pysindy STLSQ per point+fold, solve_ivp per point+fold+case (extrapolated)",
               note=f"naive timed on the {n_tiny} (grid point, fold) of the tiny grid, extrapolated to {n_all}")
        record("sindy_grid.d1_same_selection_as_naive", float(same), "bool", note=f"{detail}; naive {t_tiny:.1f} s")
        record_parsimony(d1)  # record_per_equation_alpha: run alone (--per-equation-alpha), two more whole grids


def record_degree1(demo: Demo) -> float:
    """Degree 1: ours (screened) against full scoring (run whole: same selection and rows?) and today's path."""
    t_ours, ours = run_grid(demo, screening=True)
    t_full, full = run_grid(demo, screening=False)
    nl = ours.table["scoring"].to_numpy() == "nonlinear"
    same = (ours.min_aic.to_dict() == full.min_aic.to_dict()
            and ours.table[nl].reset_index(drop=True).equals(full.table[nl].reset_index(drop=True)))
    today = sampled_scoring(demo, {"today": LegacySimulator(*_sim_args(demo))})["today"]
    note = _note(demo, ours)
    record("sindy_grid.d1_vs_today", t_ours, "s", baseline=today,
           baseline_name="full scoring through today's integrator (bench/legacy_rom.py), extrapolated", note=note)
    record("sindy_grid.d1_screened_vs_full", t_ours, "s", baseline=t_full,
           baseline_name="full scoring (every distinct model simulated nonlinearly), measured",
           note=f"{note}; same selection and contender rows: {same}")
    record("sindy_grid.d1_same_selection_screened_full", float(same), "bool")
    return t_ours


def record_degree2(demo: Demo, fresh: dict[str, Any]) -> None:
    """Degree 2: ours (measured in a fresh process) against full scoring and today's path (both sampled)."""
    sampled = sampled_scoring(demo, {"today": LegacySimulator(*_sim_args(demo)), "full": demo.simulator})
    note = (f"{len(demo.terms)} terms, criterion {demo.params.criterion}, simulated nonlinearly per fold "
            f"{fresh['n_nl']}; ours measured whole, the baselines on {SAMPLE_ITEMS} work item(s) per fold")
    record("sindy_grid.d2_vs_today", fresh["t"], "s", baseline=sampled["today"],
           baseline_name="full scoring through today's integrator (bench/legacy_rom.py), extrapolated", note=note)
    record("sindy_grid.d2_screened_vs_full", fresh["t"], "s", baseline=sampled["full"],
           baseline_name="full scoring (every distinct model simulated nonlinearly), extrapolated", note=note)
    record("sindy_grid.d2_peak_rss", fresh["after_kb"] / 1024, "MB", baseline=fresh["before_kb"] / 1024,
           baseline_name="the same process before the grid (imports and data)",
           note="peak resident memory while computing the degree-2 grid (ratio < 1: the grid adds to it)")


def record_parsimony(demo: Demo) -> None:
    """Degree 1 (issue 26): the grid with the one-standard-error rule (``sindy-grid.parsimony: one-se``), and with
    it the 100 bagged refits of the stage (``bags: 100``), against the grid selecting the criterion's minimum
    (today's rule, no bags); the stage's admissibility check on in all three. Each measured whole, same run."""
    from svgpipe.ident.sindy.bagging import bagged_coefficients

    p = demo.params
    t_min, out_min = _timed_stage_grid(demo, parsimony="min")
    t_se, out_se = _timed_stage_grid(demo, parsimony="one-se")
    t0 = time.perf_counter()
    m = out_se.min_aic
    bagged_coefficients(out_se.case_data, out_se.case_rows, sorted(demo.features), m.hyperparameters, m.support,
                        n_bags=100, seed=0, per_sample=p.per_sample)
    t_bags = time.perf_counter() - t0
    note = (f"{len(demo.terms)} terms, criterion {p.criterion}; selected d: min {out_min.min_aic.d}, one-se "
            f"{out_se.min_aic.d}; 100 bags {t_bags:.2f} s")
    record("sindy_grid.d1_one_se_vs_min", t_se, "s", baseline=t_min, baseline_name="the grid selecting the "
           "criterion's minimum (parsimony: min, no bags)", note=note)
    record("sindy_grid.d1_one_se_bags_vs_min", t_se + t_bags, "s", baseline=t_min,
           baseline_name="the grid selecting the criterion's minimum (parsimony: min, no bags)", note=note)


def record_per_equation_alpha(demo: Demo) -> None:
    """Degree 1 (issue 26): the grid as the stage runs it (one-se-feedback, bags off, the admissibility check) with
    one alpha per equation (``per_equation_alpha: true``, the default) against one alpha for both, same run."""
    t_shared, shared = _timed_stage_grid(demo, per_equation_alpha=False)
    t_per, per = _timed_stage_grid(demo, per_equation_alpha=True)
    same = bool(np.array_equal(shared.min_aic.coefficients * shared.min_aic.support,
                               per.min_aic.coefficients * per.min_aic.support))
    note = (f"shared: {_note(demo, shared)}; per-equation alpha: {len(per.grid.points)} grid points, distinct models "
            f"per fold {[len(m) for m in per.grid.models]}, simulated nonlinearly "
            f"{[int(c.sum()) for c in per.scores.complete]}; same selected coefficients: {same}")
    record("sindy_grid.d1_per_equation_alpha_vs_shared", t_per, "s", baseline=t_shared,
           baseline_name="the same grid with one alpha for both equations (per_equation_alpha: false)", note=note)


def _timed_stage_grid(demo: Demo, **options: Any) -> tuple[float, GridOutcome]:
    """The grid as the stage calls it (screened scoring, the admissibility check at the data's time step), with
    ``options`` (parsimony, per_equation_alpha) over the stage's defaults; (wall seconds, outcome)."""
    p = demo.params
    dt = min(float(np.median(np.diff(c.t))) for c in demo.eval_cases.values())
    sim = replace(demo.simulator, rom_kwargs=demo.simulator.rom_kwargs | {"admissibility_dt": dt})
    kwargs = {"parsimony": p.parsimony} | options
    t0 = time.perf_counter()
    out = sindy_grid(demo.features, demo.folds, demo.eval_cases, demo.terms, p.threshold.array(), p.alpha.array(),
                     sim, normalize=tuple(p.normalize_columns), per_equation=p.per_equation, max_iter=p.max_iter,
                     chunk_size=p.chunk_size, per_sample=p.per_sample, criterion=p.criterion, screening=True,
                     **kwargs)
    return time.perf_counter() - t0, out


def _sim_args(demo: Demo) -> tuple[Any, ...]:
    s = demo.simulator
    return s.terms, s.structure, s.ref, s.rom_kwargs


def _note(demo: Demo, out: GridOutcome) -> str:
    return (f"{len(demo.terms)} terms, criterion {demo.params.criterion}, {len(out.grid.points)} grid points, "
            "distinct models per fold "
            f"{[len(m) for m in out.grid.models]}, simulated nonlinearly {[int(c.sum()) for c in out.scores.complete]}")


if __name__ == "__main__":
    if sys.argv[1:2] == ["--per-equation-alpha"]:  # that record alone (README, parsimony section)
        with tempfile.TemporaryDirectory(prefix="bench_sindy_grid_") as tmp, threadpool_limits(1):
            record_per_equation_alpha(load_demo(Path(tmp))[0].degree1())
    else:
        main()
