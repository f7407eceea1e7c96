"""Stage ``control``: gust-load alleviation with the SVG -- MPC vs on-off vs open loop vs the offline optimum.

The MPC (:mod:`svgpipe.control.mpc`) is designed on the run's min-AIC gust model and its LPV SVG model; every
controller is run in closed loop on every gust of the evaluation set (default: the training gusts plus unseen
k, both signs) on the plant ``control.plant``: ``rom`` (the run's coupled ROM, i.e. the design model) or
``truth`` (the dataset's ``truth.json`` of ``svgpipe synth``: a plant the controller was not designed on).
Writes ``closed_loop.parquet`` (time histories, long format), ``control.json`` (metrics per gust and
controller; the step times are the only numbers that change from run to run), ``models/controller.json``
(what :func:`svgpipe.control.load_controller` reads); the report stage renders ``report/control.html`` and its figures
(the report stage's index page links to it; ``svgpipe report`` redoes it from the artifacts). With a
``turbulence`` section, every record of continuous turbulence is flown by the open loop, the LQR and the MPC with
no, perfect and each sensed preview (:mod:`svgpipe.control.turbulence_study`); ``control.json`` gets
``turbulence.runs`` and ``turbulence.summary``.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any, Literal, get_type_hints

import numpy as np
import pandas as pd
from pydantic import Field, PositiveFloat, create_model

from svgpipe.control.build import svg_subsystem
from svgpipe.control.campaign import CONTROLLERS, Campaign, reductions, run_gust
from svgpipe.control.closed_loop import EASA_AMPLITUDE, GustSpec
from svgpipe.control.disturbance import TurbulenceSpec
from svgpipe.control.svg import SvgSubsystem
from svgpipe.control.turbulence_study import TURBULENCE_CONTROLLERS, turbulence_rows, turbulence_summary
from svgpipe.errors import InputError
from svgpipe.models.controller_file import (
    ControllerFile,
    ControllerSettings,
    Limits,
    OnOffSettings,
    PreviewSettings,
    Weights,
    controller_to_dict,
    settings_from_dict,
)
from svgpipe.models.gust_file import GustModelFile, gust_model_from_dict
from svgpipe.models.lpv_file import lpv_model_from_dict
from svgpipe.pipeline.registry import Params, StageContext, stage
from svgpipe.stages.common import jsonable

_D = ControllerSettings()


def section_params(cls: type, doc: str, bounds: dict[str, dict[str, float]]) -> type[Params]:
    """The params model of a config section made from the domain's settings dataclass ``cls``: its keys, types and
    defaults are declared once, in ``cls`` (:mod:`svgpipe.models.controller_file`); ``bounds`` adds the pydantic
    constraints (``ge``, ``gt``, ``le``) per key, so that the config's errors name the key."""
    hints = get_type_hints(cls)
    spec: dict[str, Any] = {f.name: (hints[f.name], Field(f.default, **bounds.get(f.name, {})))
                            for f in dataclasses.fields(cls)}
    return create_model(f"{cls.__name__}Params", __base__=Params, __doc__=doc, __module__=__name__, **spec)


WeightsParams = section_params(
    Weights, "Cost weights per squared signal and second (dCL, dCM; h in m; angles in rad; rates in rad/s).",
    {f.name: {"ge": 0} for f in dataclasses.fields(Weights)})
LimitsParams = section_params(
    Limits, "0 <= theta_SVG <= theta_max_deg; |theta_SVG'| <= rate_max_deg_per_s (default 90 deg in 0.1 s).",
    {"theta_max_deg": {"gt": 0, "le": 90}, "rate_max_deg_per_s": {"gt": 0}})
PreviewParams = section_params(
    PreviewSettings, "The MPC's preview sensor: u_g measured ``distance`` m upstream (null: ``preview_distance``) "
    "with white noise ``noise_std`` m/s, a ``delay`` s and a first-order low-pass of ``bandwidth`` Hz (null: none).",
    {"distance": {"ge": 0}, "noise_std": {"ge": 0}, "delay": {"ge": 0}, "bandwidth": {"gt": 0}, "seed": {"ge": 0}})
