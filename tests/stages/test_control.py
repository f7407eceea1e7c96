"""Stage ``control``: its declaration, its outputs, the evaluation gust set, the settings from the config and
the errors of a bad ``control`` section or plant (one InputError naming the key)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from svgpipe.config import load_config
from svgpipe.errors import InputError
from svgpipe.models.controller_file import controller_from_dict, controller_to_dict
from svgpipe.models.gust_file import gust_model_to_dict
from svgpipe.models.lpv_file import LpvModelFile, lpv_model_to_dict
from svgpipe.pipeline.registry import REGISTRY
from svgpipe.pipeline.spec import load_pipeline
from svgpipe.pipeline.testing import FakeContext
from svgpipe.report.files import CONTROL_FILES
from svgpipe.stages.control import ControlParams, control, gust_set, settings_for
from svgpipe.synth.paper_models import paper_eq14_model
from svgpipe.synth.svg_truth import paper_like_svg_truth

CASES = pd.DataFrame({"case_id": ["steady", "g1", "g2", "s1"], "kind": ["steady", "gust", "gust", "svg"],
                      "k": [np.nan, 0.4, 2.0, np.nan], "gust_amplitude": [0.0, 7.62, -7.62, 0.0],
                      "dt": [1e-3] * 4})


def inputs(tmp_path: Path) -> dict:
    return {"data": tmp_path, "cases": CASES, "min_aic": gust_model_to_dict(paper_eq14_model()),
            "lpv": lpv_model_to_dict(LpvModelFile(paper_like_svg_truth()))}


def test_the_stage_is_registered_between_lpv_and_export():
    names = list(REGISTRY)
    assert names.index("lpv") < names.index("control") < names.index("export")
    spec = REGISTRY["control"]
    assert spec.inputs["data"] == "source:data" and spec.inputs["lpv"] == "lpv/models:svg_lpv_min_aic.json"
    assert {"closed_loop.parquet", "control.json", "models:controller.json"} <= set(spec.outputs)
    pipeline = load_pipeline(Path(__file__).resolve().parents[2] / "svgpipe" / "pipelines" / "gust-svg-control.yaml")
    assert pipeline.stage_names[-3:] == ("control", "export", "report")


def test_outputs_of_one_short_run(tmp_path):
    params = ControlParams(gusts=[{"k": 2.0, "sign": 1}], controllers=["open-loop", "mpc"], preview_study=[0.0])
    ctx = FakeContext()
    out = control(inputs(tmp_path), params, ctx)
    hist, body = out["closed_loop.parquet"], out["control.json"]
    assert list(hist.columns) == ["gust", "k", "sign", "amplitude", "controller", "preview_distance", "t", "u_g",
                                  "dCL", "dCM", "h", "theta", "theta_svg"]
    runs = {(r["controller"], r["preview_distance"]) for r in body["runs"]}
    assert runs == {("open-loop", None), ("mpc", 30.0), ("mpc", 0.0)}  # NaN (no preview) is null in JSON
    mpc = next(r for r in body["runs"] if r["controller"] == "mpc" and r["preview_distance"] == 30.0)
    assert mpc["peak_dCL_reduction"] > 0.3 and mpc["violations"] == 0 and mpc["qp_failures"] == 0
    assert body["summary"]["mpc_step_time"]["steps"] == len(hist[(hist.controller == "mpc")
                                                                  & (hist.preview_distance == 30.0)]) - 1
    spec = controller_from_dict(out["models:controller.json"])
    assert spec.settings.dt == 1e-3 and spec.gust_model == "gust_min_aic.json"
    # plain JSON that reads back to the same controller, and the same file as the model file's own writer
    assert json.loads(json.dumps(out["models:controller.json"], sort_keys=True)) == controller_to_dict(spec)
    assert not [k for k in out if k.startswith("report:")]  # the report stage owns report/
    assert "mpc_step_time_us" in ctx.notes
    from svgpipe.report.control_plots import control_report

    page = control_report({"control": body, "control_history": hist}, 60)
    assert set(page) == set(CONTROL_FILES) and all(len(v) > 100 for v in page.values())
    assert "k2+" in page["control.html"].decode()


def test_default_gust_set_is_the_training_gusts_plus_unseen_k():
    items = gust_set(ControlParams(unseen_k=[0.3]), CASES)
    assert [(g.k, g.sign, training) for g, training in items] == [
        (0.3, 1, False), (0.4, 1, True), (0.3, -1, False), (2.0, -1, True)]
    assert all(g.t0 == 0.5 and g.amplitude == 7.62 for g, _ in items)
    with pytest.raises(InputError, match="no gusts"):
        gust_set(ControlParams(unseen_k=[]), CASES[CASES.kind != "gust"])


def test_settings_follow_the_data_time_step():
    s = settings_for(ControlParams(prediction_step=0.0104), 2e-3)
    assert s.dt == 2e-3 and s.prediction_step == pytest.approx(0.01)  # five periods
    with pytest.raises(InputError) as err:
        settings_for(ControlParams(horizon=0.004), 2e-3)
    assert err.value.key == "control.horizon"


def test_plant_truth_needs_the_datasets_truth(tmp_path):
    params = ControlParams(plant="truth", gusts=[{"k": 2.0, "sign": 1}], controllers=["open-loop"])
    with pytest.raises(InputError) as err:
        control(inputs(tmp_path), params, FakeContext())
    assert err.value.key == "control.plant" and "truth.json" in str(err.value)
    (tmp_path / "truth.json").write_text(json.dumps({"gust_model": None, "potential": {}}))
    with pytest.raises(InputError, match="potential-flow truth cannot be stepped"):
        control(inputs(tmp_path), params, FakeContext())


@pytest.mark.parametrize(("section", "key"), [
    ("{horizn: 1.0}", "control.horizn"),
    ("{plant: cfd}", "control.plant"),
    ("{weights: {dCL: -1}}", "control.weights.dCL"),
    ("{gusts: [{k: 0.4, sign: 2}]}", "control.gusts.0.sign"),
    ("{limits: {theta_max_deg: 120}}", "control.limits.theta_max_deg"),
])
def test_a_bad_control_section_is_one_error_naming_the_key(tmp_path, section, key):
    (tmp_path / "data").mkdir()
    cfg = tmp_path / "c.yaml"
    cfg.write_text(f"pipeline: gust-svg-control\ndata: data\noutput: run\ncontrol: {section}\n")
    with pytest.raises(InputError) as err:
        load_config(cfg)
    assert err.value.key == key and err.value.line == 4


def test_section_params_are_the_domain_settings_declared_once():
    """The config's weights/limits/on_off keys and defaults come from the domain dataclasses (issue 29)."""
    from dataclasses import asdict, fields

    from svgpipe.models.controller_file import ControllerSettings, Limits, OnOffSettings, Weights

    p = ControlParams()
    for section, cls in (("weights", Weights), ("limits", Limits), ("on_off", OnOffSettings)):
        assert getattr(p, section).model_dump() == asdict(cls())
        assert set(type(getattr(p, section)).model_fields) == {f.name for f in fields(cls)}
    s = settings_for(p, 1e-3)
    d = ControllerSettings()
    assert (s.weights, s.limits, s.on_off, s.horizon, s.preview_distance) == (
        d.weights, d.limits, d.on_off, d.horizon, d.preview_distance)


