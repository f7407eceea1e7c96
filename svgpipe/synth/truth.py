"""The ground truth a synthetic dataset is generated from, and its clean (noise-free) simulation.

A :class:`Truth` is either a SINDYc gust model (paper Eq. 14 or 16, or a user's model file in
``svgpipe.sindyc/1``) run through the coupled ROM, or the potential-flow model of
:mod:`svgpipe.synth.potential`; plus an LPV model of the SVG-induced loads (Eq. 17-18). For an
SVG case the LPV output y = [dC_L, dC_M] is driven by its scheduling signals and input, by default the
paper's u = p = Kuessner-filtered theta_SVG (rad); it is added to the gust model's loads and forces Eq. 1
(``CaseForcing.extra_loads``): total dC_L = response to the wing's own motion + LPV output. An LPV truth
scheduled by the wing's heave or pitch is coupled with Eq. 1 both ways; :func:`simulate_cases` then iterates
the coupled simulation to its fixed point.

Truth JSON (the ``lpv`` key, ``svgpipe.lpv/1`` matrices A0..D1, plus A2.. for more scheduling signals)::

    "lpv": {"A0": ..., ..., "scheduling": {"p": ["z_K(theta_svg)", "h"], "u": "z_K(theta_svg)"}}

``p`` is one name or a list (one per scheduling signal, in matrix order), ``u`` one name, both from
:data:`svgpipe.ident.lpv.library.SCHEDULING_SIGNALS`; without ``scheduling`` (or with the legacy
``"kuessner(theta_svg)"``) p = u = z_K(theta_svg).

Signs and units: h in m positive UP, theta in rad positive nose-up, theta_SVG in deg in the
files (rad in the LPV scheduling), u_g in m/s positive up, C_M about the elastic axis (mid-chord),
positive nose-up; loads are deltas from the steady state (C_L^0, C_M^0).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from svgpipe.errors import InputError
from svgpipe.ident.lpv.library import PAPER_SIGNAL, SCHEDULING_SIGNALS, SvgRecord, scheduling_inputs
from svgpipe.models.gust_file import GustModelFile, gust_model_from_dict
from svgpipe.models.simulate import time_grid
from svgpipe.physics.gust import OneMinusCosGust
from svgpipe.physics.indicial import KUESSNER_SEARS_SPARKS, indicial_from_lists, kuessner_filter
from svgpipe.physics.lpv import AnyLpvModel, lpv_from_dict, lpv_to_dict, simulate_lpv
from svgpipe.physics.reference import Reference
from svgpipe.physics.rom import coupled_rom
from svgpipe.physics.rom_types import CaseForcing
from svgpipe.physics.structure import PAPER_STRUCTURE, Structure
from svgpipe.physics.svg_coupling import COUPLING_TOLERANCE, MAX_COUPLING_PASSES, FixedPointError, svg_fixed_point
from svgpipe.synth.design import GustCase, PrescribedMotion, SteadyCase, SvgCase, TurbulenceCase
from svgpipe.synth.paper_models import paper_eq14_model, paper_eq16_model
from svgpipe.synth.potential import PotentialFlowModel, potential_rom
from svgpipe.synth.svg_truth import SvgLpvTruth, paper_like_svg_truth

__all__ = ["COUPLING_TOLERANCE", "MAX_COUPLING_PASSES", "PRESETS", "STRUCTURES", "CaseSignals", "Truth",
           "lpv_truth_dict", "resolve_truth", "simulate_cases", "svg_loads", "time_grid"]

PRESETS: tuple[str, ...] = ("paper-eq14", "paper-eq16", "potential")

SVG_SCHEDULING_FILTER = KUESSNER_SEARS_SPARKS
"""The Kuessner function of the LPV scheduling p = u = theta_SVG (rad) * h_Kuessner."""

LEGACY_SIGNAL_NAMES = {"kuessner(theta_svg)": PAPER_SIGNAL}
"""Scheduling names of older truth files."""


@dataclass(frozen=True)
class Truth:
    """What generates the loads: exactly one of ``gust_model`` (SINDYc) or ``potential``; the LPV truth of
    the SVG loads with the names of its scheduling signals and input."""

    preset: str
    gust_model: GustModelFile | None
    potential: PotentialFlowModel | None
    lpv: AnyLpvModel
    reference: Reference
    structure: Structure
    lpv_scheduling: tuple[str, ...] = (PAPER_SIGNAL,)
    lpv_input: str = PAPER_SIGNAL

    @property
    def svg(self) -> SvgLpvTruth:
        return SvgLpvTruth(self.lpv, self.lpv_scheduling, self.lpv_input)

    @property
    def paper_scheduling(self) -> bool:
        """p = u = z_K(theta_svg), one signal: the paper's form."""
        return self.lpv_scheduling == (PAPER_SIGNAL,) and self.lpv_input == PAPER_SIGNAL


