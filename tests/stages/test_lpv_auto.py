"""Stage ``lpv`` with the default ``scheduling: auto``, ``states: auto`` on a truth scheduled by the wing's heave.

Data (built here): the heave-coupled 2-state truth (``synth.svg_truth.heave_coupled_svg_truth``: p = (z_K(theta_SVG)
in rad, h in m), u = z_K(theta_SVG)) on four SVG schedules, 4 ms steps, the wing free and Eq. 14 the gust model;
the measured total loads and motion are the truth flown to its fixed point with the free wing (loads from the
motion they cause; ``physics.svg_coupling.svg_fixed_point``), the residual loads (the gust model is exact) the
truth's SVG loads plus noise 5e-4. ``mid_45`` is held out.

References: the truth's signals and state count; the clean measured totals; and for the stage's coupled
validation of a heave-scheduled model an independent fixed point written out here (a plain loop of the
coupled ROM with the exported model file's loads, ``models.loaded``), which the stage must match.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd
import pytest
from stage_inputs import EQ14, U_INF, B, coefficient_rows, nrmse

from svgpipe.errors import InputError
from svgpipe.ident.lpv.library import SvgRecord, scheduling_inputs
from svgpipe.models.equations import lpv_file_equations
from svgpipe.models.gust_file import GustModelFile, gust_model_to_dict
from svgpipe.models.loaded import model_from_dict
from svgpipe.physics.lpv import simulate_lpv
from svgpipe.physics.reference import Reference
from svgpipe.physics.rom import coupled_rom
from svgpipe.physics.rom_types import CaseForcing, GustModel
from svgpipe.physics.structure import paper_structure
from svgpipe.physics.svg_coupling import svg_fixed_point
from svgpipe.pipeline.store import encode
from svgpipe.pipeline.testing import FakeContext
from svgpipe.stages.lpv import LpvParams, _records, lpv
from svgpipe.synth.svg_truth import SVG_SCHEDULES, heave_coupled_svg_truth, svg_angle

REF = Reference()
TERMS = ("theta_dot", "h_ddot_b", "theta_ddot", "zW_dot_theta", "zW_dot_hdot_b", "zW_dot_theta_dot",
         "ug_dot_uinf", "zK_dot_ug_uinf")
COEF = coefficient_rows(EQ14, TERMS)
TRUTH = heave_coupled_svg_truth()
DT = 4e-3
TAU = np.arange(0.0, 1.6 + DT / 2, DT)
CASES = ("fast_step", "mid_45", "slow_ramp", "step60_slow_retract")
HELD_OUT = "mid_45"
GLOBALS = {"reference": {"chord": 2 * B, "u_inf": U_INF}, "structure": {"mode": "free"}}


class Recording(FakeContext):
    """A FakeContext that counts what goes through ``progress`` per label."""

    def __init__(self, globals_: dict[str, Any]) -> None:
        super().__init__(globals_)
        self.steps: dict[str, int] = {}

    def progress(self, items, total=None, label=""):
        for item in items:
            self.steps[label] = self.steps.get(label, 0) + 1
            yield item


def _fly(forcings: list[CaseForcing]) -> Any:
    return coupled_rom(TERMS, COEF[None], forcings, structure=paper_structure(), ref=REF, mode="free")


def _truth_loads(theta: np.ndarray, h: np.ndarray) -> np.ndarray:
    record = SvgRecord(TAU, np.zeros((len(TAU), 2)), theta, np.gradient(theta, TAU), h, np.zeros_like(h))
    P, u = scheduling_inputs(TRUTH.scheduling, TRUTH.input, record, ref=REF)
    return simulate_lpv(TRUTH.model, TAU, P, u)[0]


@pytest.fixture(scope="module")
def data() -> dict[str, Any]:
    thetas = [svg_angle(TAU, SVG_SCHEDULES[c]) for c in CASES]
    zero = np.zeros_like(TAU)
    start = [CaseForcing(TAU, zero, zero, extra_loads=_truth_loads(th, zero)) for th in thetas]
    point = svg_fixed_point(_fly, start, lambda j, h, _: _truth_loads(thetas[j], h))
    res, rng = point.result, np.random.default_rng(5)
    residuals, derivatives = [], []
    for j, cid in enumerate(CASES):
        h, theta = res.h[0, j], res.theta[0, j]
        y = point.forcings[j].extra_loads
        common = {"case_id": cid, "t": 2.0 + TAU, "theta_svg": thetas[j], "theta_svg_dot": np.gradient(thetas[j], TAU),
                  "h": h, "theta": theta}
        derivatives.append(pd.DataFrame({**common, "dCL": res.dCL[0, j], "dCM": res.dCM[0, j], "u_g": 0.0,
                                         "u_g_dot": 0.0}))
        for name in ("min_aic", "overfit"):
            noisy = y + 5e-4 * rng.normal(size=y.shape)
            residuals.append(pd.DataFrame({**common, "gust_model": name, "dCL_res": noisy[:, 0],
                                           "dCM_res": noisy[:, 1], "p": 0.0}))
    gust = gust_model_to_dict(GustModelFile(GustModel(TERMS, COEF)))
    return {"residuals": pd.concat(residuals, ignore_index=True),
            "derivatives": pd.concat(derivatives, ignore_index=True),
            "lti": {}, "min_aic": gust, "overfit": gust}


@pytest.fixture(scope="module")
def run(data: dict[str, Any]) -> tuple[dict[str, Any], Recording]:
    ctx = Recording(GLOBALS)
    out = lpv(data, LpvParams(holdout=[HELD_OUT], decimate=1, n_p_grid=5), ctx)
    for name, value in out.items():
        assert len(encode(name, value)) > 0
    return out, ctx


def test_defaults_select_the_heave_coupling_and_two_states(run: tuple[dict[str, Any], Recording]) -> None:
    """The defaults are auto/auto; both gust models' files name z_K(theta_svg) (rad) and h (m) with the input
    z_K(theta_svg), 2 states, and record how they were selected; the equations name h and its unit."""
    assert (LpvParams().scheduling, LpvParams().states, LpvParams().criterion) == ("auto", "auto", "bic-eff")
    out, _ = run
    for name in ("min_aic", "overfit"):
        doc = out[f"models:svg_lpv_{name}.json"]
        f = model_from_dict(doc).file
        assert f.scheduling.signals == (("z_K(theta_svg)", "rad"), ("h", "m"))
        assert f.scheduling.input == ("z_K(theta_svg)", "rad") and f.n_states == 2
        assert f.inputs == ("u = z_K(theta_svg)",)
        text = lpv_file_equations(doc).text
        assert "x' = (A0 + z_K(theta_SVG) A1 + h A2) x" in text and "p2 = h [m]" in text
    sel = out["lpv.json"]["min_aic"]["selection"]
    assert sel["criterion"] == "bic-eff" and sel["searched_states"][0] == 1
    assert "selection" not in out["lpv.json"]["overfit"]  # it got the structure found on min_aic's residuals


def test_held_out_validation_runs_the_fixed_point(run: tuple[dict[str, Any], Recording],
                                                  data: dict[str, Any]) -> None:
    """The held-out case: the stage's coupled ROM with the exported (heave-scheduled) model equals a fixed point
    computed here by a plain loop of the ROM with the model file's loads (1e-8), reproduces the measured totals
    to < 1 % NRMSE (the data's noise is in the residuals only), and the LTI model of the same size is 3x worse."""
    out, _ = run
    loaded = model_from_dict(out["models:svg_lpv_min_aic.json"])
    theta_svg = svg_angle(TAU, SVG_SCHEDULES[HELD_OUT])
    h = np.zeros_like(TAU)
    for _ in range(60):
        P, u = loaded.schedule(TAU, theta_svg, theta_svg_dot=np.gradient(theta_svg, TAU), h=h, theta=h * 0)
        extra = simulate_lpv(loaded.model, TAU, P, u)[0]
        sim = _fly([CaseForcing(TAU, 0 * TAU, 0 * TAU, extra_loads=extra)])
        if np.max(np.abs(sim.h[0, 0] - h)) < 1e-13:
            break
        h = sim.h[0, 0]
    pred = out["predictions.parquet"]
    rom = pred[(pred.case_id == HELD_OUT) & (pred.gust_model == "min_aic") & (pred.source == "rom_lpv")]
    np.testing.assert_allclose(rom[["dCL", "dCM"]].to_numpy(), np.column_stack([sim.dCL[0, 0], sim.dCM[0, 0]]),
                               rtol=0, atol=1e-8)
    measured = data["derivatives"][data["derivatives"].case_id == HELD_OUT][["dCL", "dCM"]].to_numpy()
    val = out["lpv.json"]["min_aic"]["validation"][HELD_OUT]
    for i, k in enumerate(("dCL", "dCM")):
        assert val[f"rom_lpv_{k}"] == pytest.approx(nrmse(measured[:, i], rom[k].to_numpy()), rel=1e-9)
        assert val[f"rom_lpv_{k}"] < 0.01 and val[f"rom_lti_{k}"] > 3 * val[f"rom_lpv_{k}"], val
    assert "rom_lti_era_dCL" not in val  # no ERA model in lti.json: not validated, not needed


def test_frozen_maps_along_each_signal(run: tuple[dict[str, Any], Recording], data: dict[str, Any]) -> None:
    """frozen_signals.parquet sweeps each signal over its observed range (unit rad, then m); frozen.parquet keeps
    the first signal's sweep in today's columns; the poles are those of the exported model frozen there."""
    out, _ = run
    fz = out["frozen_signals.parquet"]
    rows = fz[fz.gust_model == "min_aic"]
    assert list(dict.fromkeys(rows["signal"])) == ["z_K(theta_svg)", "h"]
    assert set(rows.loc[rows.signal == "h", "unit"]) == {"m"}
    h_all = data["residuals"].loc[data["residuals"].gust_model == "min_aic", "h"]
    np.testing.assert_allclose(sorted(rows.loc[rows.signal == "h", "p"].unique())[::4], np.linspace(
        h_all.min(), h_all.max(), 5)[::4], rtol=1e-9, atol=1e-12)
    first = out["frozen.parquet"]
    assert list(first.columns) == ["gust_model", "p", "kind", "re", "im"]
    assert len(first[first.gust_model == "min_aic"]) == (rows.signal == "z_K(theta_svg)").sum()
    model = model_from_dict(out["models:svg_lpv_min_aic.json"]).model
    h_med = float(np.median(h_all))
    p = float(rows.loc[rows.signal == "z_K(theta_svg)", "p"].max())
    poles = rows[(rows.signal == "z_K(theta_svg)") & np.isclose(rows.p, p) & (rows.kind == "pole")]
    A = model.A0 + p * model.Ap[0] + h_med * model.Ap[1]
    np.testing.assert_allclose(np.sort(poles["re"].to_numpy()), np.sort(np.linalg.eigvals(A).real), rtol=1e-6)


def test_progress_is_shown_inside_the_search(run: tuple[dict[str, Any], Recording]) -> None:
    """Every fit of the search goes through ctx.progress (one item each): dozens of items under one label, not a
    count of gust models; the other gust model's refit and the timings are noted."""
    _, ctx = run
    assert ctx.steps.get("min_aic: LPV fits", 0) >= 20, ctx.steps
    assert set(ctx.notes["timings_s"]) >= {"min_aic_fit", "min_aic_validation", "overfit_fit"}


def test_a_clamped_wing_offers_no_motion_signals(data: dict[str, Any]) -> None:
    """On a clamped wing the records carry no heave or pitch, so they are no candidates; free: both."""
    clamped = _records(data["residuals"], "min_aic", "clamped")
    free = _records(data["residuals"], "min_aic", "free")
    assert all(r.h is None and r.theta is None for r in clamped.values())
    assert all(r.h is not None and np.ptp(r.h) > 0.01 for r in free.values())
    assert list(free) == sorted(CASES)
    np.testing.assert_allclose(free[HELD_OUT].t, TAU, rtol=0, atol=1e-12)


@pytest.mark.parametrize(("section", "key"), [
    ("scheduling: fixed", "lpv.scheduling"), ("states: 0", "lpv.states"), ("sweep: []", "lpv.sweep"),
    ("signals: [alpha]", "lpv.signals"), ("inputs: [h, beta]", "lpv.inputs"), ("criterion: bic", "lpv.criterion"),
])
def test_bad_config_names_the_key(tmp_path, section: str, key: str) -> None:
    """One InputError naming the key (the CLI's exit code 2) for each bad ``lpv`` setting."""
    from pathlib import Path

    from svgpipe.config import load_config

    root = Path(__file__).resolve().parents[2]
    (tmp_path / "data").mkdir()
    cfg = tmp_path / "c.yaml"
    cfg.write_text(f"pipeline: {root / 'pipelines' / 'gust-svg.yaml'}\ndata: data\noutput: run\nlpv:\n  {section}\n")
    with pytest.raises(InputError) as err:
        load_config(cfg)
    assert key in str(err.value), str(err.value)


def test_the_search_on_the_run_s_process_pool_exports_the_same_model_files(run: tuple[dict[str, Any], Recording],
                                                                           data: dict[str, Any]) -> None:
    """``executor: processes:2``: the search's pieces, the LTI baselines and the overfit refit go through the pool
    (the progress shows the batches, not the fits) and the exported model files are the serial run's, bit for bit."""
    from svgpipe.pipeline.executors import ProcessExecutor
    from svgpipe.pipeline.progress import Reporter
    from svgpipe.pipeline.runner import RunContext

    pool = ProcessExecutor(2)
    ctx = RunContext(stage="lpv", reporter=Reporter(quiet=True), executor=pool, globals=dict(GLOBALS))
    labels: list[str] = []
    mapped = ctx.map

    def spy(func, items, label=""):
        labels.append(label)
        return mapped(func, items, label)

    ctx.map = spy  # type: ignore[method-assign]
    try:
        out = lpv(data, LpvParams(holdout=[HELD_OUT], decimate=1, n_p_grid=5), ctx)
    finally:
        pool.close()
    serial, _ = run
    for name in ("models:svg_lpv_min_aic.json", "models:svg_lpv_overfit.json"):
        assert encode(name, out[name]) == encode(name, serial[name])
    assert any(label.startswith("LPV search: u = ") for label in labels)
    assert "LPV search: polish contenders" in labels and "overfit: LPV refit and LTI baseline" in labels