OnOffParams = section_params(
    OnOffSettings, "The on-off baseline: threshold on u_g (m/s), looked at ``preview_distance`` m upstream "
    "(0: measured).", {"threshold": {"ge": 0}, "preview_distance": {"ge": 0}})


def _default_preview_study() -> list[Any]:
    return [PreviewParams(noise_std=0.5, delay=0.05, bandwidth=10.0), PreviewParams(noise_std=1.0),
            PreviewParams(delay=0.2), PreviewParams(delay=0.5)]


class TurbulenceParams(Params):
    """Continuous vertical turbulence as the closed-loop disturbance (:mod:`svgpipe.physics.turbulence`): each
    intensity (``light``/``moderate``/``severe`` of MIL-F-8785C's low-altitude model, or sigma_w in m/s) times each
    seed, ``duration`` s (the first 2 s are the fade-in and are not scored)."""

    spectrum: Literal["von-karman", "dryden"] = "von-karman"
    intensities: list[Literal["light", "moderate", "severe"] | PositiveFloat] = Field(
        default_factory=lambda: ["moderate"])
    altitude: float = Field(150.0, gt=0, lt=304.8)
    """m above ground: the scale length L_w = altitude (MIL-F-8785C, below 1000 ft)"""
    scale_length: PositiveFloat | None = None
    """m; overrides the altitude's (e.g. 762: CS-25.341(b))"""
    duration: float = Field(10.0, gt=2.0)
    seeds: list[int] = Field(default_factory=lambda: [0])
    dt: PositiveFloat | None = None
    """controller and plant period of these runs in s (default: the control stage's); e.g. 0.005 makes them 5x
    cheaper (the MPC's 10 ms prediction grid is 2 periods)"""
    controllers: list[Literal["open-loop", "lqr", "mpc"]] = Field(
        default_factory=lambda: list(TURBULENCE_CONTROLLERS))
    preview_study: list[PreviewParams] = Field(default_factory=_default_preview_study)  # type: ignore[valid-type]
    """MPC preview sensors to compare with the perfect preview and with none"""


class GustParams(Params):
    """A gust to evaluate: reduced frequency k = pi b / H, sign +1 (up) / -1 (down), amplitude (m/s)."""

    k: PositiveFloat
    sign: Literal[1, -1]
    amplitude: PositiveFloat = EASA_AMPLITUDE


class ControlParams(Params):
    """Config section ``control``."""

    plant: Literal["rom", "truth"] = "rom"
    """the closed-loop plant: the run's coupled ROM, or the dataset's truth.json (synthetic data)"""
    truth_file: str = "truth.json"
    """the truth, relative to the dataset folder (plant: truth)"""
    dt: PositiveFloat | None = None
    """controller period in s (default: the data's time step)"""
    prediction_step: PositiveFloat = _D.prediction_step
    """MPC grid step in s, rounded to a whole number of periods"""
    horizon: PositiveFloat = _D.horizon
    knot_steps: int = Field(_D.knot_steps, ge=1)
    preview_distance: float = Field(_D.preview_distance, ge=0)
    """gust preview of the MPC, m upstream of the leading edge"""
    preview_study: list[float] = Field(default_factory=lambda: [0.0, 10.0])
    """more MPC preview distances (m), run on the upward gusts to show the value of preview"""
    weights: WeightsParams = Field(default_factory=WeightsParams)
    limits: LimitsParams = Field(default_factory=LimitsParams)
    on_off: OnOffParams = Field(default_factory=OnOffParams)
    preview: PreviewParams = Field(default_factory=PreviewParams)  # type: ignore[valid-type]
    """the MPC's preview sensor (default: perfect)"""
    turbulence: TurbulenceParams | None = None
    """closed-loop runs in continuous turbulence besides the gusts (default: none)"""
    estimator: Literal["filters", "kalman"] = "filters"
    sqp_iterations: int = Field(1, ge=1, le=10)
    gusts: list[GustParams] | None = None
    """the evaluation gusts; default: the dataset's gust cases plus ``unseen_k`` with both signs"""
    unseen_k: list[PositiveFloat] = Field(default_factory=lambda: [0.3, 1.5])
    gust_t0: float = Field(0.5, ge=0)
    """time (s) at which the gust front reaches the leading edge (the preview needs a lead)"""
    tail: PositiveFloat = 1.0
    """simulated time (s) after the gust has passed; the post-gust RMS is taken over its first second"""
    controllers: list[Literal["open-loop", "on-off", "optimal", "mpc", "lqr"]] = Field(
        default_factory=lambda: list(CONTROLLERS))