@dataclass(frozen=True)
class CaseSignals:
    """Clean signals of one case on ``t`` (s, from 0): loads are deltas from the steady state.

    h in m (up), theta in rad (nose-up), theta_svg in deg, u_g in m/s (up).
    """

    t: np.ndarray
    dCL: np.ndarray
    dCM: np.ndarray
    h: np.ndarray
    theta: np.ndarray
    theta_svg_deg: np.ndarray
    u_g: np.ndarray


def _lpv_part(raw: Any, path: Path) -> SvgLpvTruth:
    """The LPV truth of a truth file's ``lpv`` section (matrices and ``scheduling``, module docstring)."""
    if not isinstance(raw, dict):
        raise InputError("must be an object", file=path, key="lpv")
    try:
        model = lpv_from_dict(raw)
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"bad LPV truth: {exc}", file=path, key="lpv") from exc
    sch = raw.get("scheduling") or {}
    if not isinstance(sch, dict):
        raise InputError("must be an object", file=path, key="lpv.scheduling")
    p = sch.get("p", PAPER_SIGNAL)
    names = [p] if isinstance(p, str) else p
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise InputError(f"expected a signal name or a list of names, got {p!r}", file=path, key="lpv.scheduling.p")
    names = [LEGACY_SIGNAL_NAMES.get(n, n) for n in names]
    u = LEGACY_SIGNAL_NAMES.get(str(sch.get("u", PAPER_SIGNAL)), str(sch.get("u", PAPER_SIGNAL)))
    for key, value in [*(("lpv.scheduling.p", n) for n in names), ("lpv.scheduling.u", u)]:
        if value not in SCHEDULING_SIGNALS:
            raise InputError(f"unknown scheduling signal {value!r} (known: {', '.join(SCHEDULING_SIGNALS)})",
                             file=path, key=key)
    if len(names) != model.n_p:
        raise InputError(f"{len(names)} scheduling signals named for {model.n_p} scheduled blocks (A1..A"
                         f"{model.n_p})", file=path, key="lpv.scheduling.p")
    return SvgLpvTruth(model, tuple(names), u)


def _potential_part(raw: Any, path: Path) -> PotentialFlowModel:
    if not isinstance(raw, dict):
        raise InputError("must be an object", file=path, key="potential")
    try:
        kw: dict[str, Any] = {}
        if "lift_slope_factor" in raw:
            kw["lift_slope_factor"] = float(raw["lift_slope_factor"])
        if "apparent_mass" in raw:
            kw["apparent_mass"] = bool(raw["apparent_mass"])
        for name in ("wagner", "kuessner"):
            if name in raw:
                kw[name] = indicial_from_lists(name, raw[name]["amplitudes"], raw[name]["rates"])
        return PotentialFlowModel(**kw)
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"bad potential-flow truth: {exc}", file=path, key="potential") from exc


