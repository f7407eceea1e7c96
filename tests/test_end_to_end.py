"""End to end on synthetic data with a known answer: the pipeline identifies the truth back.

The references are the paper's published models (Eq. 14; Eq. 16 with h''/b for its second term)
and the synthetic LPV truth's known frozen-p zero crossing (p0 = 20 deg), not numbers the
pipeline produced.
"""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from svgpipe.config import load_config
from svgpipe.pipeline.progress import Reporter
from svgpipe.pipeline.runner import Runner
from svgpipe.synth.generate import synthesize

ROOT = Path(__file__).resolve().parents[1]
EQ14 = {
    "dCL": {"h_ddot_b": -0.0992, "zK_dot_ug_uinf": 6.21},
    "dCM": {"zW_dot_hdot_b": -0.0485, "zK_dot_ug_uinf": 1.64},
}
P0_RAD = np.deg2rad(20.0)  # the synthetic SVG truth's zero crossing (svgpipe.synth.svg_truth.paper_like_svg_truth)

GUST_CONFIG = """\
pipeline: {pipeline}
data: {data}
output: {output}
ingest:
  columns: {{CL: cl, CM: cm, h: heave, theta: pitch, theta_svg: svg-angle}}
  units: {{h: m, theta: rad, theta_svg: deg}}
steady: {{source: steady-case}}
sindy-grid:
{grid}  holdout: {holdout}
{extra}"""
COARSE_GRID = """\
  threshold: {logspace: [-4, 1, 11]}
  alpha: {logspace: [-8, 0, 5]}
"""
"""The test suite's grid: thresholds every half decade, alpha every 2 decades (the default: 26 x 17)."""


def run_config(text: str, path: Path, **kwargs) -> Path:
    path.write_text(textwrap.dedent(text))
    cfg = load_config(path)
    Runner(cfg, Reporter(quiet=True)).run(**kwargs)
    return cfg.output_dir


def gust_run(tmp: Path, preset: str, holdout: list[str], extra: str = "", grid: str = COARSE_GRID, **synth) -> Path:
    data = tmp / "data"
    synthesize(preset, data, **synth)
    text = GUST_CONFIG.format(pipeline=ROOT / "pipelines" / "gust.yaml", data=data, output=tmp / "run",
                              holdout=json.dumps(holdout), extra=extra, grid=grid)
    return run_config(text, tmp / "config.yaml")


def nonzero(model: dict) -> dict[str, dict[str, float]]:
    return {state: {t: c for t, c in zip(model["terms"], row, strict=True) if c != 0.0}
            for state, row in zip(model["states"], model["coefficients"], strict=True)}


def assert_eq14(model: dict, rtol: float) -> None:
    found = nonzero(model)
    for state, truth in EQ14.items():
        assert set(found[state]) == set(truth), f"{state}: support {sorted(found[state])} is not Eq. 14's"
        for term, value in truth.items():
            assert found[state][term] == pytest.approx(value, rel=rtol), (state, term)


@pytest.mark.slow
def test_eq14_without_noise_gives_back_eq14_within_half_a_percent(tmp_path: Path) -> None:
    run = gust_run(tmp_path, "paper-eq14", [], dt=1e-3)
    assert_eq14(json.loads((run / "models" / "gust_min_aic.json").read_text()), rtol=0.005)


@pytest.mark.slow
def test_eq16_min_aic_model_predicts_held_out_cases(tmp_path: Path) -> None:
    """A dense truth (all 16 terms of Eq. 16). Eq. 11 as printed cannot select it: with the log term
    weighted 2 each extra term must cut the mean relative error by a factor e, and summing the states
    before normalizing hides dC_M; it picks z_K' alone in each equation (held-out NRMSE ~0.25). The
    variant with per-state errors and an effective sample weight of 8 keeps the true support."""
    held_out = ["gust_k0p2_neg", "gust_k0p8_pos"]
    run = gust_run(tmp_path, "paper-eq16", held_out, dt=1e-3,
                   extra="  criterion: eq11\n  aic_errors: per-state\n  aic_log_weight: 8\n")
    model = json.loads((run / "models" / "gust_min_aic.json").read_text())
    assert model["metadata"]["held_out"] == held_out
    assert not set(held_out) & set(model["metadata"]["cases"])
    for cid in held_out:
        errors = model["metadata"]["per_case_nrmse"][cid]
        assert errors["held_out"]
        assert errors["dCL"] < 0.02 and errors["dCM"] < 0.02, (cid, errors)