def data_time_step(cases: pd.DataFrame) -> float:
    """The time step (s) of the dataset's gust cases (the smallest, if they differ)."""
    gust = cases[cases["kind"].astype(str) == "gust"]
    dts = pd.to_numeric((gust if len(gust) else cases)["dt"], errors="coerce").dropna()
    if not len(dts):
        raise InputError("the cases table has no time step: set control.dt", key="control.dt")
    return float(dts.min())


def settings_for(params: ControlParams, dt: float) -> ControllerSettings:
    """Controller settings from the config section; the prediction step rounded to whole periods of dt."""
    data = params.model_dump(include={"horizon", "knot_steps", "preview_distance", "weights", "limits", "on_off",
                                      "preview", "estimator", "sqp_iterations"})
    data["dt"] = dt
    data["prediction_step"] = max(1, round(params.prediction_step / dt)) * dt
    if params.horizon < data["prediction_step"]:
        raise InputError(f"must be at least one prediction step ({data['prediction_step']} s)",
                         key="control.horizon")
    return settings_from_dict(data, prefix="control.")


def gust_set(params: ControlParams, cases: pd.DataFrame) -> list[tuple[GustSpec, bool]]:
    """(gust, is a training gust) for the evaluation set, in a fixed order: by sign (up first), then k."""
    def spec(k: float, sign: int, amplitude: float) -> GustSpec:
        return GustSpec(float(k), int(sign), float(amplitude), params.gust_t0, params.tail)

    if params.gusts is not None:
        items = [(spec(g.k, g.sign, g.amplitude), False) for g in params.gusts]
    else:
        found: dict[tuple[float, int], tuple[GustSpec, bool]] = {}
        gust = cases[cases["kind"].astype(str) == "gust"]
        for _, row in gust.iterrows():
            k, sign, amp = float(row["k"]), int(np.sign(row["gust_amplitude"])), abs(float(row["gust_amplitude"]))
            if math.isfinite(k) and k > 0 and sign != 0:
                found[(round(k, 9), sign)] = (spec(k, sign, amp), True)
        for k in params.unseen_k:
            for sign in (1, -1):
                found.setdefault((round(k, 9), sign), (spec(k, sign, EASA_AMPLITUDE), False))
        items = list(found.values())
    if not items:
        raise InputError("no gusts to evaluate: the dataset has no gust cases; list them in control.gusts",
                         key="control.gusts")
    return sorted(items, key=lambda it: (-it[0].sign, it[0].k, it[0].amplitude))


def plant_models(params: ControlParams, data_dir: Path, gust: GustModelFile, svg: SvgSubsystem
                 ) -> tuple[GustModelFile, SvgSubsystem]:
    """The closed-loop plant: the design models (``rom``) or the dataset's truth (``truth``)."""
    if params.plant == "rom":
        return gust, svg
    from svgpipe.synth.truth import SVG_SCHEDULING_FILTER, resolve_truth

    path = data_dir / params.truth_file
    if not path.is_file():
        raise InputError(f"plant: truth needs the dataset's {params.truth_file} (svgpipe synth writes it)",
                         file=path, key="control.plant")
    truth = resolve_truth(path)
    if truth.gust_model is None:
        raise InputError("plant: truth needs a SINDYc gust truth (the potential-flow truth cannot be stepped); "
                         "use plant: rom", file=path, key="control.plant")
    return truth.gust_model, SvgSubsystem(truth.lpv, SVG_SCHEDULING_FILTER, truth.reference, truth.lpv_scheduling,
                                          truth.lpv_input)