def _load_user_truth(path: Path) -> Truth:
    """A gust-model file (``svgpipe.sindyc/1``, optionally with an ``lpv`` key in ``svgpipe.lpv/1``),
    or a wrapper ``{"gust_model": {...} | null, "potential": {...} | null, "lpv": {...}}`` such as a
    dataset's own ``truth.json``. Without an LPV part the paper-like SVG truth is used."""
    try:
        raw = json.loads(path.read_text())
    except FileNotFoundError as exc:
        raise InputError("truth file not found (and not a preset: " + ", ".join(PRESETS) + ")",
                         file=path) from exc
    except json.JSONDecodeError as exc:
        raise InputError(f"not valid JSON: {exc.msg}", file=path, line=exc.lineno) from exc
    if not isinstance(raw, dict):
        raise InputError("a truth file must hold a JSON object", file=path)
    lpv_raw = raw.get("lpv")
    svg = SvgLpvTruth(paper_like_svg_truth()) if lpv_raw is None else _lpv_part(lpv_raw, path)
    lpv, lpv_kw = svg.model, {"lpv_scheduling": svg.scheduling, "lpv_input": svg.input}
    wrapper = "gust_model" in raw or "potential" in raw
    if wrapper and raw.get("gust_model") is None:
        if raw.get("potential") is None:
            raise InputError("needs a gust model or a potential-flow model", file=path, key="gust_model")
        return Truth(str(path), None, _potential_part(raw["potential"], path), lpv, Reference(), PAPER_STRUCTURE,
                     **lpv_kw)
    gust_raw = raw["gust_model"] if wrapper else {k: v for k, v in raw.items() if k != "lpv"}
    model = gust_model_from_dict(gust_raw, file=path)  # validates, naming file and key path
    if model.mode not in ("free", "clamped"):
        raise InputError(f"a synthetic truth needs mode 'free' or 'clamped', not {model.mode!r}", file=path,
                         key="mode")
    return Truth(str(path), model, None, lpv, model.reference, model.structure, **lpv_kw)


def resolve_truth(preset_or_path: str | Path) -> Truth:
    """A :class:`Truth` from a preset name (:data:`PRESETS`) or the path of a truth JSON file."""
    name = str(preset_or_path)
    if name in ("paper-eq14", "paper-eq16"):
        model = paper_eq14_model() if name == "paper-eq14" else paper_eq16_model()
        return Truth(name, model, None, paper_like_svg_truth(), model.reference, model.structure)
    if name == "potential":
        return Truth(name, None, PotentialFlowModel(), paper_like_svg_truth(), Reference(), PAPER_STRUCTURE)
    return _load_user_truth(Path(preset_or_path))


def lpv_truth_dict(truth: Truth) -> dict[str, Any]:
    """The ``lpv`` section of a dataset's truth.json: the matrices (``svgpipe.lpv/1`` keys) and ``scheduling``
    (module docstring); the paper's scheduling keeps the layout older truth files have."""
    lpv: dict[str, Any] = lpv_to_dict(truth.lpv)
    kuessner = {"amplitudes": list(SVG_SCHEDULING_FILTER.amplitudes), "rates": list(SVG_SCHEDULING_FILTER.rates)}
    if truth.paper_scheduling:  # the layout older truth files have
        lpv["scheduling"] = {
            "p": "kuessner(theta_svg)", "u": "kuessner(theta_svg)", "theta_svg_unit": "rad", "kuessner": kuessner,
            "note": "p = u = theta_SVG (rad) * h_Kuessner (Duhamel, zero initial state at t = 0)",
        }
    else:
        names = (*truth.lpv_scheduling, truth.lpv_input)
        lpv["scheduling"] = {
            "p": list(truth.lpv_scheduling), "u": truth.lpv_input, "theta_svg_unit": "rad", "kuessner": kuessner,
            "units": {n: SCHEDULING_SIGNALS[n].unit for n in names},
            "note": "p_i multiplies A_i, B_i, C_i, D_i (i = 1..n_p, in this order); signals as in "
                    "svgpipe.ident.lpv.library: z_K(theta_svg) = theta_SVG (rad) * h_Kuessner (Duhamel, zero "
                    "initial state at t = 0), h and theta the wing's heave (m, up) and pitch (rad, nose-up)",
        }
    return lpv


