"""The controller file (svgpipe.controller/1): round trip, one InputError per bad key naming it, and
load_controller finding the run's models next to it."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from svgpipe.control import load_controller
from svgpipe.errors import InputError
from svgpipe.models.controller_file import (
    SCHEMA,
    ControllerFile,
    ControllerSettings,
    Weights,
    controller_from_dict,
    controller_to_dict,
    dumps_controller,
)
from svgpipe.models.gust_file import save_gust_model
from svgpipe.models.lpv_file import LpvModelFile, lpv_model_to_dict
from svgpipe.synth.paper_models import paper_eq14_model
from svgpipe.synth.svg_truth import paper_like_svg_truth


def minimal() -> dict:
    return {"schema": SCHEMA, "models": {"gust": "g.json", "lpv": "l.json"}}


def test_defaults_and_round_trip():
    spec = controller_from_dict(minimal())
    assert spec.settings == ControllerSettings()
    assert spec.settings.limits.theta_max == pytest.approx(np.pi / 2)
    assert spec.settings.limits.rate_max == pytest.approx(np.radians(90.0) / 0.1)
    custom = ControllerFile(replace(ControllerSettings(), horizon=0.8, weights=Weights(h=3.0), estimator="kalman"),
                            "g.json", "l.json", {"note": "x"})
    again = controller_from_dict(json.loads(dumps_controller(custom)))
    assert again == custom
    assert dumps_controller(again) == dumps_controller(custom)  # deterministic text
    assert controller_to_dict(custom)["weights"]["h"] == 3.0


@pytest.mark.parametrize(("change", "key", "message"), [
    ({"schema": "svgpipe.controller/9"}, "schema", "expected 'svgpipe.controller/1'"),
    ({"horizn": 0.5}, "horizn", "unknown key"),
    ({"models": {"gust": "g.json"}}, "models", "expected"),
    ({"models": {"gust": "", "lpv": "l.json"}}, "models.gust", "file name"),
    ({"weights": {"dCL": -1.0}}, "weights.dCL", ">= 0"),
    ({"weights": {"dcl": 1.0}}, "weights.dcl", "unknown key"),
    ({"weights": [1.0]}, "weights", "expected an object"),
    ({"limits": {"theta_max_deg": 0}}, "limits.theta_max_deg", "> 0"),
    ({"horizon": "long"}, "horizon", "finite number"),
    ({"dt": float("nan")}, "dt", "finite number"),
    ({"sqp_iterations": 1.5}, "sqp_iterations", "integer"),
    ({"estimator": "luenberger"}, "estimator", "filters, kalman"),
    ({"prediction_step": 0.0105}, "prediction_step", "whole multiple"),
    ({"horizon": 0.005}, "horizon", "at least one prediction step"),
    ({"metadata": []}, "metadata", "object"),
])
def test_bad_content_names_the_key(change, key, message):
    data = {**minimal(), **change}
    with pytest.raises(InputError) as err:
        controller_from_dict(data, file="models/controller.json")
    assert err.value.key == key and message in str(err.value)
    assert str(err.value).startswith("models/controller.json: " + key)


def write_run_models(folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    save_gust_model(paper_eq14_model(), folder / "gust_min_aic.json")
    (folder / "svg_lpv_min_aic.json").write_text(json.dumps(lpv_model_to_dict(LpvModelFile(paper_like_svg_truth()))))
    spec = ControllerFile(ControllerSettings(), "gust_min_aic.json", "svg_lpv_min_aic.json")
    (folder / "controller.json").write_text(dumps_controller(spec))
    return folder / "controller.json"


def test_load_controller_finds_the_models_and_builds_each_kind(tmp_path):
    path = write_run_models(tmp_path / "run" / "models")
    ctrl = load_controller(path)
    assert ctrl.kind == "mpc" and ctrl.dt == 1e-3 and ctrl.preview_steps == 430
    ctrl.reset()
    y = {"h": 0.0, "theta": 0.0, "h_dot": 0.0, "theta_dot": 0.0, "dCL": 0.0, "dCM": 0.0}
    assert 0.0 < ctrl.step(y, np.full(ctrl.preview_steps, 6.0)) <= np.radians(0.9) + 1e-12
    for kind in ("on-off", "open-loop"):
        assert load_controller(path, kind).kind == kind
    with pytest.raises(InputError, match="unknown controller kind"):
        load_controller(path, "pid")


def test_load_controller_errors_name_the_file_and_key(tmp_path):
    path = write_run_models(tmp_path / "models")
    (tmp_path / "models" / "svg_lpv_min_aic.json").unlink()
    with pytest.raises(InputError) as err:
        load_controller(path)
    assert err.value.key == "models.lpv" and "svg_lpv_min_aic.json" in str(err.value)
    path.write_text("{not json")
    with pytest.raises(InputError, match="invalid JSON"):
        load_controller(path)
