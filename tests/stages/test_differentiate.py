"""Stage differentiate: columns, methods recorded, exact u_g_dot kept, closed-form derivatives."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from pydantic import ValidationError

from svgpipe.errors import InputError
from svgpipe.pipeline import store
from svgpipe.pipeline.testing import FakeContext
from svgpipe.stages.differentiate import DERIVATIVE_COLUMNS, DifferentiateParams, differentiate

T = np.linspace(0.0, 1.0, 501)


def deltas(ug_dot=None):
    w = 2 * np.pi
    ug_dot = w * np.cos(w * T) if ug_dot is None else ug_dot
    return pd.DataFrame(
        {
            "case_id": "c",
            "t": T,
            "CL": 0.0,
            "CM": 0.0,
            "dCL": np.sin(w * T),
            "dCM": T**2,
            "h": 0.1 * T**3,
            "theta": np.cos(w * T),
            "theta_svg": 0.5 * T,
            "u_g": np.sin(w * T),
            "u_g_dot": ug_dot,
        }
    )


@pytest.mark.parametrize(
    "params", [{}, {"method": "spectral"}, {"method": "savitzky-golay", "window": 21, "order": 4}]
)
def test_closed_forms(params):
    w = 2 * np.pi
    out = differentiate({"deltas": deltas()}, DifferentiateParams(**params), FakeContext())
    d = out["derivatives.parquet"]
    for name, value in out.items():
        store.encode(name, value)
    assert tuple(d.columns) == DERIVATIVE_COLUMNS
    np.testing.assert_allclose(d["dCL_dot"], w * np.cos(w * T), atol=2e-3)
    np.testing.assert_allclose(d["dCM_dot"], 2 * T, atol=1e-6)
    np.testing.assert_allclose(d["h_dot"], 0.3 * T**2, atol=1e-6)
    np.testing.assert_allclose(d["h_ddot"], 0.6 * T, atol=1e-4)
    np.testing.assert_allclose(d["theta_ddot"], -(w**2) * np.cos(w * T), atol=0.1)
    np.testing.assert_allclose(d["theta_svg_dot"], 0.5, atol=1e-8)
    assert (d["u_g_dot"] == deltas()["u_g_dot"]).all()  # exact one kept
    rec = out["differentiate.json"]
    assert rec["method"] == (params.get("method", "savitzky-golay")) and rec["u_g_dot"]["computed"] == []


def test_u_g_dot_computed_when_missing():
    out = differentiate({"deltas": deltas(np.full(len(T), np.nan))}, DifferentiateParams(), FakeContext())
    d = out["derivatives.parquet"]
    np.testing.assert_allclose(d["u_g_dot"], 2 * np.pi * np.cos(2 * np.pi * T), atol=2e-3)
    assert out["differentiate.json"]["u_g_dot"]["computed"] == ["c"]


def test_recorded_method_and_bad_params():
    ctx = FakeContext()
    out = differentiate({"deltas": deltas()}, DifferentiateParams(window=7, order=3), ctx)
    assert out["differentiate.json"]["second_derivative"] == (
        "savitzky-golay(order=3, window=7): deriv=2 of the same local polynomial"
    )
    assert ctx.notes["derivative_method"] == "savitzky-golay(order=3, window=7)"
    with pytest.raises(ValidationError):
        DifferentiateParams(method="spectral", window=5)
    with pytest.raises(ValidationError):
        DifferentiateParams(method="pysindy:Nope")
    with pytest.raises(InputError, match="shorter than the Savitzky-Golay window"):
        differentiate({"deltas": deltas().iloc[:5]}, DifferentiateParams(), FakeContext())


def test_library_method_via_stage():
    p = DifferentiateParams(
        method="pysindy:SmoothedFiniteDifference",
        kwargs={"smoother_kws": {"window_length": 11, "polyorder": 3}},
    )
    d = differentiate({"deltas": deltas()}, p, FakeContext())["derivatives.parquet"]
    np.testing.assert_allclose(d["h_dot"][5:-5], 0.3 * T[5:-5] ** 2, atol=1e-5)
