"""The ``export`` stage's index against its docstrings, typed in: the section's defaults and limits, which values
count in a mean (finite numbers only, in any numeric type), a gust model's and an LPV model's entry field by field
from small hand-made model files (the metrics recomputed here from the per-case values), the index's provenance and
version, the refusals naming the file, and the stage as registered (issue 33: the stage glue's mutmut survivors)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError
from report_fakes import fake_artifacts  # tests/support

from svgpipe._version import __version__
from svgpipe.errors import InputError
from svgpipe.pipeline.registry import REGISTRY
from svgpipe.pipeline.testing import FakeContext
from svgpipe.stages import export as module
from svgpipe.stages.export import ExportParams, export_stage


def test_the_section_s_defaults_and_limits():
    p = ExportParams()
    assert (p.digits, p.formats) == (3, [])
    assert ExportParams(digits=1).digits == 1 and ExportParams(digits=12).digits == 12
    assert ExportParams(formats=["mat", "fmu"]).formats == ["mat", "fmu"]
    for bad in ({"digits": 0}, {"digits": 13}, {"formats": ["csv"]}):
        with pytest.raises(ValidationError):
            ExportParams(**bad)
    assert module.INDEX_SCHEMA == "svgpipe.model-index/1"


def test_only_finite_numbers_count():
    assert module._finite([1, 2.5, np.float32(0.5), "3", None, "x", math.nan, math.inf, -math.inf, [1]]) == [
        1.0, 2.5, 0.5, 3.0]
    assert module._finite([]) == []


def _gust(per_case: dict | None, *, d: int | None = None) -> dict:
    meta = {"aic_hat": -7.25, "hyperparameters": {"threshold_CL": 0.1}, "selected_by": "parsimony min over folds",
            "data_hashes": {"ingest": "h"}, "config_hash": "cfg", "svgpipe_version": "9.9"}
    if per_case is not None:
        meta["per_case_nrmse"] = per_case
    if d is not None:
        meta["d"] = d
    return {"schema": "svgpipe.gust-model/9", "mode": "free", "terms": ["a", "b", "c"],
            "coefficients": [[1.5, 0.0, 0.0], [0.0, 0.0, -2.0]], "metadata": meta}


def test_a_gust_model_s_entry_field_by_field():
    per_case = {"g1": {"dCL": 0.1, "dCM": 0.4}, "g2": {"dCL": 0.3, "dCM": None}, "g3": "not a dict",
                "g4": {"dCM": math.nan}, "g5": {"dCM": 0.2}}
    e = module._gust_entry("min_aic", "gust_min_aic", _gust(per_case), "abc")
    assert e == {
        "name": "gust_min_aic", "key": "min_aic", "kind": "gust", "schema": "svgpipe.gust-model/9",
        "files": {"json": "gust_min_aic.json", "text": "gust_min_aic.txt", "latex": "gust_min_aic.tex"},
        "sha256": "abc", "terms": ["a", "c"],
        "metrics": {"aic_hat": -7.25, "d": 2, "mean_nrmse": pytest.approx((0.1 + 0.3 + 0.4 + 0.2) / 4, rel=1e-15),
                    "mean_nrmse_dCL": pytest.approx(0.2, rel=1e-15), "mean_nrmse_dCM": pytest.approx(0.3, rel=1e-15),
                    "max_nrmse": 0.4,
                    "per_case_nrmse": per_case},
        "hyperparameters": {"threshold_CL": 0.1}, "selected_by": "parsimony min over folds", "mode": "free",
        "provenance": {"data_hashes": {"ingest": "h"}, "config_hash": "cfg", "svgpipe_version": "9.9"}}


def test_a_gust_model_s_recorded_d_is_kept_and_without_cases_its_means_are_none():
    e = module._gust_entry("overfit", "gust_overfit", _gust(None, d=5), None)
    assert e["metrics"] == {"aic_hat": -7.25, "d": 5, "mean_nrmse": None, "mean_nrmse_dCL": None,
                            "mean_nrmse_dCM": None, "max_nrmse": None, "per_case_nrmse": {}}
    only_cm = module._gust_entry("k", "n", _gust({"g": {"dCM": 0.25}}), None)["metrics"]
    assert (only_cm["mean_nrmse_dCL"], only_cm["mean_nrmse_dCM"], only_cm["mean_nrmse"]) == (None, 0.25, 0.25)
    bare = module._gust_entry("k", "n", {"terms": ["a"], "coefficients": [[0.0], [3.0]]}, None)
    assert (bare["schema"], bare["mode"], bare["hyperparameters"], bare["selected_by"]) == (None, None, None, None)
    assert bare["metrics"]["d"] == 1 and bare["terms"] == ["a"]
    assert bare["provenance"] == {"data_hashes": None, "config_hash": None, "svgpipe_version": None}


def test_an_lpv_model_s_entry_field_by_field():
    validation = {"s1": {"rom_lpv_dCL": 0.1, "rom_lpv_dCM": 0.2, "held_out": False},
                  "s2": {"rom_lpv_dCL": 0.5, "rom_lpv_dCM": None, "held_out": True},
                  "s3": {"rom_lpv_dCL": 0.7, "rom_lpv_dCM": math.inf, "held_out": True}, "bad": 3}
    model = {"schema": "svgpipe.lpv-model/9", "gust_model": "gust_min_aic.json", "n_states": 2,
             "scheduling": {"definition": "kuessner(theta_svg)"}, "provenance": {"held_out": ["s2", "s3"]},
             "metrics": {"aic": -3.0, "validation": validation}}
    e = module._lpv_entry("lpv_min_aic", "svg_lpv_min_aic", model, "f00")
    assert e == {
        "name": "svg_lpv_min_aic", "key": "lpv_min_aic", "kind": "lpv", "schema": "svgpipe.lpv-model/9",
        "files": {"json": "svg_lpv_min_aic.json", "text": "svg_lpv_min_aic.txt", "latex": "svg_lpv_min_aic.tex"},
        "sha256": "f00", "gust_model": "gust_min_aic.json", "n_states": 2,
        "scheduling": {"definition": "kuessner(theta_svg)"},
        "metrics": {"aic": -3.0, "validation": validation,
                    "mean_nrmse": pytest.approx((0.1 + 0.2 + 0.5 + 0.7) / 4, rel=1e-15),
                    "mean_nrmse_held_out": pytest.approx(0.6, rel=1e-15)},
        "provenance": {"held_out": ["s2", "s3"]}}
    assert "mean_nrmse" not in model["metrics"]  # the model file is not changed


def test_an_lpv_model_without_validation_has_no_means():
    e = module._lpv_entry("k", "n", {}, None)
    assert e["metrics"] == {"mean_nrmse": None, "mean_nrmse_held_out": None}
    assert (e["schema"], e["gust_model"], e["n_states"], e["scheduling"], e["provenance"]) == (None,) * 5
    none_held = module._lpv_entry("k", "n", {"metrics": {"validation": {"s": {"rom_lpv_dCL": 0.2, "rom_lpv_dCM": 0.4,
                                                                             "held_out": False}}}}, None)
    assert none_held["metrics"]["mean_nrmse"] == pytest.approx(0.3) and none_held["metrics"][
        "mean_nrmse_held_out"] is None


def _inputs() -> dict:
    art = fake_artifacts()
    return {k: art[k] for k in ("min_aic", "overfit", "lpv_min_aic", "lpv_overfit")}


def test_the_index_s_version_and_provenance_and_the_notes():
    prov = {"config_hash": "c", "data_hash": "d", "svgpipe_version": "1.2.3",
            "inputs": {"min_aic": "m", "overfit": "o", "lpv_min_aic": "l", "lpv_overfit": "p"}}
    ctx = FakeContext({"provenance": prov})
    index = export_stage(_inputs(), ExportParams(), ctx)["models:index.json"]
    assert list(index) == ["schema", "svgpipe_version", "provenance", "models"]  # no exports without formats
    assert (index["schema"], index["svgpipe_version"]) == ("svgpipe.model-index/1", "1.2.3")
    assert index["provenance"] == {"config_hash": "c", "data_hash": "d", "svgpipe_version": "1.2.3"}
    assert [(m["name"], m["key"], m["kind"], m["sha256"]) for m in index["models"]] == [
        ("gust_min_aic", "min_aic", "gust", "m"), ("gust_overfit", "overfit", "gust", "o"),
        ("svg_lpv_min_aic", "lpv_min_aic", "lpv", "l"), ("svg_lpv_overfit", "lpv_overfit", "lpv", "p")]
    assert ctx.notes == {"models": ["gust_min_aic", "gust_overfit", "svg_lpv_min_aic", "svg_lpv_overfit"]}
    assert ctx.warnings == []


def test_without_provenance_the_index_has_this_version_and_one_warning():
    ctx = FakeContext({"provenance": None})
    index = export_stage(_inputs(), ExportParams(), ctx)["models:index.json"]
    assert index["svgpipe_version"] == __version__
    assert index["provenance"] == {"config_hash": None, "data_hash": None, "svgpipe_version": __version__}
    assert ctx.warnings == ["no run provenance available (config hash, data hash): models/index.json lists model "
                            "hashes only"]
    assert {m["sha256"] for m in index["models"]} == {None}


def test_the_lpv_equations_name_their_gust_model():
    out = export_stage(_inputs(), ExportParams(), FakeContext({"provenance": {"x": 1}}))
    assert out["models:svg_lpv_min_aic.txt"].startswith(
        "# svg_lpv_min_aic (residual loads of the gust_min_aic.json gust model): ")
    inputs = _inputs()
    inputs["lpv_overfit"] = {k: v for k, v in inputs["lpv_overfit"].items() if k != "gust_model"}
    assert export_stage(inputs, ExportParams(), FakeContext())["models:svg_lpv_overfit.txt"].startswith(
        "# svg_lpv_overfit: ")


def test_a_gust_model_that_cannot_be_written_is_named():
    inputs = _inputs()
    inputs["overfit"] = {k: v for k, v in inputs["overfit"].items() if k != "terms"}
    with pytest.raises(InputError) as err:
        export_stage(inputs, ExportParams(), FakeContext())
    assert err.value.file == "models/gust_overfit.json" and err.value.message.startswith(
        "cannot write the equations: ")


def test_the_stage_as_registered():
    st = REGISTRY["export"]
    assert st.implementation is module.export_stage and st.params_model is ExportParams
    assert st.inputs == {"min_aic": "sindy-grid/models:gust_min_aic.json",
                         "overfit": "sindy-grid/models:gust_overfit.json",
                         "lpv_min_aic": "lpv/models:svg_lpv_min_aic.json?",
                         "lpv_overfit": "lpv/models:svg_lpv_overfit.json?", "steady": "steady/steady.json?"}
    assert st.outputs == ("models:index.json", "models:gust_min_aic.txt", "models:gust_min_aic.tex",
                          "models:gust_overfit.txt", "models:gust_overfit.tex", "models:svg_lpv_min_aic.txt?",
                          "models:svg_lpv_min_aic.tex?", "models:svg_lpv_overfit.txt?", "models:svg_lpv_overfit.tex?",
                          "models:rom_min_aic.mat?", "models:rom_min_aic.fmu?")
    assert st.uses == ("provenance",)


PROV = {"config_hash": "c", "data_hash": "d", "svgpipe_version": "1.2.3",
        "inputs": {"min_aic": "m", "lpv_min_aic": "l"}}


def _mat(out: dict) -> dict:
    import io

    import scipy.io

    return scipy.io.loadmat(io.BytesIO(out["models:rom_min_aic.mat"]), simplify_cells=True)


def test_the_mat_file_s_provenance_names_both_models_and_their_hashes():
    out = export_stage(_inputs(), ExportParams(formats=["mat"]), FakeContext({"provenance": PROV}))
    assert _mat(out)["provenance"] == {"gust_model": "gust_min_aic.json", "gust_model_sha256": "m", "config_hash": "c",
                                       "data_hash": "d", "svgpipe_version": "1.2.3",
                                       "lpv_model": "svg_lpv_min_aic.json", "lpv_model_sha256": "l"}
    assert out["models:index.json"]["exports"] == ["rom_min_aic.mat"] and "models:rom_min_aic.fmu" not in out


def test_a_gust_only_mat_file_and_one_without_provenance():
    inputs = {**_inputs(), "lpv_min_aic": None, "lpv_overfit": None}
    out = export_stage(inputs, ExportParams(formats=["mat"]), FakeContext())
    assert _mat(out)["provenance"] == {"gust_model": "gust_min_aic.json", "gust_model_sha256": "None",
                                       "config_hash": "None", "data_hash": "None", "svgpipe_version": __version__}
    assert "lpv" not in _mat(out)


@pytest.mark.parametrize(("key", "file"), [("min_aic", "models/gust_min_aic.json"),
                                           ("lpv_min_aic", "models/svg_lpv_min_aic.json")])
def test_a_model_the_rom_export_cannot_read_is_named(key, file, monkeypatch):
    from svgpipe.models.equations import gust_file_equations, lpv_file_equations

    inputs = _inputs()
    good = inputs[key]["schema"]
    inputs[key] = {**inputs[key], "schema": "not a schema"}

    def fixed(model: dict, which: str) -> dict:  # the equations are written first: they read the good schema
        return {**model, "schema": good} if which == key else model

    monkeypatch.setattr(module, "gust_file_equations", lambda m, **kw: gust_file_equations(fixed(m, "min_aic"), **kw))
    monkeypatch.setattr(module, "lpv_file_equations", lambda m, **kw: lpv_file_equations(fixed(m, "lpv_min_aic"),
                                                                                         **kw))
    with pytest.raises(InputError) as err:
        export_stage(inputs, ExportParams(formats=["mat"]), FakeContext())
    assert err.value.file == file


def test_without_a_compiler_the_fmu_export_is_one_error_naming_the_format(monkeypatch):
    from svgpipe.errors import SvgpipeError
    from svgpipe.models.export_fmu import build

    def missing(*a, **k):  # noqa: ANN002, ANN003, ANN202
        raise build.CompilerMissing("no C compiler found (cc, gcc, clang)")

    import svgpipe.models.export_fmu as fmu

    monkeypatch.setattr(fmu, "fmu_bytes", missing)
    with pytest.raises(SvgpipeError) as err:
        export_stage(_inputs(), ExportParams(formats=["fmu"]), FakeContext())
    assert str(err.value) == "export: formats [fmu]: no C compiler found (cc, gcc, clang)"


def test_an_absent_lpv_model_is_skipped_and_the_other_exported():
    inputs = {**_inputs(), "lpv_min_aic": None}
    out = export_stage(inputs, ExportParams(), FakeContext())
    assert "models:svg_lpv_min_aic.txt" not in out and "models:svg_lpv_overfit.txt" in out
    assert [m["name"] for m in out["models:index.json"]["models"]] == ["gust_min_aic", "gust_overfit",
                                                                       "svg_lpv_overfit"]


def test_a_mat_export_that_fails_is_named(monkeypatch):
    import svgpipe.models.export_mat as export_mat

    def fails(*a, **k):  # noqa: ANN002, ANN003, ANN202
        raise ValueError("the linear ROM has a NaN")

    monkeypatch.setattr(export_mat, "mat_bytes", fails)
    with pytest.raises(InputError) as err:
        export_stage(_inputs(), ExportParams(formats=["mat"]), FakeContext())
    assert (err.value.message, err.value.file) == ("cannot export the .mat file: the linear ROM has a NaN",
                                                   "models/gust_min_aic.json")


def test_the_fmu_gets_the_steady_loads_its_name_and_the_run_s_version(monkeypatch):
    import svgpipe.models.export_fmu as fmu

    seen = {}

    def build(system, provenance, *, cl0, cm0, name, version):  # noqa: ANN001, ANN202
        seen.update(provenance=provenance, cl0=cl0, cm0=cm0, name=name, version=version)
        return b"fmu", {}

    monkeypatch.setattr(fmu, "fmu_bytes", build)
    monkeypatch.setattr(fmu, "steady_loads", lambda steady: (("steady", steady), 0.0))
    inputs = {**_inputs(), "steady": {"CL0": 0.4}}
    out = export_stage(inputs, ExportParams(formats=["fmu"]), FakeContext({"provenance": PROV}))
    assert out["models:rom_min_aic.fmu"] == b"fmu" and out["models:index.json"]["exports"] == ["rom_min_aic.fmu"]
    assert (seen["cl0"], seen["cm0"], seen["name"], seen["version"]) == (("steady", {"CL0": 0.4}), 0.0,
                                                                         "svgpipe_min_aic", "1.2.3")
    assert seen["provenance"]["lpv_model"] == "svg_lpv_min_aic.json"


def test_an_lpv_model_whose_equations_cannot_be_written_is_named():
    inputs = _inputs()
    inputs["lpv_overfit"] = {k: v for k, v in inputs["lpv_overfit"].items() if k != "A0"}
    with pytest.raises(InputError) as err:
        export_stage(inputs, ExportParams(), FakeContext())
    assert err.value.file == "models/svg_lpv_overfit.json"
