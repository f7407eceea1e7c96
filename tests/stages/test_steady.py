"""Stage steady: C_L^0, C_M^0 from values, a steady case, or a window; deltas checked exactly."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from pydantic import ValidationError
from steady_data import data

from svgpipe.errors import InputError
from svgpipe.pipeline import store
from svgpipe.pipeline.testing import FakeContext
from svgpipe.stages.steady import SteadyParams, steady


def test_auto_window_per_case():
    out = steady(data(), SteadyParams(source="window"), FakeContext())
    for name, value in out.items():
        store.encode(name, value)
    d = out["deltas.parquet"]
    assert set(d["case_id"]) == {"g1", "g2"}  # the steady case is dropped
    g1 = d[d.case_id == "g1"]
    np.testing.assert_allclose(g1["dCL"], np.where(g1["t"] >= 0.5, 1.0, 0.0), atol=1e-15)
    np.testing.assert_allclose(g1["dCM"], np.where(g1["t"] >= 0.5, -1.0, 0.0), atol=1e-15)
    rec = out["steady.json"]["cases"]
    assert rec["g2"]["CL0"] == pytest.approx(0.4) and rec["g2"]["n"] == 5
    assert list(d.columns[:6]) == ["case_id", "t", "CL", "CM", "dCL", "dCM"]


def test_values_and_steady_case():
    out = steady(data(), SteadyParams(source="values", values={"CL": 0.476, "CM": -0.0171}), FakeContext())
    d = out["deltas.parquet"]
    np.testing.assert_allclose(d["dCL"], d["CL"] - 0.476)
    out2 = steady(data(), SteadyParams(source="steady-case", last_fraction=0.5), FakeContext())
    assert out2["steady.json"]["cases"]["g1"]["CL0"] == pytest.approx(0.476)
    assert out2["steady.json"]["cases"]["g1"]["CM0"] == pytest.approx(-0.0171)


def test_explicit_window():
    out = steady(data(), SteadyParams(source="window", window=(0.55, 0.95)), FakeContext())
    assert out["steady.json"]["cases"]["g1"]["CL0"] == pytest.approx(1.5)


def test_errors():
    with pytest.raises(ValidationError, match="needs values"):
        SteadyParams(source="values")
    with pytest.raises(ValidationError):
        SteadyParams(window=(1.0, 0.5))
    d = data()
    d["cases"].loc[0, "gust_amplitude"] = 0.0
    with pytest.raises(InputError, match="steady.window: case 'g1' has no gust front"):
        steady(d, SteadyParams(source="window"), FakeContext())
    with pytest.raises(InputError, match="only 0 samples"):
        steady(data(), SteadyParams(source="window", window=(5.0, 6.0)), FakeContext())


def test_the_default_takes_the_one_steady_case_and_else_the_pre_gust_windows():
    """source: auto (the default) = steady-case when the dataset has exactly one kind: steady case (the paper's
    C_L^0, C_M^0; SVG cases have no gust front to average before), else window."""
    out = steady(data(), SteadyParams(), FakeContext())
    assert out["steady.json"]["source"] == "steady-case" and out["steady.json"]["requested"] == "auto"
    assert out["steady.json"]["cases"]["g1"]["CL0"] == pytest.approx(0.476)
    assert out["steady.json"]["cases"]["g2"]["CM0"] == pytest.approx(-0.0171)
    d = data()
    d["cases"] = d["cases"][d["cases"]["kind"] != "steady"]
    d["timeseries"] = d["timeseries"][d["timeseries"]["case_id"].isin(d["cases"]["case_id"])]
    out = steady(d, SteadyParams(), FakeContext())
    assert out["steady.json"]["source"] == "window"
    assert out["steady.json"]["cases"]["g2"]["CL0"] == pytest.approx(0.4)
    with pytest.raises(InputError, match="steady.case"):
        steady(data(), SteadyParams(source="steady-case", case="g1"), FakeContext())


def _with_two_steady_cases():
    d = data()
    st2 = d["timeseries"][d["timeseries"]["case_id"] == "st"].assign(case_id="st2", CL=0.9, CM=0.3)
    d["timeseries"] = pd.concat([d["timeseries"], st2], ignore_index=True)
    d["cases"] = pd.concat([d["cases"], pd.DataFrame({"case_id": ["st2"], "kind": ["steady"],
                                                      "gust_amplitude": [0.0], "gust_t0": [np.nan]})],
                           ignore_index=True)
    return d


def test_the_default_with_two_steady_cases_is_the_window_unless_one_is_named():
    """source: auto with more than one steady case and no steady.case: which steady case is the paper's C_L^0 is
    not known, so the pre-gust windows are used (module docstring: steady-case only with EXACTLY one), and both
    steady cases are dropped from the deltas; naming one (steady.case) takes it."""
    out = steady(_with_two_steady_cases(), SteadyParams(), FakeContext())
    rec = out["steady.json"]
    assert rec["source"] == "window" and rec["requested"] == "auto"
    assert rec["dropped_steady_cases"] == ["st", "st2"]
    assert rec["cases"]["g1"]["CL0"] == pytest.approx(0.5) and rec["cases"]["g2"]["CM0"] == pytest.approx(-0.01)
    assert set(out["deltas.parquet"]["case_id"]) == {"g1", "g2"}
    named = steady(_with_two_steady_cases(), SteadyParams(case="st2", last_fraction=0.5), FakeContext())
    assert named["steady.json"]["source"] == "steady-case"
    assert named["steady.json"]["cases"]["g1"]["CL0"] == pytest.approx(0.9)
