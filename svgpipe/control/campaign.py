"""A closed-loop campaign: every controller on one gust, on a plant that need not be the design model.

The controllers are designed on the run's identified models (``design_*``); the plant (``plant_*``) is the run's
coupled ROM or, for synthetic data, the dataset's truth. The offline optimum has full knowledge: it is computed
on the PLANT's models. Each run's metrics come from :func:`~svgpipe.control.metrics.closed_loop_metrics`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from svgpipe.control.baselines import OnOffController, OpenLoopController, ScheduleController
from svgpipe.control.closed_loop import ClosedLoopResult, GustSpec, simulate_closed_loop
from svgpipe.control.lqr import LqrController
from svgpipe.control.metrics import closed_loop_metrics
from svgpipe.control.mpc import MpcController
from svgpipe.control.optimal import offline_optimum
from svgpipe.control.plant import CoupledPlant
from svgpipe.control.preview import with_sensor
from svgpipe.control.svg import SvgSubsystem
from svgpipe.models.controller_file import ControllerSettings
from svgpipe.models.gust_file import GustModelFile

CONTROLLERS: tuple[str, ...] = ("open-loop", "on-off", "optimal", "mpc")
"""the controllers run on the 1-cos gusts by default"""
KNOWN: tuple[str, ...] = (*CONTROLLERS, "lqr")
"""every controller :func:`make_controller` builds (``lqr``: :mod:`svgpipe.control.lqr`)"""


@dataclass(frozen=True)
class Campaign:
    """What to run: settings, the design and plant models, the controllers (default: every one of
    :data:`CONTROLLERS`, in that order) and extra MPC preview distances (m; default: none). Immutable, as its
    :class:`Run` results are: a campaign is a value the jobs read, never a place they write to."""

    settings: ControllerSettings
    design_gust: GustModelFile
    design_svg: SvgSubsystem
    plant_gust: GustModelFile
    plant_svg: SvgSubsystem
    controllers: tuple[str, ...] = CONTROLLERS
    preview_study: tuple[float, ...] = ()


@dataclass(frozen=True)
class Run:
    """One closed-loop run: controller, the preview distance it used (m; NaN where none applies), the result and
    its metrics (``extra``: e.g. the optimum's SQP iterations)."""

    controller: str
    preview_distance: float
    result: ClosedLoopResult
    metrics: dict[str, Any]


def make_controller(name: str, settings: ControllerSettings, design: tuple[GustModelFile, SvgSubsystem],
                    plant: tuple[GustModelFile, SvgSubsystem], gust: GustSpec | None = None
                    ) -> tuple[Any, dict[str, Any]]:
    """Controller ``name`` of :data:`KNOWN` and its extra metrics: the MPC (behind the preview sensor of
    ``settings.preview``) and the LQR designed on the ``design`` models, the baselines at the plant's u_inf, the
    offline optimum computed on the ``plant`` models for ``gust`` (which only it needs)."""
    u_inf = plant[0].reference.u_inf
    if name == "open-loop":
        return OpenLoopController(settings, u_inf), {}
    if name == "on-off":
        return OnOffController(settings, u_inf), {}
    if name == "optimal":
        if gust is None:
            raise ValueError("the offline optimum needs the gust it is computed for")
        opt = offline_optimum(*plant, settings, gust)
        return ScheduleController(settings, u_inf, opt.commands), {"sqp_iterations": opt.sqp_iterations,
                                                                   "optimum_model_cost": opt.costs[-1]}
    if name == "mpc":  # behind its preview sensor unless that is perfect (svgpipe.control.preview)
        s = settings
        distance = s.preview.distance if s.preview.distance is not None else s.preview_distance
        return with_sensor(MpcController(*design, s), s.preview, distance, u_inf), {}
    if name == "lqr":
        return LqrController(*design, settings), {}
    raise ValueError(f"unknown controller {name!r} (known: {', '.join(KNOWN)})")


def run_gust(c: Campaign, gust: GustSpec) -> list[Run]:
    """Every controller of the campaign on ``gust`` (the MPC also at each ``preview_study`` distance)."""
    s = c.settings
    plant = CoupledPlant(c.plant_gust, c.plant_svg, s.dt)
    jobs: list[tuple[str, float]] = []
    for name in c.controllers:
        if name == "mpc":
            jobs += [("mpc", d) for d in dict.fromkeys((s.preview_distance, *c.preview_study))]
        else:
            jobs.append((name, s.on_off.preview_distance if name == "on-off" else math.nan))
    runs = []
    for name, distance in jobs:
        ctrl, extra = make_controller(name, c.settings.with_preview(distance) if name == "mpc" else c.settings,
                                      (c.design_gust, c.design_svg), (c.plant_gust, c.plant_svg), gust)
        res = simulate_closed_loop(ctrl, plant, gust)
        m = closed_loop_metrics(res, gust, c.plant_gust.reference, s.limits, s.weights)
        runs.append(Run(name, float(distance), res, {**m, **extra}))
    return runs


def reductions(runs: list[Run]) -> list[dict[str, float]]:
    """Per run: peak dC_L reduction against open loop, and post-gust RMS of h and dC_L relative to open loop."""
    ref = next((r.metrics for r in runs if r.controller == "open-loop"), None)
    out = []
    for r in runs:
        m = r.metrics
        if ref is None:
            out.append({})
            continue
        out.append({
            "peak_dCL_reduction": 1.0 - m["peak_dCL"] / ref["peak_dCL"],
            "rms_h_post_ratio": m["rms_h_post"] / ref["rms_h_post"] if ref["rms_h_post"] > 0 else float(np.nan),
            "rms_dCL_post_ratio": (m["rms_dCL_post"] / ref["rms_dCL_post"] if ref["rms_dCL_post"] > 0
                                   else float(np.nan)),
        })
    return out