def work(item: tuple[Campaign, GustSpec]) -> list[Any]:
    """One gust of the campaign (a top-level function, so that ``ctx.map`` can ship it to other processes)."""
    return run_gust(*item)


def work_turbulence(item: tuple[Campaign, TurbulenceSpec, tuple[PreviewSettings, ...], tuple[str, ...]]
                    ) -> list[dict[str, Any]]:
    """One turbulence record of the campaign (top-level, for ``ctx.map``): JSON-able rows."""
    return turbulence_rows(*item)


def turbulence_specs(t: TurbulenceParams) -> list[TurbulenceSpec]:
    """The records of the ``turbulence`` section: intensities x seeds."""
    from svgpipe.physics.turbulence import turbulence_parameters

    specs = []
    for intensity in t.intensities:
        sigma, length = turbulence_parameters(intensity, t.altitude, t.scale_length)
        name = intensity if isinstance(intensity, str) else f"{sigma:g}m/s"
        specs += [TurbulenceSpec(t.spectrum, sigma, length, t.duration, int(seed), name=name) for seed in t.seeds]
    return specs


def turbulence_results(params: ControlParams, campaign: Campaign, ctx: StageContext) -> dict[str, Any] | None:
    """The ``turbulence`` part of control.json (rows per record and controller, the summary), or None."""
    t = params.turbulence
    if t is None:
        return None
    previews = tuple(PreviewSettings(**p.model_dump()) for p in t.preview_study)
    items = [(campaign, spec, previews, tuple(dict.fromkeys(t.controllers))) for spec in turbulence_specs(t)]
    rows = [r for part in ctx.map(work_turbulence, items, label="turbulence runs") for r in part]
    return {"runs": rows, "summary": turbulence_summary(rows)}


def _rows(gust: GustSpec, training: bool, runs: list[Any]) -> tuple[list[dict[str, Any]], list[pd.DataFrame]]:
    metrics, frames = [], []
    for r, red in zip(runs, reductions(runs), strict=True):
        head = {"gust": gust.label, "k": gust.k, "sign": gust.sign, "amplitude": gust.amplitude,
                "controller": r.controller, "preview_distance": r.preview_distance}
        metrics.append({**head, "training_gust": training, **r.metrics, **red})
        res = r.result
        frame = pd.DataFrame({"t": res.t, "u_g": res.u_g, **{k: res.signals[k] for k in ("dCL", "dCM", "h", "theta")},
                              "theta_svg": res.theta_svg})
        for key, value in reversed(head.items()):
            frame.insert(0, key, value)
        frames.append(frame)
    return metrics, frames


