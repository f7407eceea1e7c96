"""Screened scoring of the STLSQ grid (linear screen + nonlinear contenders) against full scoring.

The screened scoring must select exactly what the full scoring selects, with the same AIC-hat (to the bit)
for every model it simulates nonlinearly; it may only skip models that cannot win.
"""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from svgpipe.config import load_config
from svgpipe.ident.sindy.folds import stratified_case_folds
from svgpipe.ident.sindy.grid import case_lsq, fold_lsq, stlsq_grid
from svgpipe.ident.sindy.scores import score_supports
from svgpipe.ident.sindy.scoring import ScoreTask, score_task
from svgpipe.ident.sindy.selection import grid_table, summary_table
from svgpipe.ident.sindy.simulator import CoupledRomSimulator, EvalCase
from svgpipe.pipeline.progress import Reporter
from svgpipe.pipeline.runner import Runner
from svgpipe.synth.design import PAPER_GUST_AMPLITUDE, Design, GustCase, SteadyCase
from svgpipe.synth.generate import synthesize

ROOT = Path(__file__).resolve().parents[3]
CONFIG = """\
pipeline: {pipeline}
data: {data}
output: {output}
ingest:
  columns: {{CL: cl, CM: cm, h: heave, theta: pitch, theta_svg: svg-angle}}
  units: {{h: m, theta: rad, theta_svg: deg}}
steady: {{source: steady-case}}
library: {{degree: {degree}}}
sindy-grid:
  threshold: {{logspace: [-4, 1, 11]}}
  alpha: {{logspace: [-8, 0, 5]}}
  scoring: {scoring}
"""


def _run(tmp: Path, data: Path, degree: int, scoring: str) -> Path:
    path = tmp / f"config-{scoring}.yaml"
    path.write_text(textwrap.dedent(CONFIG.format(pipeline=ROOT / "svgpipe" / "pipelines" / "gust.yaml", data=data,
                                                  output=tmp / f"run-{scoring}", degree=degree, scoring=scoring)))
    cfg = load_config(path)
    Runner(cfg, Reporter(quiet=True)).run(until="sindy-grid")
    return cfg.output_dir


def _compare_runs(screened: Path, full: Path) -> pd.DataFrame:
    """Asserts the same selection, model file and grid table rows for the contenders; returns the screened
    grid table."""
    a = pd.read_parquet(screened / "artifacts" / "sindy-grid" / "grid.parquet")
    b = pd.read_parquet(full / "artifacts" / "sindy-grid" / "grid.parquet")
    assert (b["scoring"] == "nonlinear").all()
    nl = (a["scoring"] == "nonlinear").to_numpy()
    assert 0 < nl.sum() < len(a) / 2  # the screen did skip most models, and simulated some
    pd.testing.assert_frame_equal(a[nl].reset_index(drop=True), b[nl].reset_index(drop=True))
    models = [json.loads((run / "models" / "gust_min_aic.json").read_text()) for run in (screened, full)]
    for m in models:
        m["metadata"].pop("config_hash")  # the scoring parameter is part of the config
    assert models[0] == models[1]
    sa = pd.read_parquet(screened / "artifacts" / "sindy-grid" / "scores.parquet")
    sb = pd.read_parquet(full / "artifacts" / "sindy-grid" / "scores.parquet")
    best = sa[sa["selected"]]
    assert len(best) == 1 and best.iloc[0]["scoring"] == "nonlinear"
    assert best.iloc[0]["mean_aic_hat"] == sb[sb["selected"]].iloc[0]["mean_aic_hat"]
    # every point that was not fully simulated is shown worse than the selected one
    assert (sa.loc[sa["scoring"] == "screened", "mean_aic_hat"] > best.iloc[0]["mean_aic_hat"]).all()
    return a


def _design(ks: tuple[float, ...], tail: float) -> Design:
    gust = tuple(GustCase(f"gust_k{k:g}_{'pos' if s > 0 else 'neg'}".replace(".", "p"), k, s, PAPER_GUST_AMPLITUDE,
                          0.05, tail) for k in ks for s in (1, -1))
    return Design("test", gust, (), (SteadyCase("steady", 0.1),))


@pytest.mark.slow
def test_screened_selects_as_full_on_demo_like_data(tmp_path: Path) -> None:
    """paper-eq14 with Fluent warts and the demo's noise (16 Table-4 gusts, dt = 1 ms), degree 1."""
    data = tmp_path / "data"
    synthesize("paper-eq14", data, warts=True, noise=5e-4, dt=1e-3,
               design=_design((0.05, 0.1, 0.2, 0.4, 0.6, 0.8, 1.0, 2.0), 0.5))
    table = _compare_runs(_run(tmp_path, data, 1, "screened"), _run(tmp_path, data, 1, "full"))
    assert table["diverged"].any()  # the grid reaches unstable models too


