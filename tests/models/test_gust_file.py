import json

import numpy as np
import pytest

from svgpipe.errors import InputError
from svgpipe.models.gust_file import (
    SCHEMA,
    dumps_gust_model,
    gust_model_from_dict,
    gust_model_to_dict,
    load_gust_model,
    save_gust_model,
)
from svgpipe.physics.structure import PAPER_STRUCTURE
from svgpipe.synth.paper_models import paper_eq14_model, paper_eq16_model


def minimal() -> dict:
    return {
        "schema": SCHEMA,
        "states": ["dCL", "dCM"],
        "terms": ["h_ddot_b", "zK_dot_ug_uinf", "zW_dot_hdot_b"],
        "coefficients": [[-0.0992, 6.21, 0.0], [0.0, 1.64, -0.0485]],
        "reference": {"chord": 3.54, "span": 0.708, "u_inf": 70.0, "rho": 1.225},
        "structure": {"x_theta": 0.2, "r2": 0.333, "mass": 50.0, "g": 9.81,
                      "eigenvalues": {"heave": [-0.619, 31.3], "pitch": [-2.95, 134.0]}},
    }


def test_paper_models():
    m14 = paper_eq14_model().model
    assert np.count_nonzero(m14.coefficients) == 4
    row = dict(zip(m14.terms, m14.coefficients[0], strict=True))
    assert row["h_ddot_b"] == -0.0992 and row["zK_dot_ug_uinf"] == 6.21
    m16 = paper_eq16_model().model
    assert np.count_nonzero(m16.coefficients) == 16
    assert dict(zip(m16.terms, m16.coefficients[0], strict=True))["h_ddot_b"] == -0.241


@pytest.mark.parametrize("factory", [paper_eq14_model, paper_eq16_model])
def test_round_trip_exact_and_deterministic(tmp_path, factory):
    obj = factory()
    path = tmp_path / "m.json"
    save_gust_model(obj, path)
    back = load_gust_model(path)
    np.testing.assert_array_equal(back.model.coefficients, obj.model.coefficients)
    assert back.model.terms == obj.model.terms
    assert back.structure == obj.structure and back.reference == obj.reference
    assert back.wagner.amplitudes == obj.wagner.amplitudes and back.kuessner.rates == obj.kuessner.rates
    assert back.mode == "free" and back.metadata == obj.metadata
    save_gust_model(back, tmp_path / "again.json")
    assert (tmp_path / "again.json").read_bytes() == path.read_bytes()
    assert list(json.loads(path.read_text())) == sorted(gust_model_to_dict(obj))
    assert [p.name for p in tmp_path.iterdir()] and not list(tmp_path.glob("*.tmp"))


def test_eigenvalue_form_gives_paper_structure():
    obj = gust_model_from_dict(minimal())
    assert obj.structure == PAPER_STRUCTURE
    assert obj.mode == "free" and obj.metadata == {}
    assert dumps_gust_model(obj).endswith("\n")


def mutate(path: str, value):
    d = minimal()
    keys = path.split(".")
    target = d
    for k in keys[:-1]:
        target = target[k]
    if value is KeyError:
        del target[keys[-1]]
    else:
        target[keys[-1]] = value
    return d


@pytest.mark.parametrize("path,value,key,msg", [
    ("schema", "svgpipe.sindyc/2", "schema", "expected"),
    ("states", ["dCM", "dCL"], "states", "expected"),
    ("terms", ["h_ddot_b", "bogus", "zW_dot_hdot_b"], "terms[1]", "unknown signal"),
    ("coefficients", [[1.0, 2.0], [0.0, 0.0, 0.0]], "coefficients[0]", "expected 3 values"),
    ("coefficients", [[1.0, "x", 0.0], [0.0, 0.0, 0.0]], "coefficients[0][1]", "finite number"),
    ("coefficients", [[1.0, float("nan"), 0.0], [0.0, 0.0, 0.0]], "coefficients[0][1]", "finite number"),
    ("reference.u_inf", -1.0, "reference.u_inf", "> 0"),
    ("reference.chord", KeyError, "reference.chord", "missing"),
    ("structure.eigenvalues.heave", [1.0], "structure.eigenvalues.heave", "real, imag"),
    ("structure.omega_h", 30.0, "structure.omega_h", "unknown key"),
    ("mode", "floating", "mode", "expected one of"),
    ("extra", 1, "extra", "unknown key"),
])
def test_bad_content_names_key(tmp_path, path, value, key, msg):
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(mutate(path, value)))
    with pytest.raises(InputError) as exc:
        load_gust_model(p)
    assert exc.value.key == key
    assert msg in exc.value.message
    assert str(p) in str(exc.value)