@stage(
    name="control",
    inputs={
        "data": "source:data",
        "cases": "ingest/cases.parquet",
        "min_aic": "sindy-grid/models:gust_min_aic.json",
        "lpv": "lpv/models:svg_lpv_min_aic.json",
    },
    outputs=("closed_loop.parquet", "control.json", "models:controller.json"),
    params=ControlParams,
)
def control(inputs: dict[str, Any], params: ControlParams, ctx: StageContext) -> dict[str, Any]:
    """Closed-loop gust-load alleviation: MPC with gust preview vs on-off vs open loop vs offline optimum."""
    design_gust = gust_model_from_dict(inputs["min_aic"])
    if design_gust.mode == "prescribed":
        raise InputError("the controller needs a free or clamped wing model; this run identified its gust model "
                         "with prescribed motion", key="structure.mode")
    design_lpv = lpv_model_from_dict(inputs["lpv"])
    dt = params.dt or data_time_step(inputs["cases"])
    settings = settings_for(params, dt)
    design_svg = svg_subsystem(design_lpv)
    plant_gust, plant_svg = plant_models(params, Path(inputs["data"]), design_gust, design_svg)
    gusts = gust_set(params, inputs["cases"])
    items = []
    for g, _ in gusts:
        study = tuple(params.preview_study) if g.sign > 0 else ()
        items.append((Campaign(settings, design_gust, design_svg, plant_gust, plant_svg,
                               tuple(dict.fromkeys(params.controllers)), study), g))
    results = ctx.map(work, items, label="closed-loop runs")
    metrics, frames, step_times = [], [], []
    for (g, training), runs in zip(gusts, results, strict=True):
        m, f = _rows(g, training, runs)
        metrics += m
        frames += f
        step_times += [t for r in runs if r.controller == "mpc" and r.preview_distance == settings.preview_distance
                       for t in r.result.stats.step_times]
    summary = _summary(metrics, step_times, settings)
    turb_settings = settings if params.turbulence is None or params.turbulence.dt is None else \
        settings_for(params, params.turbulence.dt)
    turbulence = turbulence_results(params, Campaign(turb_settings, design_gust, design_svg, plant_gust, plant_svg),
                                    ctx)
    if turbulence is not None:
        bad = sum(r["violations"] + r["qp_failures"] for r in turbulence["runs"])
        if bad:
            summary["warnings"].append(f"turbulence runs: {bad} limit violations or QP failures")
    for w in summary["warnings"]:
        ctx.warn(w)
    ctx.note("mpc_step_time_us", {k: summary["mpc_step_time"][k] for k in ("median_us", "p99_us")})
    history = pd.concat(frames, ignore_index=True)
    spec = ControllerFile(settings, "gust_min_aic.json", "svg_lpv_min_aic.json",
                          {"designed_on": {"gust": "gust_min_aic.json", "lpv": "svg_lpv_min_aic.json"},
                           "evaluated_on_plant": params.plant})
    body = jsonable({"plant": params.plant, "settings": controller_to_dict(spec), "runs": metrics,
                     "summary": summary, **({"turbulence": turbulence} if turbulence is not None else {})})
    return {"closed_loop.parquet": history, "control.json": body,
            "models:controller.json": jsonable(controller_to_dict(spec))}


def _summary(metrics: list[dict[str, Any]], step_times: list[float], s: ControllerSettings) -> dict[str, Any]:
    """Totals and the MPC-vs-optimum ratios per gust (at the MPC's own preview distance)."""
    by_gust: dict[str, dict[str, dict[str, Any]]] = {}
    for m in metrics:
        key = m["controller"] if m["controller"] != "mpc" else f"mpc@{m['preview_distance']:g}"
        by_gust.setdefault(m["gust"], {})[key] = m
    ratios, warnings = {}, []
    mpc_key = f"mpc@{s.preview_distance:g}"
    for gust, runs in by_gust.items():
        opt, mpc = runs.get("optimal"), runs.get(mpc_key)
        if opt and mpc and runs[mpc_key]["sign"] > 0 and opt["peak_dCL_reduction"] > 0:
            ratios[gust] = mpc["peak_dCL_reduction"] / opt["peak_dCL_reduction"]
    times = np.asarray(step_times) * 1e6 if step_times else np.zeros(1)
    violations = int(sum(m["violations"] for m in metrics))
    failures = int(sum(m["qp_failures"] for m in metrics))
    if violations:
        warnings.append(f"{violations} time levels broke the SVG limits")
    if failures:
        warnings.append(f"{failures} MPC QPs failed (the previous plan was used)")
    return {"mpc_over_optimum_peak_reduction": ratios,
            "mpc_over_optimum_min": min(ratios.values()) if ratios else None,
            "violations": violations, "qp_failures": failures,
            "mpc_step_time": {"median_us": float(np.median(times)), "p99_us": float(np.percentile(times, 99)),
                              "max_us": float(np.max(times)), "steps": len(step_times)},
            "warnings": warnings}
