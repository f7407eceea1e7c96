"""The ground truth a synthetic dataset is generated from, and its clean (noise-free) simulation.

A :class:`Truth` is either a SINDYc gust model (paper Eq. 14 or 16, or a user's model file in
``svgpipe.sindyc/1``) run through the coupled ROM, or the potential-flow model of
:mod:`svgpipe.synth.potential`; plus a 2-state LPV model of the SVG-induced loads (Eq. 18). For an
SVG case the LPV output y = [dC_L, dC_M] is driven by u = p = Kuessner-filtered theta_SVG (rad);
it does not depend on the wing state, so it is added to the gust model's loads and forces Eq. 1
(``CaseForcing.extra_loads``): total dC_L = response to the wing's own motion + LPV output.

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
from svgpipe.models.gust_file import GustModelFile, gust_model_from_dict
from svgpipe.physics.gust import OneMinusCosGust, gust_H_from_k
from svgpipe.physics.indicial import KUESSNER_SEARS_SPARKS, indicial_from_lists, kuessner_filter
from svgpipe.physics.lpv import LpvModel, lpv_from_dict, simulate_lpv
from svgpipe.physics.reference import Reference
from svgpipe.physics.rom import coupled_rom
from svgpipe.physics.rom_types import CaseForcing
from svgpipe.physics.structure import PAPER_STRUCTURE, Structure
from svgpipe.synth.design import GustCase, PrescribedMotion, SteadyCase, SvgCase
from svgpipe.synth.paper_models import paper_eq14_model, paper_eq16_model
from svgpipe.synth.potential import PotentialFlowModel, potential_rom
from svgpipe.synth.svg_truth import paper_like_svg_truth

__all__ = ["PRESETS", "STRUCTURES", "CaseSignals", "Truth", "resolve_truth", "simulate_cases", "svg_loads", "time_grid"]

PRESETS: tuple[str, ...] = ("paper-eq14", "paper-eq16", "potential")

SVG_SCHEDULING_FILTER = KUESSNER_SEARS_SPARKS
"""The Kuessner function of the LPV scheduling p = u = theta_SVG (rad) * h_Kuessner."""


@dataclass(frozen=True)
class Truth:
    """What generates the loads: exactly one of ``gust_model`` (SINDYc) or ``potential``."""

    preset: str
    gust_model: GustModelFile | None
    potential: PotentialFlowModel | None
    lpv: LpvModel
    reference: Reference
    structure: Structure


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


def _lpv_part(raw: dict[str, Any], path: Path) -> LpvModel:
    try:
        return lpv_from_dict(raw)
    except InputError:
        raise
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"bad LPV truth: {exc}", file=path, key="lpv") from exc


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
    lpv = paper_like_svg_truth() if lpv_raw is None else _lpv_part(lpv_raw, path)
    wrapper = "gust_model" in raw or "potential" in raw
    if wrapper and raw.get("gust_model") is None:
        if raw.get("potential") is None:
            raise InputError("needs a gust model or a potential-flow model", file=path, key="gust_model")
        return Truth(str(path), None, _potential_part(raw["potential"], path), lpv, Reference(), PAPER_STRUCTURE)
    gust_raw = raw["gust_model"] if wrapper else {k: v for k, v in raw.items() if k != "lpv"}
    model = gust_model_from_dict(gust_raw, file=path)  # validates, naming file and key path
    if model.mode not in ("free", "clamped"):
        raise InputError(f"a synthetic truth needs mode 'free' or 'clamped', not {model.mode!r}", file=path,
                         key="mode")
    return Truth(str(path), model, None, lpv, model.reference, model.structure)


def resolve_truth(preset_or_path: str | Path) -> Truth:
    """A :class:`Truth` from a preset name (:data:`PRESETS`) or the path of a truth JSON file."""
    name = str(preset_or_path)
    if name in ("paper-eq14", "paper-eq16"):
        model = paper_eq14_model() if name == "paper-eq14" else paper_eq16_model()
        return Truth(name, model, None, paper_like_svg_truth(), model.reference, model.structure)
    if name == "potential":
        return Truth(name, None, PotentialFlowModel(), paper_like_svg_truth(), Reference(), PAPER_STRUCTURE)
    return _load_user_truth(Path(preset_or_path))


def time_grid(duration: float, dt: float) -> np.ndarray:
    """Uniform grid ``0, dt, ..., (n-1) dt`` with n = floor(duration / dt) + 1 (s), the rule of
    :func:`svgpipe.models.simulate.simulate_gust`, so that its default grid is the same."""
    n = int(np.floor(duration / dt + 1e-9)) + 1
    return np.arange(n) * dt


def svg_loads(truth: Truth, t: np.ndarray, theta_svg_deg: np.ndarray, theta_svg_rate: np.ndarray) -> np.ndarray:
    """LPV output y (n_t, 2) = [dC_L, dC_M] for the SVG angle (deg, deg/s) on ``t``."""
    rad = np.deg2rad(theta_svg_deg)
    p, _ = kuessner_filter(t, rad, truth.reference, y_dot=np.deg2rad(theta_svg_rate), fn=SVG_SCHEDULING_FILTER)
    y, _ = simulate_lpv(truth.lpv, t, p, p)
    return np.asarray(y, dtype=float)


def _forcing(truth: Truth, case: GustCase | SvgCase | SteadyCase, dt: float,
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
        gust = OneMinusCosGust(case.sign * case.amplitude, float(gust_H_from_k(case.k, ref)), case.gust_t0, ref.u_inf)
        u_g, u_g_dot = gust.velocity(t)
        return CaseForcing(t=t, u_g=u_g, u_g_dot=u_g_dot, motion=moving, gust=gust), svg_deg
    if isinstance(case, SvgCase):
        svg_deg, svg_rate = case.schedule.angle(t)
        extra = svg_loads(truth, t, svg_deg, svg_rate)
    return CaseForcing(t=t, u_g=zeros, u_g_dot=zeros, extra_loads=extra, motion=moving), svg_deg


STRUCTURES = ("free", "prescribed", "clamped")
"""How a synthetic wing moves: free (Eq. 1), prescribed (given motion), clamped (fixed)."""


def simulate_cases(truth: Truth, cases: Sequence[GustCase | SvgCase | SteadyCase], dt: float, *,
                   structure: str | None = None,
                   motions: dict[str, PrescribedMotion] | None = None) -> list[CaseSignals]:
    """Clean signals of every case (steady cases: all zero), in the order given.

    SINDYc truths: one batched :func:`coupled_rom` call (nonlinear Eq. 1) over all non-steady cases, so each
    case equals ``simulate_gust`` of the same model on the same grid; ``structure`` overrides the model's
    mode (``free``, ``prescribed``: the motion of ``motions[case_id]``, none = held fixed; ``clamped``).
    Potential truth: :func:`svgpipe.synth.potential.potential_rom` in the same three modes.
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
        if truth.gust_model is not None:
            gm = truth.gust_model
            res = coupled_rom(
                gm.model.terms, np.asarray(gm.model.coefficients, dtype=float)[None], cf,
                structure=gm.structure, ref=gm.reference, wagner=gm.wagner, kuessner=gm.kuessner,
                mode=mode, nonlinear_structure=True,  # type: ignore[arg-type]
            )
        else:
            assert truth.potential is not None
            res = potential_rom(truth.potential, cf, structure=truth.structure, ref=truth.reference,
                                mode=mode)  # type: ignore[arg-type]
        for j, i in enumerate(active):
            n = len(cf[j].t)
            results[i] = tuple(np.asarray(getattr(res, name)[0, j, :n]) for name in ("dCL", "dCM", "h", "theta"))
            if not np.all(np.isfinite(np.concatenate(results[i]))) or bool(np.asarray(res.diverged)[0, j]):
                raise InputError(f"the truth model diverges on case {cases[i].case_id}")
    out = []
    for i, (f, svg_deg) in enumerate(forcings):
        zeros = np.zeros_like(f.t)
        dCL, dCM, h, theta = results.get(i, (zeros, zeros, zeros, zeros))
        out.append(CaseSignals(f.t, dCL, dCM, h, theta, np.asarray(svg_deg, dtype=float), np.asarray(f.u_g)))
    return out

