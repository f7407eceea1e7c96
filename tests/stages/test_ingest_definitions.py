"""The ``ingest`` stage's glue against its docstrings, typed in: the section's defaults and refusals word for word,
the options handed to the case reader, the case table's extra columns as numbers or strings, the long table built
from the cases (first-seen column order, NaN where a case lacks a column, the case ids as strings), and the stage
as registered (issue 33: the stage glue's mutmut survivors). Reading real files is test_ingest.py's."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from pydantic import ValidationError
from refusals import refusal  # tests/support

from svgpipe.io.dataset.case_reader import CaseOptions, CaseResult
from svgpipe.io.fluent.write import write_report_file
from svgpipe.pipeline.registry import REGISTRY
from svgpipe.pipeline.testing import FakeContext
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
    assert IngestParams(resample_dt="auto").resample_dt == "auto"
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
    assert refusal(IngestParams, {"columns": columns}) == message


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


FORMULA = ("CM(elastic_axis) = CM(moment_point) + (elastic_axis - moment_point) * (CL cos(theta) + CD sin(theta)); "
           "chord fractions from the leading edge, CM nose-up, CL up, CD downstream, theta the pitch angle (rad, "
           "nose-up; trim incidence neglected)")


def _one_case(folder: Path, header: str = "case_id,kind,files,mesh,k\n", row: str = "s1,svg,a.out,fine,0.3\n"
              ) -> None:
    """One SVG case: a report file of 10 uniform steps (cl = 0..9, cm = -cl, flow time = step x 0.01 s)."""
    steps = np.arange(1, 11)
    write_report_file(folder / "a.out", name="a", columns=("cl", "cm", "flow-time"), steps=steps,
                      data=np.column_stack([steps - 1.0, 1.0 - steps, steps * 0.01]))
    (folder / "cases.csv").write_text(header + row)


def test_the_record_notes_and_case_table_of_a_moment_transfer(tmp_path):
    _one_case(tmp_path)
    ctx = FakeContext({"reference": {"moment_point": 0.25, "chord": 2.0}, "structure": "clamped"})
    out = module.ingest({"data": tmp_path}, IngestParams(units={"CL": "1"}, signs={"CM": -1}), ctx)
    report = out["ingest.json"]
    assert list(report["cases"]) == ["s1"] and report["repairs"] == {"s1": {}}
    assert {k: v for k, v in report.items() if k not in ("cases", "repairs")} == {
        "columns": {"CL": "cl", "CM": "cm"}, "units": {"CL": "1"}, "signs": {"CM": -1},
        "resample": {"dt": "auto", "method": "cubic", "used": ["uniform step: time rebuilt from the step index"]},
        "reference": {"chord": 2.0, "span": 0.708, "u_inf": 70.0, "rho": 1.225, "moment_point": 0.25,
                      "elastic_axis": 0.5},
        "structure_mode": "clamped",
        "moment_transfer": {"from": 0.25, "to": 0.5, "formula": FORMULA},
        "renamed_metadata": {"k": "k_given"}, "n_cases": 1, "n_rows": 10}
    assert ctx.notes == {"resampling": ["uniform step: time rebuilt from the step index"],
                         "moment_transfer": "C_M moved from 0.25 c to the elastic axis at 0.5 c", "replaced_steps": {}}
    assert ctx.mapped == ["read case files"] and ctx.warnings == []
    row = out["cases.parquet"].iloc[0]
    assert (row["mesh"], row["k_given"]) == ("fine", 0.3) and math.isnan(row["k"])  # ours (svg case: no k)


def test_without_a_transfer_no_note_and_no_formula(tmp_path):
    _one_case(tmp_path, "case_id,kind,files\n", "s1,svg,a.out\n")
    ctx = FakeContext({"structure": "clamped"})
    report = module.ingest({"data": tmp_path}, IngestParams(), ctx)["ingest.json"]
    assert report["moment_transfer"] is None and report["renamed_metadata"] == {}
    assert set(ctx.notes) == {"resampling", "replaced_steps"}


def test_lift_only_data_is_warned_word_for_word(tmp_path):
    _one_case(tmp_path)
    ctx = FakeContext({"structure": "clamped"})
    out = module.ingest({"data": tmp_path}, IngestParams(columns={"CL": "cl"}), ctx)
    assert ctx.warnings == [
        "ingest.columns maps no CM (lift-only data): C_M = 0 in every case; sindy-grid identifies dC_L alone with "
        "structure.mode prescribed or clamped (a free wing needs CM); residuals, lti, lpv and control need CM"]
    assert out["timeseries.parquet"].column("CM").to_pylist() == [0.0] * 10
