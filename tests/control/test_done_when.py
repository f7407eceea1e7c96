"""Issue 15's "done when", on `svgpipe synth paper-eq14` data: the MPC designed on the IDENTIFIED models, the
dataset's TRUTH as the closed-loop plant (the offline optimum knows the truth and the whole gust).

Thresholds are the issue's: peak |dC_L| reduction >= 90 % of the optimum's and more than on-off's; post-gust RMS of
h and dC_L (the second after the gust has passed) no more than open loop's; downward gusts never worse than open
loop (up to 1e-6 relative: the QP's tolerance moves the SVG by less than 0.01 deg); no limit violated, no QP
failure; more preview, more reduction; the same run twice gives the same numbers.
"""

from __future__ import annotations

import numpy as np
import pytest

from svgpipe.control.campaign import Campaign, reductions, run_gust
from svgpipe.control.closed_loop import GustSpec, simulate_closed_loop
from svgpipe.control.metrics import closed_loop_metrics
from svgpipe.control.mpc import MpcController

pytestmark = pytest.mark.xdist_group("control")
TABLE4_K = (0.05, 0.1, 0.2, 0.4, 0.6, 0.8, 1.0, 2.0)


def campaign(ident, settings, controllers, study=()):
    return Campaign(settings, ident.gust, ident.svg, ident.truth_gust, ident.truth_svg, controllers, study)


def by_controller(runs):
    return {(r.controller, r.preview_distance if r.controller == "mpc" else None): {**r.metrics, **red}
            for r, red in zip(runs, reductions(runs), strict=True)}


@pytest.mark.parametrize("k", TABLE4_K)
def test_upward_gust_mpc_reaches_the_optimum_beats_on_off_and_leaves_the_wing_quiet(identified, settings, k):
    runs = by_controller(run_gust(campaign(identified, settings, ("open-loop", "on-off", "optimal", "mpc")),
                                  GustSpec(k, +1)))
    mpc, opt, onoff = runs[("mpc", 30.0)], runs[("optimal", None)], runs[("on-off", None)]
    assert opt["peak_dCL_reduction"] > 0.3  # the actuator can do something at every k (a sanity check)
    assert mpc["peak_dCL_reduction"] >= 0.9 * opt["peak_dCL_reduction"]
    assert mpc["peak_dCL_reduction"] > onoff["peak_dCL_reduction"]
    assert mpc["rms_h_post_ratio"] <= 1.0 and mpc["rms_dCL_post_ratio"] <= 1.0
    for r in runs.values():
        assert r["violations"] == 0
    assert mpc["qp_failures"] == 0 and mpc["qp_iterations_mean"] > 0


@pytest.mark.parametrize("k", TABLE4_K)
def test_downward_gust_mpc_is_never_worse_than_open_loop(identified, settings, k):
    runs = by_controller(run_gust(campaign(identified, settings, ("open-loop", "mpc")), GustSpec(k, -1)))
    mpc, ol = runs[("mpc", 30.0)], runs[("open-loop", None)]
    for key in ("peak_dCL", "peak_dCM", "peak_h", "peak_theta", "rms_h_post", "rms_dCL_post"):
        assert mpc[key] <= ol[key] * (1 + 1e-6), key
    assert mpc["svg_max_deg"] < 0.01  # the SVG can only spoil lift: it stays flush
    assert mpc["violations"] == 0 and mpc["qp_failures"] == 0


@pytest.mark.parametrize("k", (0.4, 1.0))
def test_preview_shows_its_value(identified, settings, k):
    runs = by_controller(run_gust(campaign(identified, settings, ("open-loop", "mpc"), (0.0, 10.0)), GustSpec(k, 1)))
    red = [runs[("mpc", d)]["peak_dCL_reduction"] for d in (0.0, 10.0, 30.0)]
    assert red[0] < red[1] < red[2]
    assert red[2] - red[0] > 0.2  # 30 m of preview buys more than 20 points of peak reduction here


def test_closed_loop_runs_are_deterministic(identified, settings):
    gust = GustSpec(2.0, 1)
    plant = identified.plant()
    a = simulate_closed_loop(MpcController(identified.gust, identified.svg, settings), plant, gust)
    b = simulate_closed_loop(MpcController(identified.gust, identified.svg, settings), plant, gust)
    np.testing.assert_array_equal(a.theta_svg, b.theta_svg)
    for key, value in a.signals.items():
        np.testing.assert_array_equal(value, b.signals[key])
    assert a.stats.iterations == b.stats.iterations
    assert np.max(a.theta_svg) > 1.0  # it did act


def test_sqp_variant_solves_and_does_as_well(identified, settings):
    gust, plant = GustSpec(1.0, 1), identified.plant()
    ref = gust_metrics(identified, settings, gust, plant)
    sqp = gust_metrics(identified, settings.__class__(**{**settings.__dict__, "sqp_iterations": 3}), gust, plant)
    assert sqp["qp_failures"] == 0 and sqp["violations"] == 0
    assert sqp["qp_iterations_mean"] > ref["qp_iterations_mean"]  # three QPs per step
    assert sqp["peak_dCL"] <= ref["peak_dCL"] * 1.02


def test_kalman_estimator_option_controls_as_well_as_the_filters(identified, settings):
    gust, plant = GustSpec(0.4, 1), identified.plant()
    ref = gust_metrics(identified, settings, gust, plant)
    kal = gust_metrics(identified, settings.__class__(**{**settings.__dict__, "estimator": "kalman"}), gust, plant)
    assert kal["qp_failures"] == 0
    assert kal["peak_dCL"] == pytest.approx(ref["peak_dCL"], rel=0.02)


def gust_metrics(ident, settings, gust, plant):
    ctrl = MpcController(ident.gust, ident.svg, settings)
    return closed_loop_metrics(simulate_closed_loop(ctrl, plant, gust), gust, plant.rom.plant.ref, settings.limits)
