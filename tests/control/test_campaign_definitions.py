"""control/campaign.py, control/build.py and control/turbulence_study.py against their docstrings (issue 33).

Which controller each name builds, on which models and airspeed (design models for the MPC and the LQR, the
plant's u_inf for the baselines, the plant's models for the offline optimum, the MPC behind its preview sensor
unless that is perfect); the jobs of a gust campaign (the MPC once per distinct preview distance, the on-off
baseline at its own distance, NaN elsewhere) and of a turbulence campaign (the fixed order, the no-preview and
perfect variants, the labels); every reported metric recomputed from the written time histories; the reductions
and the turbulence summary typed in. Short gusts and records (a few hundred 1 ms steps) keep the runs fast.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from svgpipe.control import turbulence_study as ts
from svgpipe.control.baselines import OnOffController, OpenLoopController, ScheduleController
from svgpipe.control.build import build_controller, svg_subsystem
from svgpipe.control.campaign import CONTROLLERS, KNOWN, Campaign, Run, make_controller, reductions, run_gust
from svgpipe.control.closed_loop import GustSpec, simulate_closed_loop
from svgpipe.control.disturbance import TurbulenceSpec
from svgpipe.control.lqr import LqrController
from svgpipe.control.metrics import closed_loop_metrics
from svgpipe.control.mpc import MpcController, preview_steps
from svgpipe.control.optimal import offline_optimum
from svgpipe.control.plant import CoupledPlant
from svgpipe.control.preview import SensedController
from svgpipe.control.svg import SvgSubsystem
from svgpipe.control.turbulence_metrics import exceedance_curve, load_psd, turbulence_ratios
from svgpipe.models.controller_file import ControllerSettings, PreviewSettings
from svgpipe.synth.truth import SVG_SCHEDULING_FILTER, resolve_truth

TRUTH = resolve_truth("paper-eq14")
GM, REF = TRUTH.gust_model, TRUTH.reference
SVG = SvgSubsystem(TRUTH.lpv, SVG_SCHEDULING_FILTER, REF)
S = ControllerSettings()
GUST = GustSpec(1.0, 1, t0=0.05, tail=0.1)
SENSOR = PreviewSettings(noise_std=0.3, delay=0.002, bandwidth=40.0, seed=3)


def plant_models():
    """The truth at another airspeed (the plant's u_inf differs from the design's) with 10 % more SVG lift."""
    ref = dataclasses.replace(REF, u_inf=60.0)
    lpv = dataclasses.replace(TRUTH.lpv, C0=1.1 * TRUTH.lpv.C0, C1=1.1 * TRUTH.lpv.C1, D0=1.1 * TRUTH.lpv.D0,
                              D1=1.1 * TRUTH.lpv.D1)
    return dataclasses.replace(GM, reference=ref), SvgSubsystem(lpv, SVG_SCHEDULING_FILTER, ref)


PLANT = plant_models()


def same(a: dict, b: dict) -> bool:
    """Equal metric dicts, NaN equal to NaN."""
    return a.keys() == b.keys() and all(
        a[k] == b[k] or (isinstance(a[k], float) and math.isnan(a[k]) and math.isnan(b[k])) for k in a)


def test_the_controller_names():
    assert CONTROLLERS == ("open-loop", "on-off", "optimal", "mpc")
    assert KNOWN == ("open-loop", "on-off", "optimal", "mpc", "lqr")
    assert ts.TURBULENCE_CONTROLLERS == ("open-loop", "lqr", "mpc")
    assert ts.PSD_OMEGA_MAX == 400.0


def test_each_name_builds_its_controller_on_the_documented_models():
    design = (GM, SVG)
    s = dataclasses.replace(S, preview_distance=12.0)
    ol, extra = make_controller("open-loop", s, design, PLANT)
    assert type(ol) is OpenLoopController and extra == {}
    onoff, extra = make_controller("on-off", s, design, PLANT)
    assert type(onoff) is OnOffController and extra == {}
    assert onoff.preview_steps == 1 and onoff.threshold == s.on_off.threshold
    mpc, extra = make_controller("mpc", s, design, PLANT)
    assert type(mpc) is MpcController and extra == {} and mpc.preview_steps == preview_steps(12.0, REF.u_inf, S.dt)
    lqr, extra = make_controller("lqr", s, design, PLANT)
    assert type(lqr) is LqrController and extra == {}
    opt, extra = make_controller("optimal", s, design, PLANT, GUST)
    on_plant = offline_optimum(*PLANT, s, GUST)
    assert type(opt) is ScheduleController and np.array_equal(opt.commands, on_plant.commands)
    assert extra == {"sqp_iterations": on_plant.sqp_iterations, "optimum_model_cost": on_plant.costs[-1]}
    assert not np.array_equal(offline_optimum(*design, s, GUST).commands, on_plant.commands)


def test_the_baselines_run_at_the_plants_airspeed():
    s = dataclasses.replace(S, on_off=dataclasses.replace(S.on_off, preview_distance=6.0))
    onoff, _ = make_controller("on-off", s, (GM, SVG), PLANT)
    assert onoff.preview_steps == preview_steps(6.0, 60.0, S.dt) != preview_steps(6.0, REF.u_inf, S.dt)


def test_the_mpc_is_behind_its_sensor_unless_the_preview_is_perfect():
    for distance, expected in ((None, 30.0), (18.0, 18.0)):
        s = dataclasses.replace(S, preview=dataclasses.replace(SENSOR, distance=distance))
        ctrl, _ = make_controller("mpc", s, (GM, SVG), PLANT)
        assert type(ctrl) is SensedController and type(ctrl.inner) is MpcController
        assert ctrl.sensor.lead == int(round(expected / (60.0 * S.dt)))  # the plant's airspeed
        assert ctrl.sensor.settings == s.preview
    perfect = dataclasses.replace(S, preview=PreviewSettings(distance=18.0))
    assert type(make_controller("mpc", perfect, (GM, SVG), PLANT)[0]) is MpcController


def test_unknown_names_and_an_optimum_without_its_gust_are_refused():
    with pytest.raises(ValueError, match="^the offline optimum needs the gust it is computed for$"):
        make_controller("optimal", S, (GM, SVG), PLANT)
    with pytest.raises(ValueError, match=r"^unknown controller 'pid' \(known: open-loop, on-off, optimal, mpc, "
                                         r"lqr\)$"):
        make_controller("pid", S, (GM, SVG), PLANT)
    with pytest.raises(ValueError, match="^unknown controller kind 'optimal'$"):
        build_controller("optimal", S, GM, None)  # type: ignore[arg-type]


def test_a_gust_campaigns_jobs_and_their_metrics_from_the_histories():
    c = Campaign(S, GM, SVG, *PLANT, controllers=("open-loop", "on-off", "mpc"), preview_study=(10.0, 30.0, 10.0))
    runs = run_gust(c, GUST)
    assert [(r.controller, r.preview_distance) for r in runs][1:] == [
        ("on-off", S.on_off.preview_distance), ("mpc", 30.0), ("mpc", 10.0)]
    assert runs[0].controller == "open-loop" and math.isnan(runs[0].preview_distance)
    assert all(type(r.preview_distance) is float for r in runs)
    plant = CoupledPlant(*PLANT, S.dt)
    for r in runs:
        assert same(r.metrics, closed_loop_metrics(r.result, GUST, PLANT[0].reference, S.limits, S.weights))
    again = simulate_closed_loop(make_controller("mpc", S.with_preview(10.0), (GM, SVG), PLANT)[0], plant, GUST)
    np.testing.assert_array_equal(runs[3].result.theta_svg, again.theta_svg)
    assert not np.array_equal(runs[2].result.theta_svg, runs[3].result.theta_svg)


def test_the_optimum_in_a_campaign_carries_its_extra_metrics():
    c = Campaign(S, GM, SVG, *PLANT, controllers=("optimal",))
    (run,) = run_gust(c, GUST)
    opt = offline_optimum(*PLANT, S, GUST)
    assert run.metrics["sqp_iterations"] == opt.sqp_iterations
    assert run.metrics["optimum_model_cost"] == opt.costs[-1]


def test_a_campaign_runs_every_controller_without_extra_previews_by_default_and_neither_it_nor_a_run_changes():
    c = Campaign(S, GM, SVG, *PLANT)
    assert c.controllers == CONTROLLERS and c.preview_study == ()
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.controllers = ("mpc",)  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        _run("mpc").metrics = {}  # type: ignore[misc]


def _run(name: str, **m: float) -> Run:
    return Run(name, math.nan, None, m)  # type: ignore[arg-type]


def test_the_reductions_against_the_open_loop_typed_in():
    ol = _run("open-loop", peak_dCL=0.4, rms_h_post=0.02, rms_dCL_post=0.01)
    mpc = _run("mpc", peak_dCL=0.1, rms_h_post=0.005, rms_dCL_post=0.004)
    out = reductions([ol, mpc])
    assert out[0] == {"peak_dCL_reduction": 0.0, "rms_h_post_ratio": 1.0, "rms_dCL_post_ratio": 1.0}
    assert out[1] == pytest.approx({"peak_dCL_reduction": 0.75, "rms_h_post_ratio": 0.25, "rms_dCL_post_ratio": 0.4})
    calm = _run("open-loop", peak_dCL=0.4, rms_h_post=0.0, rms_dCL_post=0.0)
    out = reductions([calm, mpc])
    assert math.isnan(out[1]["rms_h_post_ratio"]) and math.isnan(out[1]["rms_dCL_post_ratio"])
    assert out[1]["peak_dCL_reduction"] == 0.75
    assert reductions([mpc, mpc]) == [{}, {}]


def test_svg_subsystem_reads_the_files_scheduling():
    import tempfile
    from pathlib import Path

    from lpv_kinds import write_kind

    from svgpipe.models.lpv_file import load_lpv_model

    with tempfile.TemporaryDirectory() as d:
        paper = svg_subsystem(load_lpv_model(write_kind("paper", Path(d), REF)))
        mixed = svg_subsystem(load_lpv_model(write_kind("mixed", Path(d), REF)))
        lpv = load_lpv_model(write_kind("mixed", Path(d), REF))
    assert paper.paper and paper.signals == ("z_K(theta_svg)",)
    assert (mixed.signals, mixed.input) == (("theta_svg^2", "theta"), "sin(theta_svg)")
    input_only = dataclasses.replace(lpv, scheduling=dataclasses.replace(lpv.scheduling, signals=()))
    with pytest.raises(ValueError, match="^0 scheduling signals named for a model with 2$"):
        svg_subsystem(input_only)
    no_input = dataclasses.replace(lpv, scheduling=dataclasses.replace(lpv.scheduling, input=None))
    assert svg_subsystem(no_input).input == "z_K(theta_svg)"
    assert svg_subsystem(no_input).kuessner == lpv.scheduling.filter and svg_subsystem(no_input).ref == lpv.reference


def test_build_controller_is_make_controller_on_the_files(tmp_path):
    from lpv_kinds import write_kind

    from svgpipe.models.lpv_file import load_lpv_model

    lpv = load_lpv_model(write_kind("paper", tmp_path, REF))
    for kind, cls in (("mpc", MpcController), ("on-off", OnOffController), ("open-loop", OpenLoopController),
                      ("lqr", LqrController)):
        assert type(build_controller(kind, S, GM, lpv)) is cls, kind


# --- turbulence -----------------------------------------------------------------------------------------------


def test_the_preview_labels():
    assert ts.preview_label(PreviewSettings()) == "perfect"
    assert ts.preview_label(PreviewSettings(distance=20.0)) == "perfect"
    assert ts.preview_label(SENSOR) == "noise0.3-delay0.002-bw40"
    assert ts.preview_label(PreviewSettings(noise_std=0.5)) == "noise0.5-delay0-bw-"


def test_the_turbulence_jobs_in_their_order():
    s = dataclasses.replace(S, preview=SENSOR)
    jobs = ts.turbulence_jobs(s, ("open-loop", "lqr", "mpc"), (SENSOR, PreviewSettings(distance=5.0)))
    assert [(n, v) for n, v, _ in jobs] == [("open-loop", ""), ("lqr", ""), ("mpc", "no-preview"),
                                            ("mpc", "perfect"), ("mpc", "noise0.3-delay0.002-bw40")]
    assert jobs[0][2] is s and jobs[1][2] is s
    assert jobs[2][2] == dataclasses.replace(s, preview_distance=0.0, preview=PreviewSettings())
    assert jobs[3][2] == dataclasses.replace(s, preview=PreviewSettings())
    assert jobs[4][2] == dataclasses.replace(s, preview=SENSOR)
    assert [v for _, v, _ in ts.turbulence_jobs(S, ("mpc", "open-loop"), ())] == ["no-preview", "perfect", ""]


SPEC = TurbulenceSpec("von-karman", 1.5, 762.0, duration=0.5, seed=4, ramp=0.05, warmup=0.1, name="moderate")


@pytest.fixture(scope="module")
def turbulence_runs():
    c = Campaign(S, GM, SVG, *PLANT)
    return c, ts.run_turbulence(c, SPEC, (SENSOR,))


def test_a_turbulence_campaigns_metrics_from_the_histories(turbulence_runs):
    c, runs = turbulence_runs
    assert [(r.controller, r.metrics["variant"]) for r in runs] == [
        ("open-loop", ""), ("lqr", ""), ("mpc", "no-preview"), ("mpc", "perfect"), ("mpc", "noise0.3-delay0.002-bw40")]
    distances = [r.preview_distance for r in runs]
    assert math.isnan(distances[0]) and math.isnan(distances[1]) and distances[2:] == [0.0, 30.0, 30.0]
    rows = []
    for r in runs:
        m = closed_loop_metrics(r.result, SPEC, PLANT[0].reference, S.limits, S.weights)
        assert same({k: r.metrics[k] for k in m}, m), r.controller
        rows.append(({"controller": r.controller, **m}, r.result.signals, r.result.t))
    for r, ratios in zip(runs, turbulence_ratios(rows, S.dt, SPEC.warmup), strict=True):
        for k, v in ratios.items():
            assert r.metrics[k] == pytest.approx(v, rel=1e-12, nan_ok=True), k
    p = runs[4].metrics
    assert (p["preview_noise_std"], p["preview_delay"], p["preview_bandwidth"]) == (0.3, 0.002, 40.0)
    assert math.isnan(runs[0].metrics["preview_bandwidth"]) and runs[0].metrics["preview_noise_std"] == 0.0
    assert runs[0].metrics["rms_dCL_ratio"] == 1.0 and runs[3].metrics["rms_dCL_ratio"] != 1.0


def test_the_turbulence_rows_psd_and_exceedance_curve(turbulence_runs, monkeypatch):
    c, runs = turbulence_runs
    monkeypatch.setattr(ts, "run_turbulence", lambda *a, **k: runs)
    rows = ts.turbulence_rows(c, SPEC, (SENSOR,))
    rms_ref = runs[0].metrics["rms_dCL"]
    for row, r in zip(rows, runs, strict=True):
        assert (row["turbulence"], row["intensity"], row["sigma"], row["seed"], row["spectrum"],
                row["scale_length"], row["controller"]) == (SPEC.label, "moderate", 1.5, 4, "von-karman", 762.0,
                                                            r.controller)
        assert row["preview_distance"] is r.preview_distance
        sel = r.result.t >= SPEC.warmup
        omega, psd = load_psd(r.result.signals["dCL"][sel], S.dt)
        keep = omega <= 400.0
        assert row["psd_omega"] == omega[keep].tolist() and row["psd_dCL"] == psd[keep].tolist()
        assert 0 < len(row["psd_omega"]) < len(omega)
        levels, counts = exceedance_curve(r.result.signals["dCL"][sel], S.dt, rms_ref)
        assert row["exceedance_levels_rms"] == levels.tolist() and row["exceedance_curve_dCL"] == counts.tolist()


def test_the_exceedance_levels_are_in_open_loop_rms_wherever_it_runs_else_the_first_run_s(turbulence_runs,
                                                                                          monkeypatch):
    c, runs = turbulence_runs
    for order, ref in ((runs[1:] + runs[:1], runs[0]), (runs[1:], runs[1])):
        monkeypatch.setattr(ts, "run_turbulence", lambda *a, order=order, **k: order)
        for row, r in zip(ts.turbulence_rows(c, SPEC, (SENSOR,)), order, strict=True):
            sel = r.result.t >= SPEC.warmup
            levels, counts = exceedance_curve(r.result.signals["dCL"][sel], S.dt, ref.metrics["rms_dCL"])
            assert row["exceedance_curve_dCL"] == counts.tolist(), (r.controller, ref.controller)


def test_the_turbulence_summary_typed_in():
    keys = ("rms_dCL_ratio", "p999_dCL_ratio", "p999_dCL_up_ratio", "peak_dCL_ratio", "rms_dCM_ratio")

    def row(intensity, controller, variant, x, violations=0, failures=0):
        return {"intensity": intensity, "controller": controller, "variant": variant,
                "violations": violations, "qp_failures": failures, **{k: x * (i + 1) for i, k in enumerate(keys)}}

    rows = [row("moderate", "mpc", "perfect", 0.5, 1, 0), row("moderate", "mpc", "perfect", 0.7, 0, 2),
            row("moderate", "mpc", "perfect", 0.3, 1, 1), row("severe", "mpc", "perfect", 0.9),
            row("moderate", "lqr", "", 0.8)]
    out = ts.turbulence_summary(rows)
    assert [(o["intensity"], o["controller"], o["variant"], o["seeds"]) for o in out] == [
        ("moderate", "mpc", "perfect", 3), ("severe", "mpc", "perfect", 1), ("moderate", "lqr", "", 1)]
    first = out[0]
    for i, k in enumerate(keys):
        v = np.array([0.5, 0.7, 0.3]) * (i + 1)
        assert first[f"{k}_mean"] == pytest.approx(v.mean(), rel=1e-15)
        assert (first[f"{k}_max"], first[f"{k}_min"]) == (v.max(), v.min())
    assert (first["violations"], first["qp_failures"]) == (2, 3)