# ---------------------------------------------------------------------------------------------- the demo
@pytest.fixture(scope="session")  # session: survives the worker switching modules in between
def demo(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """configs/demo.yaml (bundled warts + noise data, the whole pipeline), into a temporary run folder."""
    tmp = tmp_path_factory.mktemp("demo")
    text = (ROOT / "configs" / "demo.yaml").read_text()
    text = text.replace("pipeline: gust-svg", f"pipeline: {ROOT / 'pipelines' / 'gust-svg.yaml'}")
    text = text.replace("data: ../data/demo", f"data: {ROOT / 'data' / 'demo'}")
    text = text.replace("output: ../runs/demo", f"output: {tmp / 'run'}")
    return run_config(text, tmp / "demo.yaml")


@pytest.mark.slow
@pytest.mark.xdist_group("demo")
def test_demo_gust_model_is_eq14_within_two_percent(demo: Path) -> None:
    assert_eq14(json.loads((demo / "models" / "gust_min_aic.json").read_text()), rtol=0.02)


@pytest.mark.slow
@pytest.mark.xdist_group("demo")
def test_demo_lpv_predicts_the_held_out_svg_case_and_lti_does_not(demo: Path) -> None:
    lpv = json.loads((demo / "models" / "svg_lpv_min_aic.json").read_text())
    held = [c for c, v in lpv["metrics"]["validation"].items() if v["held_out"]]
    assert held == ["svg_step45"]
    errors = lpv["metrics"]["validation"]["svg_step45"]
    # total loads of the coupled ROM (structure + gust model + SVG model) from zero initial condition
    assert errors["rom_lpv_dCL"] < 0.05 and errors["rom_lpv_dCM"] < 0.05, errors
    # the best (output-error) LTI model of the same size is clearly worse on the same case
    assert errors["rom_lti_dCL"] > 3 * errors["rom_lpv_dCL"]
    assert errors["rom_lti_dCM"] > 3 * errors["rom_lpv_dCM"]


@pytest.mark.slow
@pytest.mark.xdist_group("demo")
def test_demo_frozen_zeros_cross_into_the_right_half_plane_at_large_deployment(demo: Path) -> None:
    frozen = pd.read_parquet(demo / "artifacts" / "lpv" / "frozen.parquet")
    lift = frozen[(frozen["gust_model"] == "min_aic") & (frozen["kind"] == "zero_dCL")]
    small = lift[lift["p"] < 0.5 * P0_RAD]
    large = lift[lift["p"] > 2.0 * P0_RAD]
    assert len(small) and len(large)
    assert (small["re"] < 0).all(), "a right-half-plane zero at small deployment"
    assert (large.groupby("p")["re"].max() > 0).all(), "no right-half-plane zero at large deployment"
    crossing = json.loads((demo / "models" / "svg_lpv_min_aic.json").read_text())["metrics"]["rhp_zero_dCL_from_p"]
    assert crossing == pytest.approx(P0_RAD, rel=0.15)


@pytest.mark.slow
@pytest.mark.xdist_group("demo")
def test_demo_writes_models_report_and_manifest(demo: Path) -> None:
    index = json.loads((demo / "models" / "index.json").read_text())
    names = json.dumps(index)
    for name in ("gust_min_aic", "gust_overfit", "svg_lpv_min_aic", "svg_lpv_overfit"):
        assert name in names
        assert (demo / "models" / f"{name}.json").stat().st_size > 0
    page = demo / "report" / "index.html"
    assert page.stat().st_size > 1000
    assert len(list((demo / "report").glob("*.png"))) >= 8
    manifest = json.loads((demo / "manifest.json").read_text())
    assert all(entry["status"] == "done" for entry in manifest["stages"].values())
    warnings = [w for entry in manifest["stages"].values() for w in entry["warnings"]]
    assert any("restart" in w for w in warnings) and any("truncated" in w for w in warnings)


# ------------------------------------------- issue 13: the default identification (BIC with effective samples);
# references are the truths' own coefficients (the paper's Eq. 14 and Eq. 16) and the 3-term Kuessner function
EQ16_NAMES = ("theta_dot", "h_ddot_b", "theta_ddot", "zW_dot_theta", "zW_dot_hdot_b", "zW_dot_theta_dot",
              "ug_dot_uinf", "zK_dot_ug_uinf")
EQ16 = {"dCL": dict(zip(EQ16_NAMES, (57.8, -0.241, 6.22, -14.6, 0.332, -12.2, 0.733, 3.827), strict=True)),
        "dCM": dict(zip(EQ16_NAMES, (2.87, 0.00664, 0.162, 5.16, -0.0490, -0.329, 0.190, 1.08), strict=True))}


@pytest.mark.slow
def test_eq14_with_warts_default_config_exact_support_within_one_percent(tmp_path: Path) -> None:
    run = gust_run(tmp_path, "paper-eq14", [], warts=True)
    assert_eq14(json.loads((run / "models" / "gust_min_aic.json").read_text()), rtol=0.01)


@pytest.mark.slow
def test_eq14_with_warts_and_noise_default_form_exact_support_within_two_percent(tmp_path: Path) -> None:
    """The default settings (integral form, bic-eff, one-se-feedback) on this test's coarse grid (half-decade
    thresholds, alpha every 2 decades), noise 5e-4: Eq. 14's support within 2 % (issue 26). With one alpha shared
    by both equations no grid point had it (dC_L' reaches it only at alpha <= 1e-6, dC_M' only at 1e-4) and 5 small
    dC_L' terms came in; each equation's own alpha (svgpipe.ident.sindy.grid) gives it."""
    run = gust_run(tmp_path, "paper-eq14", [], warts=True, noise=5e-4)
    assert_eq14(json.loads((run / "models" / "gust_min_aic.json").read_text()), rtol=0.02)


def eight_case_design():
    """8 gust cases k = 0.1 ... 2 alternating in sign, 0.3 s tails, a short steady case (bench/parsimony_study.py's
    design, bench.bench_accuracy.bench_design)."""
    from svgpipe.synth.design import eight_case_design

    return eight_case_design("eight-cases")


@pytest.mark.slow
def test_eq14_with_noise_2e3_default_settings_exact_support_within_one_percent(tmp_path: Path) -> None:
    """Noise 2e-3 (4x the above) on the parsimony study's 8-case design (2 held out), every setting the default
    (grid 26 thresholds x 17 alphas): Eq. 14's support, within 1 % (measured 0.21 %, z_W'(h'/b)); no load feedback.
    With one alpha for both equations the integral form added 5 dC_L' terms here (theta', theta'', u_g'/u_inf,
    z_W'(h'/b), z_W'(theta')): dC_L' has the truth's support only at alpha <= 3e-5, dC_M' only at alpha >= 1e-4 (a
    nearly cancelling dC_L, dC_M pair in its first least-squares fit that only the ridge removes), so no grid point
    had both. (On the 16-case default design at this noise dC_M' keeps h''/b, theta', u_g'/u_inf: its truth is on
    no (normalize, alpha, threshold) STLSQ path in every fold; README, "What the default still misses".)"""
    run = gust_run(tmp_path, "paper-eq14", ["gust_k0p6_pos", "gust_k1p5_neg"], grid="", warts=True, noise=2e-3,
                   design=eight_case_design())
    assert_eq14(json.loads((run / "models" / "gust_min_aic.json").read_text()), rtol=0.01)


def oracle_least_squares(run: Path, truth: dict[str, dict[str, float]]) -> dict[tuple[str, str], tuple[float, float]]:
    """Least squares on the truth's own support over all cases of the run's regression (its library's columns and
    targets), the best any selection can do when the columns are exact and the target noise white: per (state,
    term) the estimate and its standard error sigma sqrt(diag (X^T X)^-1), sigma from the residual."""
    lib = json.loads((run / "artifacts" / "library" / "library.json").read_text())
    feats = pd.read_parquet(run / "artifacts" / "library" / "features.parquet")
    column = dict(zip(lib["terms"], lib.get("columns", lib["terms"]), strict=True))
    out = {}
    for state, target in zip(truth, lib.get("targets", ["dCL_dot", "dCM_dot"]), strict=True):
        names = list(truth[state])
        x = feats[[column[t] for t in names]].to_numpy(dtype=float)
        y = feats[target].to_numpy(dtype=float)
        beta = np.linalg.lstsq(x, y, rcond=None)[0]
        res = y - x @ beta
        se = np.sqrt(res @ res / (len(y) - len(names)) * np.diag(np.linalg.inv(x.T @ x)))
        out |= {(state, t): (float(b), float(e)) for t, b, e in zip(names, beta, se, strict=True)}
    return out


@pytest.mark.slow
def test_eq16_with_noise_default_form_recovers_the_support(tmp_path: Path) -> None:
    """The dense overfit model as truth, noise 5e-4, the default settings: every one of its 16 terms and no other
    (Eq. 11 as printed keeps 1 to 3 of them), and the coefficients ARE least squares on the truth's support over all
    cases (oracle_least_squares: nothing a selection could do better). Within the issue's 2 % where these data
    allow it: the oracle's standard errors are 0.1-0.3 % on dC_L' but 3.4 / 7.5 / 4.1 / 4.4 % on theta', h''/b,
    theta'', z_W'(theta') of dC_M' (1.8 % on z_W'(h'/b); measured on this design, 16 cases), so a term is held to
    max(2 %, 3 standard errors): 2 % is not in these data for those four (the estimate is 4.3 / 8.4 / 1.8 / 1.8 %
    off, within 1.3 standard errors; a 2 % standard error on h''/b needs ~14 times the data, or a quarter of the
    noise)."""
    run = gust_run(tmp_path, "paper-eq16", [], warts=True, noise=5e-4)
    found = nonzero(json.loads((run / "models" / "gust_min_aic.json").read_text()))
    oracle = oracle_least_squares(run, EQ16)
    for state, truth in EQ16.items():
        assert set(found[state]) == set(truth), f"{state}: support {sorted(found[state])}"
        for term, value in truth.items():
            best, se = oracle[state, term]
            assert found[state][term] == pytest.approx(best, rel=1e-8), (state, term)
            assert found[state][term] == pytest.approx(value, rel=max(0.02, 3 * se / abs(value))), (state, term, se)


CLAMPED_HOLDOUT = ["gust_k0p2_neg", "gust_k0p8_pos"]


def _clamped_kuessner_truth(path: Path) -> Path:
    """The potential-flow preset's loads on a clamped wing, dC_L = eta 2 pi K[u_g/u_inf], dC_M = eta pi/2 K[...]
    (eta = 0.9, the 3-term Kuessner function; svgpipe.synth.potential), as a gust-model truth file."""
    from svgpipe.models.gust_file import GustModelFile, gust_model_to_dict
    from svgpipe.physics.indicial import KUESSNER_3TERM
    from svgpipe.physics.rom_types import GustModel

    eta = 0.9
    gm = GustModelFile(GustModel(("zK_dot_ug_uinf",), np.array([[eta * 2 * np.pi], [eta * np.pi / 2]])),
                       kuessner=KUESSNER_3TERM, mode="clamped")
    path.write_text(json.dumps(gust_model_to_dict(gm)))
    return path


def test_clamped_kuessner_truth_is_the_potential_preset_on_a_clamped_wing() -> None:
    """The truth file of the clamped test below gives the loads of svgpipe.synth.potential's model with the
    wing clamped (its own solve_ivp integration, not the ROM), so it stands for `synth potential --structure
    clamped` in the clamped tests below (the ROM-based truth is 10x faster to generate)."""
    import tempfile

    from svgpipe.physics.gust import gust_1cos, gust_H_from_k
    from svgpipe.physics.reference import Reference
    from svgpipe.physics.rom_types import CaseForcing
    from svgpipe.physics.structure import PAPER_STRUCTURE
    from svgpipe.synth.design import GustCase
    from svgpipe.synth.potential import PotentialFlowModel, potential_rom
    from svgpipe.synth.truth import resolve_truth, simulate_cases

    ref = Reference()
    case = GustCase("g", 0.4, -1, 7.62, 0.05, 0.3)
    with tempfile.TemporaryDirectory() as tmp:
        truth = resolve_truth(_clamped_kuessner_truth(Path(tmp) / "truth.json"))
        ours = simulate_cases(truth, [case], 1e-3, structure="clamped")[0]
    ug, ugd = gust_1cos(ours.t, amplitude=-7.62, H=gust_H_from_k(0.4, ref), t0=0.05, ref=ref)
    pot = potential_rom(PotentialFlowModel(), [CaseForcing(t=ours.t, u_g=np.asarray(ug), u_g_dot=np.asarray(ugd))],
                        structure=PAPER_STRUCTURE, ref=ref, mode="clamped")
    scale = np.max(np.abs(ours.dCL))
    np.testing.assert_allclose(ours.dCL, pot.dCL[0, 0], atol=2e-5 * scale)
    np.testing.assert_allclose(ours.dCM, pot.dCM[0, 0], atol=2e-5 * scale)


@pytest.fixture(scope="session")  # session: survives the worker switching modules in between
def clamped_runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The clamped potential-flow data (3-term Kuessner truth, Fluent warts) run with indicial fixed and fit."""
    tmp = tmp_path_factory.mktemp("clamped")
    data = tmp / "data"
    synthesize(_clamped_kuessner_truth(tmp / "truth.json"), data, warts=True, structure="clamped")
    truth = json.loads((data / "truth.json").read_text())
    cols = json.dumps(truth["ingest"]["columns"])
    units = json.dumps(truth["ingest"]["units"])
    out = {}
    for name, extra in (("fixed", ""), ("fit", "library: {indicial: fit}\n")):
        text = GUST_CONFIG.format(pipeline=ROOT / "pipelines" / "gust.yaml", data=data, output=tmp / name,
                                  holdout=json.dumps(CLAMPED_HOLDOUT), extra="structure: clamped\n" + extra,
                                  grid=COARSE_GRID)
        text = text.replace("  columns: {CL: cl, CM: cm, h: heave, theta: pitch, theta_svg: svg-angle}\n"
                            "  units: {h: m, theta: rad, theta_svg: deg}\n", f"  columns: {cols}\n  units: {units}\n")
        out[name] = run_config(text, tmp / f"{name}.yaml")
    return out


def _held_out_nrmse(run: Path) -> float:
    errors = json.loads((run / "models" / "gust_min_aic.json").read_text())["metadata"]["per_case_nrmse"]
    return max(max(errors[c]["dCL"], errors[c]["dCM"]) for c in CLAMPED_HOLDOUT)


def _gust_step_response(model: dict, s: np.ndarray) -> np.ndarray:
    """The model's dC_L response to a unit step of u_g/u_inf at s = 0 over its final value: its Kuessner
    function zK' plus what its u_g'/u_inf term feeds through (the data cannot tell the two apart, so with
    psi(0) = 0 held the truth's feed-through psi(0) = 0.08 is carried by that term)."""
    from svgpipe.physics.indicial import IndicialFunction

    k = model["indicial"]["kuessner"]
    psi = IndicialFunction("model", tuple(k["amplitudes"]), tuple(k["rates"]))
    coef = dict(zip(model["terms"], model["coefficients"][0], strict=True))
    xk, xu = coef.get("zK_dot_ug_uinf", 0.0), coef.get("ug_dot_uinf", 0.0)
    return (xk * psi(s) + xu * (s >= 0)) / (xk + xu)


@pytest.mark.slow
@pytest.mark.xdist_group("clamped")
def test_clamped_indicial_fit_halves_the_held_out_error_and_finds_the_kuessner_function(clamped_runs) -> None:
    from svgpipe.physics.indicial import KUESSNER_3TERM

    fixed, fit = _held_out_nrmse(clamped_runs["fixed"]), _held_out_nrmse(clamped_runs["fit"])
    assert fit <= 0.5 * fixed, (fit, fixed)
    model = json.loads((clamped_runs["fit"] / "models" / "gust_min_aic.json").read_text())
    s = np.linspace(0.0, 20.0, 2001)
    # psi(0) = 0 is held and the first fit is around z_K' alone: the truth's non-physical feed-through psi(0) = 0.08
    # is not represented unless a u_g'/u_inf term earns its place; past one semichord the step response is the truth's
    late = s >= 1.0
    assert np.max(np.abs(_gust_step_response(model, s) - KUESSNER_3TERM(s))[late]) <= 0.01
    k = model["indicial"]["kuessner"]
    assert len(k["rates"]) == 3 and sum(k["amplitudes"]) == pytest.approx(1.0)  # psi(0) = 0 held
    # the lift slope: the final value of the step response, 0.9 * 2 pi
    coef = dict(zip(model["terms"], model["coefficients"][0], strict=True))
    assert coef.get("zK_dot_ug_uinf", 0.0) + coef.get("ug_dot_uinf", 0.0) == pytest.approx(0.9 * 2 * np.pi, rel=0.01)
    fixed_model = json.loads((clamped_runs["fixed"] / "models" / "gust_min_aic.json").read_text())
    assert fixed_model["indicial"]["kuessner"] == {"amplitudes": [0.5, 0.5], "rates": [0.13, 1.0]}
    assert np.max(np.abs(_gust_step_response(fixed_model, s) - KUESSNER_3TERM(s))) > 0.02
