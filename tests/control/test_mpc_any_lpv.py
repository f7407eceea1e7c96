"""Issue 27: the MPC works with whatever LPV model the data selected, and issue 15's closed-loop figures hold for
each kind: peak dC_L reduction >= 90 % of the offline optimum's, post-gust RMS of h and dC_L no more than open
loop's, no limit violated, no QP failure.

The LPV models are hand-made files (``tests/support/lpv_kinds.py``, written with the ``svgpipe.lpv/1`` writer
and read back); the controller is designed on them and on the paper's Eq.-14 gust model, and the plant is the
same models (the offline optimum knows them and the whole gust). Measured here (k = 0.4 / 1.0): paper form
0.99 / 0.99 of the optimum's cut, p = u = theta_SVG (3 states) 0.99 / 0.97, (z_K, |theta_SVG'|) 0.98 / 1.00,
(z_K, h) - / 0.99. A strongly rate-scheduled lag (A_rate = -0.3 1/s per rad/s, the lag 60 % faster at the
rate limit) is harder for the LTV linearisation of |theta_SVG'|: 0.73 at k = 0.4 (not part of the suite; README,
"Gust-load alleviation": the optimum retracts from a hold at the rate limit, which a linearisation at zero rate
cannot see).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from lpv_kinds import subsystem, write_kind

from svgpipe.control import load_controller
from svgpipe.control.campaign import Campaign, reductions, run_gust
from svgpipe.control.closed_loop import GustSpec, simulate_closed_loop
from svgpipe.control.plant import CoupledPlant
from svgpipe.models.controller_file import ControllerFile, ControllerSettings, controller_to_dict
from svgpipe.models.gust_file import gust_model_to_dict
from svgpipe.synth.truth import resolve_truth

PAPER = resolve_truth("paper-eq14")
REF = PAPER.reference
CASES = [("paper", 0.4), ("paper", 1.0), ("angle3", 0.4), ("angle3", 1.0), ("rate2", 0.4), ("rate2", 1.0),
         ("heave", 1.0)]


@pytest.mark.parametrize(("kind", "k"), CASES, ids=[f"{c}-k{k}" for c, k in CASES])
def test_mpc_reaches_the_optimum_and_leaves_the_wing_quiet_for_every_lpv_kind(kind, k, tmp_path):
    svg = subsystem(kind, tmp_path, REF)
    campaign = Campaign(ControllerSettings(), PAPER.gust_model, svg, PAPER.gust_model, svg,
                        ("open-loop", "optimal", "mpc"))
    runs = run_gust(campaign, GustSpec(k, +1))
    got = {r.controller: {**r.metrics, **red} for r, red in zip(runs, reductions(runs), strict=True)}
    mpc, opt = got["mpc"], got["optimal"]
    assert opt["peak_dCL_reduction"] > 0.3  # the actuator can do something (a sanity check)
    assert mpc["peak_dCL_reduction"] >= 0.9 * opt["peak_dCL_reduction"]
    assert mpc["rms_h_post_ratio"] <= 1.0 and mpc["rms_dCL_post_ratio"] <= 1.0
    assert mpc["qp_failures"] == 0 and all(r["violations"] == 0 for r in got.values())


def test_load_controller_builds_the_mpc_of_a_model_file_scheduled_on_the_rate(tmp_path):
    """``load_controller`` on a controller file naming a (z_K, |theta_SVG'|) model: the MPC steps, and the same
    closed loop as the one designed directly on the subsystem."""
    write_kind("rate2", tmp_path, REF).rename(tmp_path / "svg_lpv_min_aic.json")
    (tmp_path / "gust_min_aic.json").write_text(json.dumps(gust_model_to_dict(PAPER.gust_model)))
    settings = ControllerSettings(horizon=0.2)
    (tmp_path / "controller.json").write_text(json.dumps(controller_to_dict(ControllerFile(settings))))
    ctrl = load_controller(tmp_path / "controller.json")
    gust = GustSpec(2.0, +1, tail=0.1)
    svg = subsystem("rate2", tmp_path, REF)
    res = simulate_closed_loop(ctrl, CoupledPlant(PAPER.gust_model, svg, settings.dt), gust)
    assert np.max(res.theta_svg) > 0.5 and ctrl.stats.failures == 0
    assert ctrl.svg_model.svg.signals == ("z_K(theta_svg)", "|theta_svg'|")
