"""The ``ingest`` stage's glue against its docstrings, typed in: the section's defaults and refusals word for word,
the options handed to the case reader, the case table's extra columns as numbers or strings, the long table built
from the cases (first-seen column order, NaN where a case lacks a column, the case ids as strings), and the stage
as registered (issue 33: the stage glue's mutmut survivors). Reading real files is test_ingest.py's."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from svgpipe.io.dataset.case_reader import CaseOptions, CaseResult
from svgpipe.pipeline.registry import REGISTRY
from svgpipe.stages import ingest as module
from svgpipe.stages.ingest import IngestParams


def test_the_section_s_defaults():
    p = IngestParams()
    assert (p.cases, p.columns, p.units, p.signs, p.optional, p.dt, p.resample_dt, p.resample_method, p.window,
            p.drop_step0) == ("cases.csv", {"CL": "cl", "CM": "cm"}, {}, {}, ["theta_svg"], None, "auto", "cubic",
                              None, True)


def test_the_limits_and_choices():
    assert IngestParams(columns={"CL": "lift"}).columns == {"CL": "lift"}  # lift-only data: CM may be left out
    for method in ("cubic", "pchip", "akima", "linear"):
        assert IngestParams(resample_method=method).resample_method == method
    assert IngestParams(resample_dt=None).resample_dt is None and IngestParams(resample_dt=1e-3).resample_dt == 1e-3
    assert IngestParams(signs={"h": -1, "theta": 1}).signs == {"h": -1, "theta": 1}
    for bad in ({"dt": 0.0}, {"resample_dt": 0.0}, {"resample_dt": "fast"}, {"resample_method": "spline"},
                {"signs": {"h": 2}}, {"window": (0.0, 1.0, 2.0)}):
        with pytest.raises(ValidationError):
            IngestParams(**bad)


@pytest.mark.parametrize(("columns", "message"), [
    ({"CM": "cm"}, "columns must map CL to a column name"),
    ({"CL": "force", "CM": "force"}, "two signals are mapped to the same column"),
    ({"CL": "cl", "CM": "cm", "h": "cl"}, "two signals are mapped to the same column"),
])
def test_the_columns_refusals_word_for_word(columns, message):
    with pytest.raises(ValidationError) as err:
        IngestParams(columns=columns)
    assert message in str(err.value)


def test_the_case_reader_gets_every_option_but_the_case_file():
    p = IngestParams(cases="runs.csv", columns={"CL": "a", "h": "b"}, units={"h": "mm"}, signs={"h": -1},
                     optional=[], dt=2e-3, resample_dt=None, resample_method="pchip", window=(0.1, None),
                     drop_step0=False)
    assert module._options(p) == CaseOptions(columns={"CL": "a", "h": "b"}, units={"h": "mm"}, signs={"h": -1},
                                             optional=[], dt=2e-3, resample_dt=None, resample_method="pchip",
                                             window=(0.1, None), drop_step0=False)


def test_an_extra_column_is_numbers_when_every_filled_value_is_one():
    got = module._metadata_column(["1.5", "", " ", "-2e3"])
    assert got.dtype == np.float64
    np.testing.assert_array_equal(got, [1.5, np.nan, np.nan, -2000.0])
    text = module._metadata_column(["1.5", "fine mesh", ""])
    assert text.dtype == object and text.tolist() == ["1.5", "fine mesh", ""]


def _result(cid: object, **columns: list[float]) -> CaseResult:
    return CaseResult({k: np.asarray(v, dtype=float) for k, v in columns.items()}, {"case_id": cid}, {})


def test_the_long_table_one_row_per_case_and_sample_in_first_seen_column_order():
    results = [_result("b", t=[0.0, 0.1], CL=[1.0, 2.0]), _result(7, t=[0.0, 0.1, 0.2], CM=[3.0, 4.0, 5.0],
                                                                  CL=[6.0, 7.0, 8.0])]
    table = module._long_table(results)
    assert table.column_names == ["case_id", "t", "CL", "CM"]
    assert table.num_rows == 5
    assert table.column("case_id").to_pylist() == ["b", "b", "7", "7", "7"]
    assert str(table.schema.field("case_id").type) == "large_string"
    assert all(str(table.schema.field(n).type) == "double" for n in ("t", "CL", "CM"))
    assert table.column("CL").to_pylist() == [1.0, 2.0, 6.0, 7.0, 8.0]
    cm = table.column("CM").to_numpy()
    assert np.isnan(cm[:2]).all() and cm[2:].tolist() == [3.0, 4.0, 5.0]
    assert table.column("t").to_pylist() == [0.0, 0.1, 0.0, 0.1, 0.2]


def test_the_stage_as_registered():
    st = REGISTRY["ingest"]
    assert st.implementation is module.ingest and st.params_model is IngestParams
    assert st.inputs == {"data": "source:data"}
    assert st.outputs == ("timeseries.parquet", "cases.parquet", "ingest.json")
    assert st.uses == ("reference", "structure")
