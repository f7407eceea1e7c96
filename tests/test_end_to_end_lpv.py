"""End to end (issue 14's done list): ``svgpipe synth`` an LPV truth with Fluent warts and noise 5e-4, then
``svgpipe run`` with the default ``lpv`` settings (``scheduling: auto``, ``states: auto``), up to the ``lpv`` stage.

Truths (``svgpipe.synth.svg_truth``, through a truth JSON with its ``lpv.scheduling`` keys, the gust model the
paper's Eq. 14): (a) p = u = z_K(theta_SVG), 2 states (the paper's form, ``paper_like_svg_truth``); (b) p =
theta_SVG, u = z_K(theta_SVG), 3 states, B_1 = 0 (``angle_scheduled_svg_truth``); (c) p = (z_K(theta_SVG), heave
h), 2 states, coupled with the free wing (``heave_coupled_svg_truth``). The full design's four SVG schedules, the
45 deg step held out; a small STLSQ grid and a second-order LTI diagnosis keep each run short.

References, none produced by the pipeline: the truth's own scheduling signals and state count, and its clean
(noise-free) total loads of the held-out case (``synth.truth.simulate_cases``, the coupled truth at its fixed
point), against which the coupled ROM of the stage's validation (structure + identified gust model + identified
LPV model, SVG schedule only, zero initial condition) must have NRMSE < 1 % in dC_L and dC_M. Against the
measured (noisy) totals the stage's own NRMSE includes the noise floor (5e-4 of a dC_M of ~0.02: ~2 %).

Issue 27's truths (``NEW_TRUTHS``), noise-free ((d) also with noise 5e-4: ``NOISE``), on ``synth.svg_truth.lpv_design``
(the paper's gust cases; trained on ramps to 45 and 90 deg and steps to 60 and 90 deg, judged on a ramp to 70 and steps
to 30 and 80 deg): (d) p = u = theta_SVG, 3 states (an oscillatory pair and a fast pole, both scheduled); (e) p =
(z_K(theta_SVG), |theta_SVG'|), u = z_K(theta_SVG), 2 states, the rate in D only (found by the forward search's beam
over the first signal: ``ident.lpv.search._Search.forward``); (f) the paper's form. Default settings must export an
admissible model with the truth's signals, input and state count, print no raw numpy warning, and reproduce the three
held-out schedules' clean totals to NRMSE < 1 %.
"""

from __future__ import annotations

import json
import textwrap
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from svgpipe.config import load_config
from svgpipe.ident.metrics import nrmse
from svgpipe.models.gust_file import gust_model_to_dict
from svgpipe.models.lpv_file import lpv_model_from_dict
from svgpipe.physics.lpv import lpv_to_dict
from svgpipe.pipeline.progress import Reporter
from svgpipe.pipeline.runner import Runner
from svgpipe.synth.design import paper_design
from svgpipe.synth.generate import synthesize
from svgpipe.synth.paper_models import paper_eq14_model
from svgpipe.synth.svg_truth import (
    SvgLpvTruth,
    angle_scheduled_svg_truth,
    heave_coupled_svg_truth,
    lpv_design,
    lpv_holdout_ids,
    oscillatory_angle_svg_truth,
    paper_form_svg_truth,
    paper_like_svg_truth,
    rate_scheduled_svg_truth,
)
from svgpipe.synth.truth import resolve_truth, simulate_cases

ROOT = Path(__file__).resolve().parents[1]
HELD_OUT = "svg_step45"
DT = 1e-3
TRUTHS = {
    "a": (lambda: SvgLpvTruth(paper_like_svg_truth()), ("z_K(theta_svg)",), 2),
    "b": (angle_scheduled_svg_truth, ("theta_svg",), 3),
    "c": (heave_coupled_svg_truth, ("z_K(theta_svg)", "h"), 2),
}
CONFIG = """\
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
lpv:
  holdout: {held_out}
"""


def _truth_file(path: Path, svg: SvgLpvTruth) -> Path:
    lpv = {**lpv_to_dict(svg.model), "scheduling": {"p": list(svg.scheduling), "u": svg.input}}
    path.write_text(json.dumps({"gust_model": gust_model_to_dict(paper_eq14_model()), "lpv": lpv}))
    return path


def _run(tmp: Path, svg: SvgLpvTruth) -> Path:
    truth = _truth_file(tmp / "truth_in.json", svg)
    synthesize(truth, tmp / "data", warts=True, noise=5e-4, dt=DT)
    cfg_path = tmp / "config.yaml"
    cfg_path.write_text(textwrap.dedent(CONFIG.format(pipeline=ROOT / "pipelines" / "gust-svg.yaml",
                                                      data=tmp / "data", output=tmp / "run", held_out=f"[{HELD_OUT}]")))
    cfg = load_config(cfg_path)
    Runner(cfg, Reporter(quiet=True)).run(until="lpv")
    return cfg.output_dir