@pytest.mark.slow
def test_screened_selects_as_full_on_a_degree2_truth_with_a_quadratic_term(tmp_path: Path) -> None:
    """Eq. 14 plus 0.3 z_K'(u_g/u_inf)^2 in dC_L' (lift grows faster than linearly with the gust): the
    degree-2 library (65 terms) finds the quadratic term, and the screen (which drops it) does not mislead
    the selection."""
    from svgpipe.models.gust_file import gust_model_to_dict
    from svgpipe.synth.paper_models import paper_eq14_model

    truth = gust_model_to_dict(paper_eq14_model())
    truth["terms"] = [*truth["terms"], "zK_dot_ug_uinf^2"]
    truth["coefficients"] = [[*row, c] for row, c in zip(truth["coefficients"], (0.3, 0.0), strict=True)]
    (tmp_path / "truth.json").write_text(json.dumps(truth))
    data = tmp_path / "data"
    synthesize(tmp_path / "truth.json", data, noise=5e-4, dt=1e-3, design=_design((0.2, 0.4, 0.8, 2.0), 0.3))
    screened = _run(tmp_path, data, 2, "screened")
    _compare_runs(screened, _run(tmp_path, data, 2, "full"))
    model = json.loads((screened / "models" / "gust_min_aic.json").read_text())
    cl = dict(zip(model["terms"], model["coefficients"][0], strict=True))
    assert len(model["terms"]) == 65 and cl["zK_dot_ug_uinf^2"] == pytest.approx(0.3, rel=0.02)


def _eq14_grid(t0: float, noise: float):
    """Eq. 14 data from the coupled ROM (4 ms steps, 8 gusts), its STLSQ grid and the eval cases per fold."""
    features, folds, evals, terms, sim = _eq14_data(t0, noise)
    data = case_lsq(features)
    grid = stlsq_grid([fold_lsq(data, f.train) for f in folds], terms, np.logspace(-4, 1, 9), np.logspace(-8, 0, 4))
    return grid, [[evals[c] for c in f.eval] for f in folds], sim


def _eq14_data(t0: float, noise: float):
    """Eq. 14 features (derivative form, 1 % noise on the targets), folds, eval cases (with ``noise`` on the loads),
    the library terms and the simulator."""
    from svgpipe.ident.sindy.library import case_features, library_terms
    from svgpipe.models.gust_file import coefficients_over
    from svgpipe.physics.gust import gust_1cos, gust_H_from_k
    from svgpipe.physics.reference import Reference
    from svgpipe.physics.rom import coupled_rom
    from svgpipe.physics.rom_types import CaseForcing
    from svgpipe.physics.structure import PAPER_STRUCTURE
    from svgpipe.synth.paper_models import paper_eq14_model

    ref, terms = Reference(), library_terms()
    xi = coefficients_over(paper_eq14_model(), terms)
    ids, signs, ks, forcing = [], [], [], []
    for sgn in (1, -1):
        for k in (0.1, 0.4, 0.8, 2.0):
            H = float(gust_H_from_k(k, ref))
            t = np.arange(0.0, t0 + 2 * H / ref.u_inf + 0.4, 4e-3)
            ug, ugd = gust_1cos(t, amplitude=sgn * 7.62, H=H, t0=t0, ref=ref)
            forcing.append(CaseForcing(t, ug, ugd))
            ids.append(f"g{sgn}{k}")
            signs.append(sgn)
            ks.append(k)
    res = coupled_rom(terms, xi[None], forcing, structure=PAPER_STRUCTURE, ref=ref)
    rng = np.random.default_rng(0)
    features, evals = {}, {}
    for i, cid in enumerate(ids):
        n = forcing[i].t.size
        sig = {k: getattr(res, k)[0, i, :n] for k in ("dCL", "dCM", "h", "theta", "h_dot", "theta_dot",
                                                        "h_ddot", "theta_ddot")}
        sig.update(u_g=forcing[i].u_g, u_g_dot=forcing[i].u_g_dot, dCL_dot=sig["dCL"], dCM_dot=sig["dCM"])
        theta, _ = case_features(forcing[i].t, sig, ref, terms)
        y = theta @ xi.T
        features[cid] = (theta, y + 0.01 * y.std(axis=0) * rng.standard_normal(y.shape))
        x = np.column_stack([sig["dCL"], sig["dCM"]]) + noise * rng.standard_normal((n, 2))
        evals[cid] = EvalCase(cid, forcing[i].t, x, forcing[i])
    folds = stratified_case_folds(ids, signs, ks, folds=2, eval_fraction=0.25)
    return features, folds, evals, terms, CoupledRomSimulator(tuple(terms), PAPER_STRUCTURE, ref)


