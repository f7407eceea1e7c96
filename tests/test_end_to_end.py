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
  threshold: {{logspace: [-4, 1, 11]}}
  alpha: {{logspace: [-8, 0, 5]}}
  holdout: {holdout}
{extra}"""


def run_config(text: str, path: Path, **kwargs) -> Path:
    path.write_text(textwrap.dedent(text))
    cfg = load_config(path)
    Runner(cfg, Reporter(quiet=True)).run(**kwargs)
    return cfg.output_dir


def gust_run(tmp: Path, preset: str, holdout: list[str], extra: str = "", **synth) -> Path:
    data = tmp / "data"
    synthesize(preset, data, **synth)
    text = GUST_CONFIG.format(pipeline=ROOT / "pipelines" / "gust.yaml", data=data, output=tmp / "run",
                              holdout=json.dumps(holdout), extra=extra)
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
                   extra="  aic_errors: per-state\n  aic_log_weight: 8\n")
    model = json.loads((run / "models" / "gust_min_aic.json").read_text())
    assert model["metadata"]["held_out"] == held_out
    assert not set(held_out) & set(model["metadata"]["cases"])
    for cid in held_out:
        errors = model["metadata"]["per_case_nrmse"][cid]
        assert errors["held_out"]
        assert errors["dCL"] < 0.02 and errors["dCM"] < 0.02, (cid, errors)


# ---------------------------------------------------------------------------------------------- the demo
@pytest.fixture(scope="module")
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