def svg_loads(truth: Truth, t: np.ndarray, theta_svg_deg: np.ndarray, theta_svg_rate: np.ndarray,
              h: np.ndarray | None = None, theta: np.ndarray | None = None) -> np.ndarray:
    """LPV output y (n_t, 2) = [dC_L, dC_M] for the SVG angle (deg, deg/s) on ``t``, and the wing's heave h (m)
    and pitch theta (rad) when the truth is scheduled by them (zero when not given)."""
    rad = np.deg2rad(theta_svg_deg)
    if truth.paper_scheduling:
        p, _ = kuessner_filter(t, rad, truth.reference, y_dot=np.deg2rad(theta_svg_rate), fn=SVG_SCHEDULING_FILTER)
        y, _ = simulate_lpv(truth.lpv, t, p, p)
        return np.asarray(y, dtype=float)
    zeros = np.zeros_like(rad)
    record = SvgRecord(t, np.zeros((len(t), 2)), rad, np.deg2rad(theta_svg_rate), zeros if h is None else h,
                       zeros if theta is None else theta)
    P, u = scheduling_inputs(truth.lpv_scheduling, truth.lpv_input, record, ref=truth.reference,
                             kuessner=SVG_SCHEDULING_FILTER)
    y, _ = simulate_lpv(truth.lpv, t, P, u)
    return np.asarray(y, dtype=float)


def _forcing(truth: Truth, case: GustCase | SvgCase | SteadyCase | TurbulenceCase, dt: float,
             motion: PrescribedMotion | None = None, prescribed: bool = False) -> tuple[CaseForcing, np.ndarray]:
    ref = truth.reference
    t = time_grid(case.duration(ref.b, ref.u_inf), dt)
    zeros = np.zeros_like(t)
    svg_deg = zeros
    extra = None
    moving = None
    if prescribed:
        moving = (motion.signals(t, ref.b, ref.u_inf) if motion is not None
                  else {k: zeros for k in ("h", "theta", "h_dot", "theta_dot", "h_ddot", "theta_ddot")})
    if isinstance(case, GustCase):  # the analytic gust: integrated exactly (svgpipe.physics.rom_gust)
        gust = OneMinusCosGust.from_k(case.k, case.sign, case.amplitude, case.gust_t0, ref)
        u_g, u_g_dot = gust.velocity(t)
        return CaseForcing(t=t, u_g=u_g, u_g_dot=u_g_dot, motion=moving, gust=gust), svg_deg
    if isinstance(case, TurbulenceCase):  # sampled u_g: the ROM takes it linear between the samples
        u_g, u_g_dot = case.velocity(t, ref.u_inf)
        return CaseForcing(t=t, u_g=u_g, u_g_dot=u_g_dot, motion=moving), svg_deg
    if isinstance(case, SvgCase):
        svg_deg, svg_rate = case.schedule.angle(t)
        h, theta = (moving["h"], moving["theta"]) if moving is not None else (None, None)
        extra = svg_loads(truth, t, svg_deg, svg_rate, h, theta)
    return CaseForcing(t=t, u_g=zeros, u_g_dot=zeros, extra_loads=extra, motion=moving), svg_deg


STRUCTURES = ("free", "prescribed", "clamped")
"""How a synthetic wing moves: free (Eq. 1), prescribed (given motion), clamped (fixed)."""


def _run(truth: Truth, cf: list[CaseForcing], mode: str) -> Any:
    """One batched simulation of the truth's wing on the forcings (RomResult-like: dCL, dCM, h, theta)."""
    if truth.gust_model is not None:
        gm = truth.gust_model
        return coupled_rom(
            gm.model.terms, np.asarray(gm.model.coefficients, dtype=float)[None], cf,
            structure=gm.structure, ref=gm.reference, wagner=gm.wagner, kuessner=gm.kuessner,
            mode=mode, nonlinear_structure=True,  # type: ignore[arg-type]
        )
    assert truth.potential is not None
    return potential_rom(truth.potential, cf, structure=truth.structure, ref=truth.reference,
                         mode=mode)  # type: ignore[arg-type]


def _store(res: Any, cases: Sequence[Any], idx: Sequence[int], cf: list[CaseForcing],
           results: dict[int, tuple[np.ndarray, ...]]) -> None:
    for j, i in enumerate(idx):
        n = len(cf[j].t)
        results[i] = tuple(np.asarray(getattr(res, name)[0, j, :n]) for name in ("dCL", "dCM", "h", "theta"))
        if not np.all(np.isfinite(np.concatenate(results[i]))) or bool(np.asarray(res.diverged)[0, j]):
            raise InputError(f"the truth model diverges on case {cases[i].case_id}")


