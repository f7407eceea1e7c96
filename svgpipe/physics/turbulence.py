"""Continuous vertical turbulence: the von Karman and Dryden spectra of the vertical gust velocity w_g and seeded
samples of it on a uniform time grid (frozen turbulence, Taylor's hypothesis: the wing at airspeed V flies
through a spatial field, so a spatial frequency Omega [rad/m] is the temporal frequency omega = Omega V [rad/s]).

Spectra (one-sided, per rad/s, so that ``int_0^inf Phi(omega) d omega = sigma^2``), x = L omega / V:

- Dryden (MIL-F-8785C, MIL-STD-1797A)::

      Phi_w(omega) = sigma^2 L / (pi V) (1 + 3 x^2) / (1 + x^2)^2

- von Karman (CS-25.341(b), MIL-F-8785C, MIL-STD-1797A), a = 1.339::

      Phi_w(omega) = sigma^2 L / (pi V) (1 + 8/3 (a x)^2) / (1 + (a x)^2)^(11/6)

Intensity and scale length (:func:`turbulence_parameters`): MIL-F-8785C's low-altitude model (h < 1000 ft):
L_w = h and sigma_w = 0.1 W_20, W_20 the wind speed 20 ft above ground: 15 kt (light), 30 kt (moderate), 45 kt
(severe). CS-25.341(b) uses the von Karman form with L = 2500 ft (762 m) and a design intensity U_sigma (27.43
m/s at sea level, times the flight-profile factor F_g): a limit-load intensity for the frequency-domain analysis
(limit load = U_sigma times the RMS load per unit RMS gust), not the RMS of a time record; pass it as ``sigma``
with ``scale_length=762`` to simulate that spectrum.

Generation (:func:`sample`):

- Dryden: its spectrum is rational, the exact shaping filter
  H(s) = sigma sqrt(L/V) (1 + sqrt(3) (L/V) s) / (1 + (L/V) s)^2 driven by unit white noise is sampled exactly
  (the filter's state advanced by its exact transition and the exact covariance of the noise over a step, Van
  Loan's method), starting in its stationary distribution: the samples are those of the continuous process,
  the variance is sigma^2 from the first sample.
- von Karman: its spectrum is irrational (the 11/6 power); rational shaping filters (e.g. Campbell's third-order
  fit used by MATLAB's von Karman block) are within a few per cent in the energy-carrying range but not in the
  -5/3 tail, where the SVG and the wing's modes act (tens of rad/s). We use FFT synthesis (Shinozuka's spectral
  representation) instead: independent Gaussian Fourier coefficients of variance Phi(omega_k) d omega on a
  record much longer than the one asked for (>= 2x and >= 200 L/V, so that the missing energy below the lowest
  frequency is negligible and the record's periodicity is not seen), cut to length: the spectrum is exact at
  every resolved frequency (up to Nyquist) and the samples are Gaussian and stationary.

Both are deterministic per ``seed`` (numpy's ``default_rng``). u_g in m/s positive up.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

Spectrum = Literal["von-karman", "dryden"]
SPECTRA: tuple[str, ...] = ("von-karman", "dryden")
VON_KARMAN_A = 1.339
"""the von Karman constant a (L a = the length scale that makes the spectrum integrate to sigma^2)"""
KNOT = 0.514444
"""m/s per knot"""
FOOT = 0.3048
"""m per foot"""
W20_KT: dict[str, float] = {"light": 15.0, "moderate": 30.0, "severe": 45.0}
"""MIL-F-8785C: wind speed 20 ft above ground (kt) per turbulence severity"""
CS25_SCALE_LENGTH = 2500 * FOOT
"""CS-25.341(b): the von Karman scale length, 762 m"""
CS25_U_SIGMA_REF_SEA_LEVEL = 27.43
"""CS-25.341(b): reference design intensity U_sigma,ref at sea level, m/s TAS (times F_g)"""


@dataclass(frozen=True)
class Turbulence:
    """Vertical turbulence: spectrum, RMS ``sigma`` (m/s), scale length ``scale_length`` L (m), airspeed (m/s)."""

    spectrum: Spectrum
    sigma: float
    scale_length: float
    airspeed: float

    def __post_init__(self) -> None:
        if self.spectrum not in SPECTRA:
            raise ValueError(f"unknown turbulence spectrum {self.spectrum!r} (known: {', '.join(SPECTRA)})")
        for name in ("sigma", "scale_length", "airspeed"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"turbulence {name} must be > 0, got {v!r}")

    @property
    def time_scale(self) -> float:
        """L / V (s)."""
        return self.scale_length / self.airspeed

    def psd(self, omega: ArrayLike) -> NDArray[np.float64]:
        """One-sided PSD of w_g, (m/s)^2 per rad/s, at temporal angular frequencies omega >= 0 (rad/s)."""
        x = self.time_scale * np.abs(np.asarray(omega, dtype=float))
        scale = self.sigma**2 * self.time_scale / math.pi
        if self.spectrum == "dryden":
            return scale * (1 + 3 * x**2) / (1 + x**2) ** 2
        ax2 = (VON_KARMAN_A * x) ** 2
        return scale * (1 + 8.0 / 3.0 * ax2) / (1 + ax2) ** (11.0 / 6.0)

    def sample(self, n: int, dt: float, seed: int | Sequence[int]) -> NDArray[np.float64]:
        """n samples of w_g (m/s) at 0, dt, ... (module docstring: how), deterministic per ``seed`` (an int or a
        sequence of ints, as numpy's ``default_rng`` takes them)."""
        if n < 1 or not (dt > 0):
            raise ValueError(f"need n >= 1 samples and dt > 0, got n={n}, dt={dt}")
        rng = np.random.default_rng(seed)
        if self.spectrum == "dryden":
            return _dryden_sample(self, n, dt, rng)
        return _fft_sample(self, n, dt, rng)


def dryden_filter(turb: Turbulence) -> tuple[NDArray, NDArray, NDArray]:
    """(A, B, C) of the Dryden shaping filter: w_g = C x, x' = A x + B w with w unit white noise
    (E w(t) w(s) = delta(t - s)); its output's one-sided PSD is :meth:`Turbulence.psd`."""
    T = turb.time_scale
    A = np.array([[0.0, 1.0], [-1.0 / T**2, -2.0 / T]])
    B = np.array([[0.0], [1.0 / T**2]])
    C = turb.sigma * math.sqrt(T) * np.array([[1.0, math.sqrt(3.0) * T]])
    return A, B, C


def _dryden_sample(turb: Turbulence, n: int, dt: float, rng: np.random.Generator) -> NDArray[np.float64]:
    from scipy.linalg import cholesky, expm, solve_continuous_lyapunov
    from scipy.signal import lfilter, ss2tf

    A, B, C = dryden_filter(turb)
    k = A.shape[0]
    van_loan = expm(np.block([[-A, B @ B.T], [np.zeros((k, k)), A.T]]) * dt)
    Ad = van_loan[k:, k:].T
    Qd = Ad @ van_loan[:k, k:]  # the covariance of the noise a step adds
    P = solve_continuous_lyapunov(A, -B @ B.T)  # the stationary covariance
    # x_0 drawn from the stationary distribution, then x_(i+1) = Ad x_i + e_i; w_g = C x. As a filter: the state's
    # "input" is [x_0, e_0, e_1, ...] from rest, so w_g is a sum of lfilter outputs (one per state component).
    e = np.empty((n + 1, k))
    e[0] = cholesky(0.5 * (P + P.T), lower=True) @ rng.standard_normal(k)
    e[1:] = rng.standard_normal((n, k)) @ cholesky(0.5 * (Qd + Qd.T), lower=True).T
    out = np.zeros(n + 1)
    for j in range(k):
        num, den = ss2tf(Ad, np.eye(k), C, np.zeros((1, k)), input=j)
        out += lfilter(num[0], den, e[:, j])
    return out[1:]


def _fft_sample(turb: Turbulence, n: int, dt: float, rng: np.random.Generator) -> NDArray[np.float64]:
    m = max(2 * n, int(math.ceil(200 * turb.time_scale / dt)), 64)
    m += m % 2
    d_omega = 2 * math.pi / (m * dt)
    k = np.arange(m // 2 + 1)
    amp = np.sqrt(turb.psd(k * d_omega) * d_omega)
    amp[0] = amp[-1] = 0.0  # no mean, no Nyquist term
    coef = 0.5 * m * amp * (rng.standard_normal(len(k)) - 1j * rng.standard_normal(len(k)))
    return np.fft.irfft(coef, m)[:n]


def fade_in(t: ArrayLike, ramp: float) -> NDArray[np.float64]:
    """0 -> 1 with a half cosine over the first ``ramp`` s of ``t`` (s), 1 after (all ones for ``ramp <= 0``):
    multiplies a stationary sample so that a system at rest at t = 0 sees no step."""
    t = np.asarray(t, dtype=float)
    if ramp <= 0:
        return np.ones_like(t)
    x = np.clip(t / ramp, 0.0, 1.0)
    return 0.5 * (1 - np.cos(np.pi * x))


def turbulence_parameters(intensity: str | float, altitude: float = 500 * FOOT,
                          scale_length: float | None = None) -> tuple[float, float]:
    """(sigma_w [m/s], L_w [m]): MIL-F-8785C's low-altitude model (module docstring) at ``altitude`` m above
    ground (< 1000 ft): sigma_w = 0.1 W_20 for ``light``/``moderate``/``severe`` (or ``intensity`` as sigma_w in
    m/s), L_w = altitude unless ``scale_length`` (m) is given."""
    if isinstance(intensity, str):
        if intensity not in W20_KT:
            raise ValueError(f"unknown turbulence intensity {intensity!r} (known: {', '.join(W20_KT)} or m/s)")
        sigma = 0.1 * W20_KT[intensity] * KNOT
    else:
        sigma = float(intensity)
    if scale_length is None:
        if not (0 < altitude < 1000 * FOOT):
            raise ValueError(f"the low-altitude scale length needs 0 < altitude < 304.8 m, got {altitude!r}; "
                             "give scale_length")
        scale_length = float(altitude)
    return sigma, float(scale_length)
