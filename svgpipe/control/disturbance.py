"""Continuous turbulence as the disturbance of a closed-loop run: the same interface as a 1-cos
:class:`~svgpipe.control.closed_loop.GustSpec` (``label``, ``sign``, ``t_end``, ``tail``, ``exact``, ``signal``).

The vertical gust at the leading edge is a seeded sample of :class:`svgpipe.physics.turbulence.Turbulence`
(frozen turbulence flown through at u_inf), faded in over ``ramp`` s with a half cosine so that the plant, at rest
at t = 0, does not see a step; the turbulence metrics skip the first ``warmup`` s (ramp plus the transient).
The record is generated once per time step on ``duration + PAD`` s, so that every controller of a campaign sees
the same gust whatever length of preview it asks for. u_g' is the central difference of the samples (turbulence
has no derivative beyond the sampling band: the von Karman and Dryden spectra fall as omega^(-5/3), omega^(-2)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from svgpipe.physics.reference import Reference
from svgpipe.physics.turbulence import Spectrum, Turbulence, fade_in

PAD = 10.0
"""10 s of record past ``duration``, for the preview (30 m at 70 m/s: 0.43 s)"""


@dataclass(frozen=True)
class TurbulenceSpec:
    """Vertical turbulence (``spectrum``, RMS ``sigma`` m/s, ``scale_length`` m) for ``duration`` s, seed ``seed``;
    ``name`` labels its intensity in tables (e.g. ``moderate``). Defaults: 60 s, seed 0, faded in over 1 s, the
    first 2 s not scored; ``sign`` +1, ``tail`` 0 and ``k`` NaN as a :class:`~svgpipe.control.closed_loop.GustSpec`
    without a reduced frequency. Requires duration > warmup >= ramp >= 0."""

    spectrum: Spectrum
    sigma: float
    scale_length: float
    duration: float = 60.0
    seed: int = 0
    ramp: float = 1.0
    warmup: float = 2.0
    name: str = ""
    sign: int = 1
    tail: float = 0.0
    k: float = math.nan

    def __post_init__(self) -> None:
        if not (self.duration > self.warmup >= self.ramp >= 0):
            raise ValueError(f"turbulence needs duration > warmup >= ramp >= 0, got {self.duration}, "
                             f"{self.warmup}, {self.ramp}")

    @property
    def amplitude(self) -> float:
        return self.sigma

    @property
    def label(self) -> str:
        return f"{self.name or self.spectrum}-{self.sigma:.3g}-s{self.seed}"

    def t_end(self, ref: Reference) -> float:
        """The run's duration (s)."""
        return self.duration

    def exact(self, ref: Reference) -> None:
        """No analytic form: the plant takes the samples (linear in between)."""
        return None

    def model(self, ref: Reference) -> Turbulence:
        return Turbulence(self.spectrum, self.sigma, self.scale_length, ref.u_inf)

    def signal(self, t: NDArray, ref: Reference) -> tuple[NDArray, NDArray]:
        """(u_g, u_g') in m/s, m/s^2 at the leading edge on the uniform grid t = 0, dt, ... (s)."""
        t = np.asarray(t, dtype=float)
        dt = float(t[1] - t[0]) if len(t) > 1 else 1e-3
        u = _record(self.model(ref), self.seed, round(dt, 15), self.duration + PAD)
        n = len(t)
        if n > len(u):
            raise ValueError(f"turbulence asked for {n * dt:.3g} s, generated {len(u) * dt:.3g} s")
        u = u[:n] * ramp_window(t, self.ramp)
        return u, np.gradient(u, dt) if n > 1 else np.zeros(1)


def ramp_window(t: NDArray, ramp: float) -> NDArray:
    """0 -> 1 with a half cosine over the first ``ramp`` s, 1 after (:func:`svgpipe.physics.turbulence.fade_in`)."""
    return fade_in(t, ramp)


@lru_cache(maxsize=16)
def _record(model: Turbulence, seed: int, dt: float, length: float) -> NDArray:
    out = model.sample(int(math.ceil(length / dt)) + 1, dt, seed)
    out.flags.writeable = False
    return out