def test_decoupled_form_and_duplicate_terms():
    d = minimal()
    d["structure"] = {"x_theta": 0.2, "r2": 0.333, "mass": 50.0, "g": 9.81, "omega_h": 31.4,
                      "omega_theta": 125.0, "zeta_h": 0.02, "zeta_theta": 0.02}
    assert gust_model_from_dict(d).structure.omega_h == 31.4
    d["terms"] = ["h_ddot_b", "h_ddot_b", "zW_dot_hdot_b"]
    with pytest.raises(InputError, match="duplicate"):
        gust_model_from_dict(d)


def test_bad_json_reports_line(tmp_path):
    p = tmp_path / "broken.json"
    p.write_text('{\n  "schema": "svgpipe.sindyc/1",\n  "states": [,]\n}\n')
    with pytest.raises(InputError) as exc:
        load_gust_model(p)
    assert exc.value.line == 3 and "invalid JSON" in exc.value.message
    with pytest.raises(InputError, match="cannot read"):
        load_gust_model(tmp_path / "missing.json")


def test_coefficients_over_places_eq14_on_a_larger_library():
    from svgpipe.models.gust_file import coefficients_over
    from svgpipe.synth.paper_models import paper_eq14_model

    terms = ["dCL", "dCM", "h_ddot_b", "zW_dot_hdot_b", "zK_dot_ug_uinf", "theta_dot*dCL"]
    xi = coefficients_over(paper_eq14_model(), terms)
    expected = [[0, 0, -0.0992, 0, 6.21, 0], [0, 0, 0, -0.0485, 1.64, 0]]  # Eq. 14 as printed
    assert xi.tolist() == expected
    with pytest.raises(ValueError, match="zK_dot_ug_uinf"):
        coefficients_over(paper_eq14_model(), ["h_ddot_b", "zW_dot_hdot_b"])


def test_model_files_say_what_they_are_about(tmp_path):
    """The reference records the point C_M is about and which values the user gave; a clamped or prescribed
    model carries no structural parameters it never uses; a free one must (issue 12)."""
    import dataclasses
    import json

    from svgpipe.errors import InputError
    from svgpipe.models.gust_file import gust_model_from_dict, gust_model_to_dict

    base = dataclasses.replace(paper_eq14_model(), cm_about=0.25, reference_given=("chord", "u_inf"))
    d = json.loads(json.dumps(gust_model_to_dict(base)))
    assert d["reference"]["cm_about"] == 0.25 and d["reference"]["given"] == ["chord", "u_inf"]
    back = gust_model_from_dict(d)
    assert back.cm_about == 0.25 and back.reference_given == ("chord", "u_inf")
    for mode in ("clamped", "prescribed"):
        d = gust_model_to_dict(dataclasses.replace(base, mode=mode))
        assert d["structure"] is None
        assert gust_model_from_dict(json.loads(json.dumps(d))).mode == mode
    d = gust_model_to_dict(base) | {"structure": None}
    with pytest.raises(InputError, match="structure: a model in mode 'free' needs its structure"):
        gust_model_from_dict(d)


@pytest.mark.parametrize("hyper", [
    {"normalize_columns": True, "alpha": 3.16e-5, "threshold_CL": 0.004, "threshold_CM": 0.004},  # before issue 26's
    {"normalize_columns": True, "alpha_CL": 1e-5, "alpha_CM": 1e-4, "threshold_CL": 0.01, "threshold_CM": 0.004},
])
def test_a_model_file_with_one_or_two_alphas_loads_and_keeps_its_hyperparameters(tmp_path, hyper):
    """The grid's hyperparameters are free metadata: a file written before the per-equation alpha (one shared
    ``alpha``) loads as a new one does, and both give their equations' alphas."""
    from svgpipe.ident.sindy.grid import equation_alphas

    path = tmp_path / "m.json"
    path.write_text(json.dumps(minimal() | {"metadata": {"hyperparameters": hyper}}))
    loaded = load_gust_model(path)
    assert loaded.metadata["hyperparameters"] == hyper
    want = (hyper["alpha"],) * 2 if "alpha" in hyper else (hyper["alpha_CL"], hyper["alpha_CM"])
    assert equation_alphas(loaded.metadata["hyperparameters"]) == want
