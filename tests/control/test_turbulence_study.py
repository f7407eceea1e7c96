"""One turbulence record of the robustness study flown by the fast closed-loop path and by the previous one.

The previous path: the stepping plant's LPV step by the batch function ``lpv_step_maps`` (one step at a time),
OSQP through its public ``update``/``warm_start``/``solve``, the MPC's gust-grid indices rebuilt every period.
The fast path must give the same record: every metric equal to 1e-10 relative (they are bit-identical)."""

from __future__ import annotations

import math

import numpy as np

from svgpipe.control.campaign import Campaign
from svgpipe.control.disturbance import TurbulenceSpec
from svgpipe.control.mpc import MpcController
from svgpipe.control.robustness import PERTURBATIONS, perturbed
from svgpipe.control.svg import MagnusStep, SvgSubsystem
from svgpipe.control.turbulence_study import run_turbulence
from svgpipe.models.controller_file import ControllerSettings
from svgpipe.physics.lpv import lpv_step_maps
from svgpipe.physics.turbulence import turbulence_parameters
from svgpipe.synth.truth import SVG_SCHEDULING_FILTER, resolve_truth

TRUTH = resolve_truth("paper-eq14")
SVG = SvgSubsystem(TRUTH.lpv, SVG_SCHEDULING_FILTER, TRUTH.reference)


def _previous_path(monkeypatch) -> dict[str, int]:
    """Switch to the previous path; returns the counts of its calls (so the test sees it ran)."""
    calls = {"batch": 0, "public": 0}
    setup, grid = MpcController._setup_qp, MpcController._grid_plan

    def batch_step(self, s0, s1):
        calls["batch"] += 1
        ss = np.stack([s0, s1])
        Phi, g = lpv_step_maps(self.m, self._t, ss[:, :-1], ss[:, -1])
        return Phi[0], g[0]

    def public_osqp(self, s):
        setup(self, s)
        self._direct = None
        calls["public"] += 1

    def uncached(self, n):
        self._plans.clear()
        return grid(self, n)

    monkeypatch.setattr(MagnusStep, "__call__", batch_step)
    monkeypatch.setattr(MpcController, "_setup_qp", public_osqp)
    monkeypatch.setattr(MpcController, "_grid_plan", uncached)
    return calls


def _record(case: str) -> list[dict]:
    s = ControllerSettings(dt=5e-3)
    pg, ps, noise = perturbed(TRUTH.gust_model, SVG, next(p for p in PERTURBATIONS if p.name == case))
    c = Campaign(s, TRUTH.gust_model, SVG, pg, ps)
    sigma, length = turbulence_parameters("severe", altitude=150.0)
    spec = TurbulenceSpec("von-karman", sigma, length, duration=2.5, seed=1, ramp=0.5, warmup=1.0, name="severe")
    runs = run_turbulence(c, spec, (), controllers=("open-loop", "mpc"), noise=None if noise is None else (noise, 1))
    return [r.metrics for r in runs]


def test_the_fast_closed_loop_path_flies_the_previous_paths_record(monkeypatch):
    for case in ("all-low",):  # every plant change at once, with measurement noise
        fast = _record(case)
        with monkeypatch.context() as m:
            calls = _previous_path(m)
            previous = _record(case)
        # both MPC runs flew the previous path (each sets its QP up when built and again at the run's reset)
        assert calls["batch"] >= 2 * 500 and calls["public"] == 2 * 2
        assert [r["variant"] for r in fast] == ["", "no-preview", "perfect"]
        compared = 0
        for a, b in zip(fast, previous, strict=True):
            assert a.keys() == b.keys()
            for k, v in a.items():
                if k.startswith("step_time") or not isinstance(v, float) or math.isnan(v):
                    continue
                assert abs(v - b[k]) <= 1e-10 * max(abs(b[k]), 1e-300), (case, a["variant"], k, v, b[k])
                compared += 1
        assert compared > 30
        mpc = fast[2]
        assert mpc["svg_travel_deg_per_s"] > 1.0 and mpc["rms_dCL_ratio"] < 1.0  # the SVG did act and help
