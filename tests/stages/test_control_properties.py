"""The control stage's summary (what the control issue's done-when is judged by), recomputed from the per-run
metrics for random campaigns (issue 33): the MPC-over-optimum ratio of each up gust at the MPC's own preview
distance, ``mpc_over_optimum_min`` their MINIMUM, the totals of violations and QP failures, the step-time
percentiles."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from svgpipe.models.controller_file import ControllerSettings
from svgpipe.stages.control import _summary

S = ControllerSettings()


@st.composite
def campaigns(draw):
    metrics = []
    for g in range(draw(st.integers(1, 5))):
        sign = draw(st.sampled_from([1, -1]))
        gust = f"k{g}{'+' if sign > 0 else '-'}"
        for controller, distance in (("optimal", None), ("mpc", S.preview_distance), ("mpc", 0.0), ("on-off", None)):
            if draw(st.booleans()) or controller != "on-off":
                metrics.append({"gust": gust, "controller": controller, "sign": sign,
                                "preview_distance": distance,
                                "peak_dCL_reduction": draw(st.floats(-0.2, 0.9)),
                                "violations": draw(st.integers(0, 3)), "qp_failures": draw(st.integers(0, 2))})
    return metrics


@settings(max_examples=60, deadline=None)
@given(metrics=campaigns(), times=st.lists(st.floats(1e-6, 1e-2), max_size=30))
def test_the_summary_is_recomputed_from_the_runs(metrics, times):
    out = _summary(metrics, times, S)
    want = {}
    for g in {m["gust"] for m in metrics}:
        opt = [m for m in metrics if m["gust"] == g and m["controller"] == "optimal"][0]
        mpc = [m for m in metrics if m["gust"] == g and m["controller"] == "mpc"
               and m["preview_distance"] == S.preview_distance][0]
        if mpc["sign"] > 0 and opt["peak_dCL_reduction"] > 0:
            want[g] = mpc["peak_dCL_reduction"] / opt["peak_dCL_reduction"]
    assert out["mpc_over_optimum_peak_reduction"] == pytest.approx(want, rel=1e-12)
    if want:
        assert out["mpc_over_optimum_min"] == pytest.approx(sorted(want.values())[0], rel=1e-12)
    else:
        assert out["mpc_over_optimum_min"] is None
    assert out["violations"] == sum(m["violations"] for m in metrics)
    assert out["qp_failures"] == sum(m["qp_failures"] for m in metrics)
    us = sorted(x * 1e6 for x in times) or [0.0]
    assert out["mpc_step_time"]["median_us"] == pytest.approx(float(np.median(us)))
    assert out["mpc_step_time"]["max_us"] == pytest.approx(us[-1])
    assert out["mpc_step_time"]["p99_us"] == pytest.approx(float(np.percentile(us, 99)))
    assert out["mpc_step_time"]["steps"] == len(times)
    assert bool(out["violations"]) == any("broke the SVG limits" in w for w in out["warnings"])
    assert bool(out["qp_failures"]) == any("QPs failed" in w for w in out["warnings"])


def test_the_minimum_ratio_is_the_worst_gust():
    runs = []
    for gust, mpc, opt in (("a", 0.3, 0.6), ("b", 0.5, 0.55), ("c", 0.2, 0.8)):
        runs += [{"gust": gust, "controller": "optimal", "sign": 1, "preview_distance": None,
                  "peak_dCL_reduction": opt, "violations": 0, "qp_failures": 0},
                 {"gust": gust, "controller": "mpc", "sign": 1, "preview_distance": S.preview_distance,
                  "peak_dCL_reduction": mpc, "violations": 0, "qp_failures": 0}]
    out = _summary(runs, [], S)
    assert out["mpc_over_optimum_min"] == pytest.approx(0.25)
    assert out["warnings"] == []
