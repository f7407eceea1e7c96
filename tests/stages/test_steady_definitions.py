"""The ``steady`` stage against its docstrings, typed in: the config section's defaults, limits and messages, the
per-case arrays in the table's order of first appearance (a case without a row in the cases table: no kind, no
gust), the stage as registered and the notes it leaves (issue 33: the stage glue's mutmut survivors)."""

from __future__ import annotations

import math

import pandas as pd
import pytest
from pydantic import ValidationError
from refusals import refusal  # tests/support
from steady_data import data

from svgpipe.pipeline.registry import REGISTRY
from svgpipe.pipeline.testing import FakeContext
from svgpipe.stages import steady as module
from svgpipe.stages.steady import SteadyParams, _case_loads, steady


def test_the_section_s_defaults():
    p = SteadyParams()
    assert (p.source, p.values, p.case, p.last_fraction, p.window, p.min_samples) == (
        "auto", None, None, 0.25, "auto", 2)
    assert SteadyParams(source="auto", window="auto") == p


def test_the_section_s_limits_at_and_past_their_bounds():
    assert SteadyParams(last_fraction=1.0).last_fraction == 1.0
    assert SteadyParams(min_samples=1).min_samples == 1
    for bad in ({"last_fraction": 1.0 + 1e-9}, {"last_fraction": 0.0}, {"min_samples": 0}):
        with pytest.raises(ValidationError):
            SteadyParams(**bad)


@pytest.mark.parametrize(("given", "message"), [
    ({"source": "values"}, "source: values needs values: {CL: <C_L^0>, CM: <C_M^0>}"),
    ({"source": "values", "values": {"CL": 0.4}}, "source: values needs values: {CL: <C_L^0>, CM: <C_M^0>}"),
    ({"source": "window", "values": {"CL": 0.4, "CM": 0.0}}, "values is only used with source: values (source is "
                                                              "'window')"),
    ({"source": "window", "case": "st"}, "case is only used with source: steady-case"),
    ({"window": (0.5, 0.5)}, "window [t0, t1] needs t0 < t1, got [0.5, 0.5]"),
])
def test_the_section_s_refusals_word_for_word(given, message):
    assert refusal(SteadyParams, given) == message


def test_the_cases_in_the_table_s_order_and_one_without_a_row_has_no_kind_and_no_gust():
    d = data()
    ts = d["timeseries"]
    extra = ts[ts["case_id"] == "g1"].assign(case_id="orphan")
    ts = pd.concat([ts[ts["case_id"] == "g2"], extra, ts[ts["case_id"] != "g2"]], ignore_index=True)
    loads = _case_loads(ts, d["cases"])
    assert [c.case_id for c in loads] == ["g2", "orphan", "g1", "st"]
    orphan = loads[1]
    assert (orphan.kind, orphan.gust_amplitude) == ("", 0.0) and math.isnan(orphan.gust_t0)
    assert (loads[0].kind, loads[0].gust_amplitude, loads[0].gust_t0) == ("gust", -1.0, 0.5)
    out = steady({**d, "timeseries": ts.drop(ts.index[ts["case_id"] == "orphan"])}, SteadyParams(), FakeContext())
    assert list(out["steady.json"]["cases"]) == ["g2", "g1"]


def test_the_stage_as_registered():
    st = REGISTRY["steady"]
    assert st.implementation is module.steady and st.params_model is SteadyParams
    assert st.inputs == {"timeseries": "ingest/timeseries.parquet", "cases": "ingest/cases.parquet"}
    assert st.outputs == ("deltas.parquet", "steady.json")


@pytest.mark.parametrize(("params", "shown"), [(SteadyParams(), "steady-case (auto)"),
                                               (SteadyParams(source="steady-case"), "steady-case"),
                                               (SteadyParams(source="window"), "window")])
def test_the_notes_name_the_rule_and_the_values_per_case(params, shown):
    ctx = FakeContext()
    out = steady(data(), params, ctx)
    used = out["steady.json"]["cases"]
    assert ctx.notes == {"steady_source": shown,
                         "steady_values": {c: [v["CL0"], v["CM0"]] for c, v in used.items()}}
    assert list(used) == ["g1", "g2"]