def _couple_svg_cases(truth: Truth, cases: Sequence[Any], forcings: list[tuple[CaseForcing, np.ndarray]],
                      results: dict[int, tuple[np.ndarray, ...]], mode: str) -> int:
    """Fixed point of an LPV truth scheduled by the wing's own motion (free wing): the SVG loads forcing Eq. 1
    must equal the LPV output for the heave and pitch they produce (``physics.svg_coupling.svg_fixed_point``,
    from the first flight's motion, until the loads change by at most ``COUPLING_TOLERANCE`` coefficient units
    between passes; the change shrinks ~10x per pass for the heave-coupled truth). Updates ``forcings`` and
    ``results`` of the SVG cases; returns the number of extra passes."""
    idx = [i for i, c in enumerate(cases) if isinstance(c, SvgCase)]

    def fly(cf: list[CaseForcing]) -> Any:
        res = _run(truth, cf, mode)
        _store(res, cases, idx, cf, results)
        return res

    def loads(j: int, h: np.ndarray, theta: np.ndarray) -> np.ndarray:
        i = idx[j]
        t = forcings[i][0].t
        return svg_loads(truth, t, forcings[i][1], cases[i].schedule.angle(t)[1], h, theta)

    try:
        point = svg_fixed_point(fly, [forcings[i][0] for i in idx], loads, motion=[results[i][2:4] for i in idx],
                                tol=COUPLING_TOLERANCE, max_passes=MAX_COUPLING_PASSES)
    except FixedPointError as exc:
        raise InputError(f"the SVG truth scheduled by {', '.join(truth.lpv_scheduling)} does not settle with the "
                         f"wing motion in {exc.passes} passes (last change {exc.change:.1e})", key="lpv") from None
    for i, f in zip(idx, point.forcings, strict=True):
        forcings[i] = (f, forcings[i][1])
    return point.passes


def simulate_cases(truth: Truth, cases: Sequence[GustCase | SvgCase | SteadyCase | TurbulenceCase], dt: float, *,
                   structure: str | None = None,
                   motions: dict[str, PrescribedMotion] | None = None) -> list[CaseSignals]:
    """Clean signals of every case (steady cases: all zero), in the order given.

    SINDYc truths: one batched :func:`coupled_rom` call (nonlinear Eq. 1) over all non-steady cases, so each
    case equals ``simulate_gust`` of the same model on the same grid; ``structure`` overrides the model's
    mode (``free``, ``prescribed``: the motion of ``motions[case_id]``, none = held fixed; ``clamped``).
    Potential truth: :func:`svgpipe.synth.potential.potential_rom` in the same three modes. An LPV truth
    scheduled by the heave or pitch of a free wing is iterated to its fixed point with the motion
    (``_couple_svg_cases``).
    """
    if structure is not None and structure not in STRUCTURES:
        raise InputError(f"structure {structure!r} is not one of {', '.join(STRUCTURES)}", key="structure")
    mode = structure or (truth.gust_model.mode if truth.gust_model is not None else "free")
    motions = motions or {}
    forcings = [_forcing(truth, c, dt, motions.get(c.case_id), prescribed=mode == "prescribed") for c in cases]
    active = [i for i, c in enumerate(cases) if not isinstance(c, SteadyCase)]
    results: dict[int, tuple[np.ndarray, ...]] = {}
    if active:
        cf = [forcings[i][0] for i in active]
        _store(_run(truth, cf, mode), cases, active, cf, results)
        if truth.svg.needs_motion and mode == "free":
            _couple_svg_cases(truth, cases, forcings, results, mode)
    out = []
    for i, (f, svg_deg) in enumerate(forcings):
        zeros = np.zeros_like(f.t)
        dCL, dCM, h, theta = results.get(i, (zeros, zeros, zeros, zeros))
        out.append(CaseSignals(f.t, dCL, dCM, h, theta, np.asarray(svg_deg, dtype=float), np.asarray(f.u_g)))
    return out

