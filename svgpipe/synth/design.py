"""The case design of a synthetic dataset: gust cases (paper Table 4), SVG schedules, a steady case.

Time ``t`` is the flow time in s of each case, starting at 0 where the coupled ROM starts from
zero initial condition (the converged steady state). Gust cases: the front of a 1-cos gust
(Eq. 4, amplitude ``sign * 7.62`` m/s, positive up) reaches the leading edge at ``gust_t0`` > 0,
so that a steady pre-gust window exists; the record lasts ``gust_t0 + 2 H / u_inf + tail``.
SVG cases: wing free in heave and pitch, no gust, the SVG angle (deg, 0 = retracted) follows a
:class:`SvgSchedule`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from svgpipe.physics.turbulence import Turbulence, fade_in

__all__ = [
    "PAPER_K",
    "PRESCRIBED_K",
    "PrescribedMotion",
    "default_prescribed_motion",
    "Design",
    "GustCase",
    "SteadyCase",
    "SvgCase",
    "SvgSchedule",
    "TurbulenceCase",
    "design_by_name",
    "paper_design",
    "reduced_design",
    "smoothstep",
]

PAPER_K: tuple[float, ...] = (0.05, 0.1, 0.2, 0.4, 0.6, 0.8, 1.0, 2.0)
"""Gust reduced frequencies k = pi b / H of the paper's design matrix (Table 4)."""

PAPER_GUST_AMPLITUDE = 7.62
"""A_g in m/s (EASA approach value, CS 25.345)."""