@pytest.fixture(scope="module", params=sorted(TRUTHS))
def truth_run(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> tuple[str, Path, Path]:
    tmp = tmp_path_factory.mktemp(f"lpv_truth_{request.param}")
    return request.param, _run(tmp, TRUTHS[request.param][0]()), tmp / "data"


def _held_out_against_truth(run: Path, data: Path) -> dict[str, float]:
    """NRMSE of the stage's coupled ROM (min-AIC gust model + LPV) on the held-out case against the truth's
    clean total loads on the same samples."""
    pred = pd.read_parquet(run / "artifacts" / "lpv" / "predictions.parquet")
    rom = pred[(pred["case_id"] == HELD_OUT) & (pred["gust_model"] == "min_aic") & (pred["source"] == "rom_lpv")]
    truth = resolve_truth(data / "truth.json")
    case = next(c for c in paper_design().svg if c.case_id == HELD_OUT)
    clean = simulate_cases(truth, [case], DT)[0]
    n = len(rom)
    assert n > 0.95 * len(clean.t)  # the warts cost a few samples at most
    np.testing.assert_allclose(rom["t"].to_numpy(), clean.t[:n], rtol=0, atol=1e-9)
    return {k: nrmse(getattr(clean, k)[:n], rom[k].to_numpy()) for k in ("dCL", "dCM")}


@pytest.mark.slow
@pytest.mark.xdist_group("lpv_truths")
def test_default_settings_select_the_true_signals_and_state_count(truth_run: tuple[str, Path, Path]) -> None:
    """lpv.json and the exported model file of the min-AIC gust model's residuals name the truth's scheduling
    signals (matrix order) and input, and have its state count; the overfit model gets the same structure."""
    name, run, _ = truth_run
    _, signals, n_states = TRUTHS[name]
    summary = json.loads((run / "artifacts" / "lpv" / "lpv.json").read_text())
    for gm in ("min_aic", "overfit"):
        sch = summary[gm]["scheduling"]
        assert (tuple(sch["signals"]), sch["input"], summary[gm]["n_states"]) == (signals, "z_K(theta_svg)",
                                                                                   n_states), (gm, sch)
        model = lpv_model_from_dict(json.loads((run / "models" / f"svg_lpv_{gm}.json").read_text()))
        assert tuple(n for n, _ in model.scheduling.signals) == signals and model.n_states == n_states
    assert summary["min_aic"]["selection"]["criterion"] == "bic-eff"


@pytest.mark.slow
@pytest.mark.xdist_group("lpv_truths")
def test_held_out_schedule_is_reproduced_by_the_coupled_rom(truth_run: tuple[str, Path, Path]) -> None:
    """The held-out 45 deg step: the coupled ROM with the identified models against the truth's clean total loads,
    NRMSE < 1 % in both loads; against the measured loads the stage's NRMSE is at the noise floor (< 3 %), and
    the output-error LTI model of the same size is worse than the LPV model."""
    _, run, data = truth_run
    errors = _held_out_against_truth(run, data)
    assert errors["dCL"] < 0.01 and errors["dCM"] < 0.01, errors
    val = json.loads((run / "artifacts" / "lpv" / "lpv.json").read_text())["min_aic"]["validation"][HELD_OUT]
    assert val["held_out"] is True
    assert val["rom_lpv_dCL"] < 0.03 and val["rom_lpv_dCM"] < 0.03, val
    assert val["rom_lti_dCL"] > val["rom_lpv_dCL"] and val["rom_lti_dCM"] > val["rom_lpv_dCM"], val


# --- issue 27: truths (d) and (f) on four training schedules, judged on three others ---------------------------

NEW_TRUTHS = {
    "d": (oscillatory_angle_svg_truth, ("theta_svg",), "theta_svg", 3),
    "e": (rate_scheduled_svg_truth, ("z_K(theta_svg)", "|theta_svg'|"), "z_K(theta_svg)", 2),
    "f": (paper_form_svg_truth, ("z_K(theta_svg)",), "z_K(theta_svg)", 2),
    "d-noise": (oscillatory_angle_svg_truth, ("theta_svg",), "theta_svg", 3),
}
NOISE = {"d-noise": 5e-4}
"""Measurement noise (std of each written signal, as ``svgpipe synth --noise``) of the truths that have it; 0 else."""
"""Issue 27's truths, noise-free (where effective sample counts are small), synthesized on ``lpv_design``: the
truth's scheduling signals, input and state count."""


def _run_new(tmp: Path, svg: SvgLpvTruth, noise: float = 0.0) -> tuple[Path, list[warnings.WarningMessage]]:
    truth = _truth_file(tmp / "truth_in.json", svg)
    synthesize(truth, tmp / "data", warts=True, noise=noise, dt=DT, design=lpv_design("full"))
    cfg_path = tmp / "config.yaml"
    held = "[" + ", ".join(lpv_holdout_ids()) + "]"
    cfg_path.write_text(textwrap.dedent(CONFIG.format(pipeline=ROOT / "pipelines" / "gust-svg.yaml",
                                                      data=tmp / "data", output=tmp / "run", held_out=held)))
    cfg = load_config(cfg_path)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        Runner(cfg, Reporter(quiet=True)).run(until="lpv")
    return cfg.output_dir, list(caught)


@pytest.fixture(scope="module", params=sorted(NEW_TRUTHS))
def new_truth_run(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
                  ) -> tuple[str, Path, Path, list]:
    tmp = tmp_path_factory.mktemp(f"lpv_truth_{request.param}")
    run, caught = _run_new(tmp, NEW_TRUTHS[request.param][0](), NOISE.get(request.param, 0.0))
    return request.param, run, tmp / "data", caught


@pytest.mark.slow
@pytest.mark.xdist_group("lpv_truths")
def test_new_truths_default_settings_select_the_truth_and_an_admissible_model(new_truth_run) -> None:
    """(d), (e), (f) noise-free and (d) with noise 5e-4, default lpv settings: the exported min-AIC model has the
    truth's signals, input and state count; it is admissible (the frozen A(p) of the exported matrices stable on the
    observed range of its signal, checked here on a grid; its coupled-ROM training NRMSE not above the LTI model's, from
    the model file's own validation); no raw numpy warning was emitted. (e)'s rate reaches 79 rad/s at the 20 ms steps:
    the frozen A(p) is checked on the whole box of both signals' observed ranges."""
    name, run, _, caught = new_truth_run
    _, signals, input_name, n_states = NEW_TRUTHS[name]
    summary = json.loads((run / "artifacts" / "lpv" / "lpv.json").read_text())["min_aic"]
    sch = summary["scheduling"]
    assert (tuple(sch["signals"]), sch["input"], summary["n_states"]) == (signals, input_name, n_states), sch
    model = lpv_model_from_dict(json.loads((run / "models" / "svg_lpv_min_aic.json").read_text()))
    assert tuple(n for n, _ in model.scheduling.signals) == signals and model.scheduling.input[0] == input_name
    assert summary["admissibility"]["admissible"] and summary["admissibility"]["fallback"] is None
    m = model.model.as_multi()
    axes = [np.linspace(*summary["scheduling"]["p_ranges"][s], 50 if len(signals) == 1 else 15) for s in signals]
    for p in np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, len(signals)):
        assert np.max(np.linalg.eigvals(m.A0 + np.tensordot(p, m.Ap, axes=1)).real) < 0, p
    for cid, val in summary["validation"].items():
        if not val["held_out"]:
            assert np.mean([val["rom_lpv_dCL"], val["rom_lpv_dCM"]]) <= np.mean([val["rom_lti_dCL"],
                                                                                  val["rom_lti_dCM"]]), cid
    assert not [w for w in caught if issubclass(w.category, RuntimeWarning)], [str(w.message) for w in caught]


@pytest.mark.slow
@pytest.mark.xdist_group("lpv_truths")
def test_new_truths_held_out_schedules_are_reproduced_by_the_coupled_rom(new_truth_run) -> None:
    """The three schedules never fitted (a ramp to 70 deg, steps to 30 and 80 deg): the coupled ROM with the
    identified models against the truth's clean total loads, NRMSE < 1 % in both loads."""
    _, run, data, _ = new_truth_run
    pred = pd.read_parquet(run / "artifacts" / "lpv" / "predictions.parquet")
    truth = resolve_truth(data / "truth.json")
    for cid in lpv_holdout_ids():
        rom = pred[(pred["case_id"] == cid) & (pred["gust_model"] == "min_aic") & (pred["source"] == "rom_lpv")]
        case = next(c for c in lpv_design("full").svg if c.case_id == cid)
        clean = simulate_cases(truth, [case], DT)[0]
        n = len(rom)
        assert n > 0.95 * len(clean.t)
        errors = {k: nrmse(getattr(clean, k)[:n], rom[k].to_numpy()) for k in ("dCL", "dCM")}
        assert errors["dCL"] < 0.01 and errors["dCM"] < 0.01, (cid, errors)