def test_turbulence_runs_in_the_stage_and_the_report(tmp_path):
    """A short turbulence section: rows per controller and preview variant, PSDs, exceedance curves, a summary,
    the report's turbulence figure; the preview sensor settings reach controller.json."""
    params = ControlParams(gusts=[{"k": 2.0, "sign": 1}], controllers=["open-loop"], preview_study=[],
                           dt=5e-3, preview={"noise_std": 0.1, "seed": 2},
                           turbulence={"intensities": ["severe"], "duration": 3.0, "seeds": [0],
                                       "controllers": ["open-loop", "lqr", "mpc"], "dt": 1e-2,
                                       "preview_study": [{"delay": 0.2}]})
    out = control(inputs(tmp_path), params, FakeContext())
    body = out["control.json"]
    rows = body["turbulence"]["runs"]
    assert [(r["controller"], r["variant"]) for r in rows] == [
        ("open-loop", ""), ("lqr", ""), ("mpc", "no-preview"), ("mpc", "perfect"), ("mpc", "noise0-delay0.2-bw-")]
    assert rows[0]["rms_dCL_ratio"] == 1.0 and rows[0]["sigma"] == pytest.approx(0.1 * 45 * 0.514444)
    assert all(len(r["psd_omega"]) == len(r["psd_dCL"]) > 10 and r["violations"] == 0 for r in rows)
    # turbulence.dt: these runs at 10 ms (the gust runs at 5 ms): their PSD ends at the 10 ms Nyquist, pi / 0.01
    assert all(300 < max(r["psd_omega"]) <= np.pi / 1e-2 + 1e-9 for r in rows)
    assert {s["variant"] for s in body["turbulence"]["summary"]} == {"", "no-preview", "perfect",
                                                                     "noise0-delay0.2-bw-"}
    assert controller_from_dict(out["models:controller.json"]).settings.preview.noise_std == 0.1
    from svgpipe.report.control_plots import control_report

    page = control_report({"control": body, "control_history": out["closed_loop.parquet"]}, 50)
    assert "Continuous turbulence" in page["control.html"].decode() and len(page["fig_control_turbulence.png"]) > 1000
    assert "99.9 % dCL up" in page["control.html"].decode()