def smoothstep(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Quintic smoothstep ``S(x) = 10x^3 - 15x^4 + 6x^5`` on [0, 1] (clipped outside) and S', S''.

    C2-continuous: a "step" built from it has finite first and second derivatives.
    """
    x = np.clip(np.asarray(x, dtype=float), 0.0, 1.0)
    s = x**3 * (10.0 - 15.0 * x + 6.0 * x**2)
    ds = 30.0 * x**2 * (1.0 - x) ** 2
    dds = 60.0 * x * (1.0 - x) * (1.0 - 2.0 * x)
    return s, ds, dds


@dataclass(frozen=True)
class SvgSchedule:
    """SVG deployment angle theta_SVG(t) in deg: 0 until ``t_on``, up to ``peak_deg`` over ``rise`` s,
    held ``hold`` s, back to 0 over ``fall`` s. Each transition is a quintic smoothstep, so a short
    transition is a smoothed step (finite derivatives) and a long one a slow ramp.
    """

    name: str
    peak_deg: float
    t_on: float
    rise: float
    hold: float
    fall: float

    @property
    def t_end(self) -> float:
        """Time in s at which the SVG is retracted again."""
        return self.t_on + self.rise + self.hold + self.fall

    @property
    def kind(self) -> Literal["step", "ramp"]:
        """``"step"`` if the deployment takes less than 0.1 s, else ``"ramp"``."""
        return "step" if self.rise < 0.1 else "ramp"

    def angle(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """theta_SVG in deg and its time derivative in deg/s on ``t`` (s)."""
        t = np.asarray(t, dtype=float)
        up, dup, _ = smoothstep((t - self.t_on) / self.rise)
        t_down = self.t_on + self.rise + self.hold
        down, ddown, _ = smoothstep((t - t_down) / self.fall)
        angle = self.peak_deg * (up - down)
        rate = self.peak_deg * (dup / self.rise - ddown / self.fall)
        return angle, rate


PRESCRIBED_K: tuple[tuple[float, float], ...] = ((0.1, 0.27), (0.2, 0.55), (0.35, 0.13), (0.6, 0.4),
                                                 (0.8, 0.21), (0.45, 0.9))
"""(plunge, pitch) reduced frequencies k = omega b / u_inf of the prescribed motions, cycled over the cases;
distinct and not in integer ratio, so that plunge and pitch terms are not collinear."""


@dataclass(frozen=True)
class PrescribedMotion:
    """Sinusoidal plunge and pitch, faded in over ``ramp`` s by a quintic smoothstep S (C2)::

        h(t) = h_amp S(t / ramp) sin(omega_h t),   theta(t) = theta_amp S(t / ramp) sin(omega_theta t)

    h_amp in m (positive up), theta_amp in rad (nose-up), reduced frequencies k = omega b / u_inf.
    Starting from rest (zero motion, velocity and acceleration at t = 0) matches the ROM's zero initial
    condition.
    """

    h_amp: float
    k_h: float
    theta_amp: float
    k_theta: float
    ramp: float = 0.2

    def signals(self, t: np.ndarray, b: float, u_inf: float) -> dict[str, np.ndarray]:
        """``h, theta`` and their first and second time derivatives on ``t`` (m, rad, per s, per s^2)."""
        t = np.asarray(t, dtype=float)
        s, ds, dds = smoothstep(t / self.ramp)
        ds, dds = ds / self.ramp, dds / self.ramp**2
        out: dict[str, np.ndarray] = {}
        for name, amp, k in (("h", self.h_amp, self.k_h), ("theta", self.theta_amp, self.k_theta)):
            w = k * u_inf / b
            sn, cs = np.sin(w * t), np.cos(w * t)
            out[name] = amp * s * sn
            out[f"{name}_dot"] = amp * (ds * sn + s * w * cs)
            out[f"{name}_ddot"] = amp * (dds * sn + 2.0 * ds * w * cs - s * w * w * sn)
        return out


def default_prescribed_motion(index: int, b: float = 1.77) -> PrescribedMotion:
    """The prescribed motion of the ``index``-th moving case: plunge 5 % of the semichord ``b`` (m) and
    pitch 1 deg, reduced frequencies cycled from :data:`PRESCRIBED_K`."""
    k_h, k_theta = PRESCRIBED_K[index % len(PRESCRIBED_K)]
    return PrescribedMotion(h_amp=0.05 * b, k_h=k_h, theta_amp=math.radians(1.0), k_theta=k_theta)


@dataclass(frozen=True)
class GustCase:
    """A 1-cos gust case (Eq. 4): reduced frequency ``k`` = pi b / H, ``sign`` of u_g (+1 up, -1 down)."""

    case_id: str
    k: float
    sign: int
    amplitude: float
    gust_t0: float
    tail: float

    def H(self, b: float) -> float:
        """Gust half-length H = pi b / k in m for semichord ``b`` (m)."""
        return math.pi * b / self.k

    def duration(self, b: float, u_inf: float) -> float:
        """Record length in s: ``gust_t0 + 2 H / u_inf + tail``."""
        return self.gust_t0 + 2.0 * self.H(b) / u_inf + self.tail


@dataclass(frozen=True)
class SvgCase:
    """An SVG case: wing free in heave and pitch, no gust, SVG angle from ``schedule``."""

    case_id: str
    schedule: SvgSchedule
    tail: float

    def duration(self, b: float, u_inf: float) -> float:
        """Record length in s: the schedule's end plus ``tail``."""
        return self.schedule.t_end + self.tail


@dataclass(frozen=True)
class SteadyCase:
    """A short record of the converged steady state (constant C_L^0, C_M^0, no motion)."""

    case_id: str
    length: float

    def duration(self, b: float, u_inf: float) -> float:
        return self.length


@dataclass(frozen=True)
class TurbulenceCase:
    """A record of continuous vertical turbulence (:class:`svgpipe.physics.turbulence.Turbulence`): ``spectrum``
    (``von-karman`` or ``dryden``), RMS ``sigma`` (m/s), scale length ``scale_length`` L (m), ``length`` s, seeded
    by ``seed`` (an int or a sequence of ints, numpy ``default_rng``); faded in over ``ramp`` s with a half cosine
    (:func:`~svgpipe.physics.turbulence.fade_in`) so that the wing, at rest at t = 0, sees no step. The wing flies
    through it at u_inf (frozen turbulence); u_g in m/s positive up, at the leading edge."""

    case_id: str
    spectrum: str
    sigma: float
    scale_length: float
    length: float
    seed: int | tuple[int, ...]
    ramp: float = 1.0

    def duration(self, b: float, u_inf: float) -> float:
        return self.length

    def velocity(self, t: np.ndarray, u_inf: float) -> tuple[np.ndarray, np.ndarray]:
        """u_g (m/s) and u_g' (m/s^2, central differences: turbulence has no derivative beyond the sampling band)
        on the uniform grid ``t`` = 0, dt, ... (s)."""
        t = np.asarray(t, dtype=float)
        dt = float(t[1] - t[0])
        turb = Turbulence(self.spectrum, self.sigma, self.scale_length, u_inf)  # type: ignore[arg-type]
        u = turb.sample(len(t), dt, self.seed) * fade_in(t, self.ramp)  # type: ignore[arg-type]
        return u, np.gradient(u, dt)


@dataclass(frozen=True)
class Design:
    """All cases of a dataset, in the order they are written."""

    name: str
    gust: tuple[GustCase, ...]
    svg: tuple[SvgCase, ...]
    steady: tuple[SteadyCase, ...]

    @property
    def cases(self) -> tuple[GustCase | SvgCase | SteadyCase, ...]:
        return (*self.steady, *self.gust, *self.svg)


def _k_label(k: float) -> str:
    return f"{k:g}".replace(".", "p")


def _gust_cases(ks: tuple[float, ...], signs: tuple[int, ...], *, gust_t0: float, tail: float) -> tuple:
    out = []
    for k in ks:
        for sign in signs:
            cid = f"gust_k{_k_label(k)}_{'pos' if sign > 0 else 'neg'}"
            out.append(GustCase(cid, k, sign, PAPER_GUST_AMPLITUDE, gust_t0, tail))
    return tuple(out)


PAPER_SVG_SCHEDULES: tuple[SvgSchedule, ...] = (
    SvgSchedule("ramp90", 90.0, t_on=0.1, rise=0.6, hold=0.3, fall=0.6),
    SvgSchedule("step90", 90.0, t_on=0.1, rise=0.02, hold=0.8, fall=0.02),
    SvgSchedule("step45", 45.0, t_on=0.1, rise=0.02, hold=0.6, fall=0.3),
    SvgSchedule("ramp60", 60.0, t_on=0.1, rise=0.4, hold=0.4, fall=0.25),
)
"""Slow ramp and fast (smoothed) step to 90 deg and back, a 45 deg step with a slower retraction
("quick deployment, delicate retraction") and a 60 deg ramp; each case lasts ~1.5-2.5 s."""


def paper_design(*, gust_t0: float = 0.08, tail: float = 1.0) -> Design:
    """The full design: Table 4 (8 k values x +-u_g), the 4 SVG schedules, one steady case."""
    svg = tuple(SvgCase(f"svg_{s.name}", s, tail=0.6) for s in PAPER_SVG_SCHEDULES)
    return Design(
        "full",
        _gust_cases(PAPER_K, (1, -1), gust_t0=gust_t0, tail=tail),
        svg,
        (SteadyCase("steady", 0.5),),
    )


def reduced_design() -> Design:
    """A small design for tests and CI: 2 gust cases (k = 0.4 up, k = 2 down) with a 0.4 s tail,
    2 short SVG cases (a 90 deg step and a 45 deg ramp) and a short steady case."""
    svg = (
        SvgCase("svg_step90", SvgSchedule("step90", 90.0, t_on=0.05, rise=0.02, hold=0.25, fall=0.02), 0.2),
        SvgCase("svg_ramp45", SvgSchedule("ramp45", 45.0, t_on=0.05, rise=0.15, hold=0.1, fall=0.15), 0.2),
    )
    gust = (
        GustCase("gust_k0p4_pos", 0.4, 1, PAPER_GUST_AMPLITUDE, 0.05, 0.4),
        GustCase("gust_k2_neg", 2.0, -1, PAPER_GUST_AMPLITUDE, 0.05, 0.4),
    )
    return Design("reduced", gust, svg, (SteadyCase("steady", 0.1),))


EIGHT_CASE_KS: tuple[float, ...] = (0.1, 0.2, 0.4, 0.6, 0.8, 1.0, 1.5, 2.0)
"""The reduced frequencies of :func:`eight_case_design`."""


def eight_case_design(name: str = "eight-cases") -> Design:
    """8 gust cases k = 0.1 ... 2 (:data:`EIGHT_CASE_KS`) alternating in sign (k = 0.1 down, 0.2 up, ...), the
    front at 0.05 s and 0.3 s tails, no SVG case and a short steady case: the design of the parsimony study, the
    accuracy benches and the end-to-end tests that use them. ``name``: the design's name in truth.json."""
    gust = tuple(GustCase(f"gust_k{_k_label(k)}_{'pos' if i % 2 else 'neg'}", k, 1 if i % 2 else -1,
                          PAPER_GUST_AMPLITUDE, 0.05, 0.3) for i, k in enumerate(EIGHT_CASE_KS))
    return Design(name, gust, (), (SteadyCase("steady", 0.1),))


def design_by_name(name: str) -> Design:
    """``"full"`` -> :func:`paper_design`, ``"reduced"`` -> :func:`reduced_design`."""
    if name == "full":
        return paper_design()
    if name == "reduced":
        return reduced_design()
    raise ValueError(f"unknown design {name!r}; expected 'full' or 'reduced'")