@pytest.mark.parametrize("criterion", ["eq11", "bic-eff", "aicc-eff"])
@pytest.mark.parametrize("t0, noise", [(0.0, 0.0), (0.04, 1e-3)], ids=["no-rest-samples", "noisy-rest-samples"])
def test_score_supports_screened_equals_full(t0: float, noise: float, criterion: str) -> None:
    """Without samples at rest (gust at t = 0, no noise) only the running bounds prune; with a noisy quiet
    start the rest bound does most of it. Either way: same best point, same scores for simulated models; with
    an effective-sample criterion the same reference (the fold's best model per state) too."""
    grid, ev, sim = _eq14_grid(t0, noise)
    full = score_supports(grid, ev, sim, chunk_size=32, screening=False, criterion=criterion)
    scr = score_supports(grid, ev, sim, chunk_size=32, screening=True, criterion=criterion)
    if criterion != "eq11":
        for f in range(grid.n_folds):
            np.testing.assert_array_equal(scr.reference[f], full.reference[f])
            np.testing.assert_array_equal(scr.stats[f][scr.complete[f]], full.stats[f][scr.complete[f]])
    simulated = 0
    for f in range(grid.n_folds):
        done = scr.complete[f]
        simulated += int(done.sum())
        np.testing.assert_array_equal(scr.aic_hat[f][done], full.aic_hat[f][done])
        np.testing.assert_array_equal(scr.errors[f][done], full.errors[f][done])
    assert 0 < simulated < grid.n_models
    s_full, s_scr = summary_table(grid_table(grid, full)), summary_table(grid_table(grid, scr))
    best = s_full["mean_aic_hat"].idxmin()
    assert s_scr["mean_aic_hat"].idxmin() == best and s_scr.loc[best, "scoring"] == "nonlinear"
    assert s_scr.loc[best, "mean_aic_hat"] == s_full.loc[best, "mean_aic_hat"]
    others = s_scr.drop(index=best)
    assert (others.loc[others["scoring"] == "screened", "mean_aic_hat"] > s_full.loc[best, "mean_aic_hat"]).all()


def test_a_stopped_model_gets_a_lower_bound_of_its_aic() -> None:
    """Bounded tasks: a model whose running error passes its bound stops early, and the AIC-hat it reports
    (the rest of each case counted as error-free) is below its full AIC-hat; without a bound it is exact."""
    grid, ev, sim = _eq14_grid(0.04, 1e-3)
    models = grid.models[0][:40]
    coef, d = np.stack([m.coefficients for m in models]), np.array([m.d for m in models])
    full = score_task(ScoreTask(0, 0, coef, d, tuple(ev[0]), sim))
    exact = score_task(ScoreTask(0, 0, coef, d, tuple(ev[0]), sim, kind="bounded"))
    np.testing.assert_array_equal(exact.aic_hat, full.aic_hat)
    assert exact.complete.all()
    tight = np.full(len(models), -50.0)  # an AIC-hat below any model's: every model leaves after its first block
    cut = score_task(ScoreTask(0, 0, coef, d, tuple(ev[0]), sim, kind="bounded", bounds=tight,
                               models=np.arange(len(models))))
    stopped = ~cut.complete
    assert stopped.sum() >= len(models) - int(full.diverged.sum())
    assert np.all(cut.aic_hat[stopped] < full.aic_hat[stopped])
    assert np.all(cut.errors[stopped] <= full.errors[stopped])


@pytest.mark.parametrize("rule", ["one-se", "one-se-feedback"])
def test_the_one_se_rules_pick_and_admit_the_same_points_screened_and_full(rule: str) -> None:
    """The one-SE rules may pick any point sparser than the minimum, however far its lower bound is above the
    minimum (with two evaluation pairs a point far worse on one case is within one SE when it is better on the
    other): the screen simulates those points, so the pick, its note (admitted_points too) and the scores of
    every point sparser than the minimum are the full scoring's."""
    from svgpipe.ident.sindy.parsimony import sparser_than_minimum
    from svgpipe.ident.sindy.selection import ranked_points, sindy_grid

    features, folds, evals, terms, sim = _eq14_data(0.04, 1e-3)
    out = {screen: sindy_grid(features, folds, evals, terms, np.logspace(-4, 1, 9), np.logspace(-8, 0, 4), sim,
                              chunk_size=32, criterion="bic-eff", parsimony=rule, screening=screen)
           for screen in (True, False)}
    scr, full = out[True], out[False]
    assert scr.min_aic.hyperparameters == full.min_aic.hyperparameters
    assert scr.min_aic.metadata["parsimony"] == full.min_aic.metadata["parsimony"]
    np.testing.assert_array_equal(scr.min_aic.coefficients, full.min_aic.coefficients)
    sparser = sparser_than_minimum(full.summary, full.table, ranked_points(full.summary).iloc[:1], terms, rule)
    assert (scr.summary.loc[sparser, "scoring"] == "nonlinear").all()
    np.testing.assert_array_equal(scr.summary.loc[sparser, "mean_aic_hat"], full.summary.loc[sparser, "mean_aic_hat"])
    if rule == "one-se":  # the case the screen used to get wrong: sparser points exist, and some are admitted
        assert sparser.sum() > 0 and full.min_aic.metadata["parsimony"]["admitted_points"] > 1
    assert (scr.summary["scoring"] == "screened").any()  # the denser points are still left to the screen
