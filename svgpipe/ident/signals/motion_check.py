"""Does the data's motion follow the configured structure under the measured loads? (``structure.mode: free``)

With ``structure.mode: free`` the coupled ROM moves the wing by Eq. 1 (:func:`svgpipe.physics.structure.
structural_accelerations`) under the model's loads, and the grid scores every candidate by that coupled
simulation. That is only a model of the data when the data's wing moved that way: a wing whose motion was
prescribed (driven), a clamped wing, or structure settings that are not the data's make every coupled
simulation wrong, and the grid may then select an empty equation without any hint of the cause (issue 26).

The check: per case, Eq. 1 (linearized at theta = 0: the gravity and centrifugal terms are second order in
theta) is integrated under the measured load increments dC_L, dC_M from the measured initial state (h/b,
theta, h'/b, theta' at the first sample) with the ROM's first-order-hold steps
(:func:`svgpipe.physics.discretize.foh`), plus a constant load per coefficient fitted by least squares (the
deltas do not carry the steady loads C_L^0, C_M^0 under which the wing sits deflected); the simulated motion
is compared with the measured one. Integrating, not differentiating: white noise on the loads is filtered by
the structure as it was in the data, so noisy loads do not look like a wrong motion. The figure per degree of
freedom is the relative residual

    rho = ||q_meas - q_sim|| / ||q_meas - q_meas[0]||     (q = h or theta; 2-norms over the case's samples)

0 when the data obey Eq. 1 exactly; a free wing's synthetic data give well below 0.1, clean or with load noise
(tests/ident/signals/test_motion_check.py); a prescribed motion or a structure that is not the data's gives
order 1 or more, a wing that does not move at all infinity. A small motion under noisy loads can reach the limit
from the noise alone: the same simulation under white noise of the loads' estimated std (:func:`noise_std`) says
how large a residual the noise explains, and a case is flagged only when its residual is also well above that.
Two grades: a case beyond :data:`RHO_LIMIT` does not follow Eq. 1 at all (prescribed, clamped, another wing); one
between :data:`DEPART_LIMIT` and the limit, far beyond its noise (:data:`DEPART_FACTOR`), follows it only roughly:
structure settings a few per cent off the data's (an eigenvalue 2-5 % off gives rho 0.02-0.4, depending on how
much of the motion is the lightly damped pitch mode), or a solver whose motion integration departs from Eq. 1 (its
time step's phase and damping errors). Both are warnings: the coupled-ROM scores judge models on the configured
structure.
Apparent-mass loads need no special case: they are part of the measured loads, which Eq. 1 takes as they are.
Units: h (m), theta (rad), their rates m/s, rad/s; loads dimensionless.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from svgpipe.ident.signals.series import uniform_dt
from svgpipe.physics.discretize import foh
from svgpipe.physics.reference import Reference
from svgpipe.physics.structure import Structure, structural_accelerations, system_matrix

RHO_LIMIT = 0.5
"""A case whose relative residual in a degree of freedom exceeds this, and exceeds :data:`NOISE_FACTOR` times the one
the loads' noise gives, does not follow Eq. 1. Measured on ``svgpipe synth`` datasets (reduced design, warts,
the demo config): free wing, clean loads rho < 0.001; load noise 2e-3 rho <= 0.13 (residual 0.5-1.4x the noise's);
noise 5e-3 (2.5x the parsimony study's largest) rho <= 0.35 (0.6-1.8x); the demo's data rho <= 0.03 (0.6-1.9x);
the config's pitch eigenvalue 10 % off the data's: rho <= 0.33 (120-5,900x: not flagged, rho within the limit);
prescribed motion rho 0.8-1.6 (660-8,200x) and infinite in its motionless SVG cases."""

COLUMNS = ("h", "theta", "h_dot", "theta_dot", "dCL", "dCM")
"""The columns of ``derivatives.parquet`` the check reads (SI units: m, rad, m/s, rad/s; the rates only at the
first sample, the initial state)."""


NOISE_FACTOR = 3.0
"""A residual within this many times the one the loads' own noise gives (``excess_h``, ``excess_theta`` at most
this) is no misfit, whatever its relative size: a small motion under noisy loads (module doc)."""

DEPART_LIMIT = 0.05
"""A case that follows Eq. 1 (:data:`RHO_LIMIT`) but whose relative residual exceeds this in a degree of freedom,
by more than :data:`DEPART_FACTOR` times the noise's part, departs from the configured structure: settings a few
per cent off the data's wing (module doc). Measured: a correct structure gives rho < 0.001 on clean synthetic loads
and, on the demo's noisy data, rho <= 0.04 at 0.6-1.9x the noise's part; the pitch frequency 2 % off gives rho
0.02-0.24 (200-5,000x the noise estimate of clean loads), 5 % off 0.06-0.44 (tests/ident/signals/test_motion_check.py,
k = 0.1, 0.4, 2). On the demo's noisy data the configured pitch eigenvalue 2 / 5 / 10 % off the data's names 0 / 5 /
18 of its 20 cases (the noise hides the smallest error)."""

DEPART_FACTOR = 10.0
"""The residual's ratio to the noise's part above which a departure (:data:`DEPART_LIMIT`) is the structure's, not
the noise's: correct structures give at most 1.9 (the demo's data) and 1.8 (load noise 5e-3)."""


@dataclass(frozen=True)
class MotionFit:
    """One case's relative residuals of Eq. 1 (``rho_h``, ``rho_theta``) and their ratios to the residual the loads'
    estimated noise alone gives (``excess_h``, ``excess_theta``; inf for noise-free loads); dimensionless, see the
    module doc."""

    case_id: str
    rho_h: float
    rho_theta: float
    excess_h: float = float("inf")
    excess_theta: float = float("inf")

    @property
    def follows(self) -> bool:
        """Each degree of freedom within :data:`RHO_LIMIT` or within :data:`NOISE_FACTOR` times its noise part; True
        as well when not judged (NaN: non-finite samples)."""
        return not self._beyond(RHO_LIMIT, NOISE_FACTOR)

    @property
    def departs(self) -> bool:
        """Follows Eq. 1 (:attr:`follows`) only roughly: a degree of freedom beyond :data:`DEPART_LIMIT` and beyond
        :data:`DEPART_FACTOR` times its noise part (a structure a few per cent off the data's); False when not
        judged (NaN)."""
        return self.follows and self._beyond(DEPART_LIMIT, DEPART_FACTOR)

    def _beyond(self, rho_limit: float, factor: float) -> bool:
        """A degree of freedom whose relative residual exceeds ``rho_limit`` AND ``factor`` times its noise part
        (NaN compares False: not judged)."""
        return any(rho > rho_limit and excess > factor
                   for rho, excess in ((self.rho_h, self.excess_h), (self.rho_theta, self.excess_theta)))

    def to_dict(self) -> dict[str, float | str | None]:
        """JSON-safe: an infinite residual (a case without motion) as "inf", one not judged as None."""
        return {k: (float(v) if np.isfinite(v) else "inf" if np.isinf(v) else None)
                for k, v in (("rho_h", self.rho_h), ("rho_theta", self.rho_theta), ("excess_h", self.excess_h),
                             ("excess_theta", self.excess_theta))}


def _relative(measured: NDArray, residual_norm: NDArray) -> NDArray:
    """Residual norms relative to the measured motion's excursion from its first sample (inf for no motion)."""
    scale = np.linalg.norm(measured - measured[0], axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(scale > 0, residual_norm / np.where(scale > 0, scale, 1.0),
                        np.where(residual_norm > 0, np.inf, 0.0))


def noise_std(x: NDArray) -> float:
    """The std of white noise on a smooth signal sampled finely: from the second differences (variance 6 sigma^2
    for white noise, ~0 for the smooth part), robustly (median absolute deviation)."""
    d2 = np.diff(np.asarray(x, dtype=float), 2)
    if len(d2) == 0:
        return 0.0
    return float(1.4826 * np.median(np.abs(d2 - np.median(d2))) / np.sqrt(6.0))


N_INPUTS = 5
"""Input histories simulated per case: the measured loads (from the measured initial state), a unit constant dC_L
and dC_M (from rest: the fitted constant loads), unit-scaled white noise on dC_L and on dC_M (from rest)."""


def _simulate(A: NDArray, B: NDArray, t: NDArray, X0: NDArray, U: NDArray) -> NDArray:
    """States (n, 4, m) of ``x' = A x + B u`` for the m input histories ``U`` (n, 2, m) from the initial states
    ``X0`` (4, m) (first-order hold; a step of each distinct length discretized once). Our own loop rather than
    ``scipy.signal.lsim``: every case of a time step in one pass (one (4, 4) @ (4, m) product per sample; lsim
    takes one system and input at a time)."""
    n, _, m = U.shape
    X = np.zeros((n, 4, m))
    X[0] = X0
    steps: dict[float, tuple[NDArray, NDArray, NDArray]] = {}
    for k in range(n - 1):
        h = round(float(t[k + 1] - t[k]), 12)
        if h not in steps:
            steps[h] = foh(A, B, h)
        Phi, G0, G1 = steps[h]
        X[k + 1] = Phi @ X[k] + G0 @ U[k] + G1 @ U[k + 1]
    return X


def _system(struct: Structure, ref: Reference) -> tuple[NDArray, NDArray]:
    """``(A, B)`` of linearized Eq. 1 for the state [h/b, theta, h'/b, theta'] and the loads [dC_L, dC_M]."""
    B = np.zeros((4, 2))
    zero = np.zeros(2)
    for j, unit in enumerate(np.eye(2)):  # Eq. 1 is affine in the loads: its columns at unit load
        B[2:, j] = np.asarray(structural_accelerations(struct, ref, *zero, *zero, *unit, nonlinear=False), dtype=float)
    return system_matrix(struct), B


def _inputs(c: dict[str, NDArray], b: float) -> tuple[NDArray, NDArray]:
    """``(U (n, 2, N_INPUTS), x0 (4,))`` of one case (:data:`N_INPUTS`; the noise seeded per case)."""
    n = len(c["dCL"])
    U = np.zeros((n, 2, N_INPUTS))
    U[:, 0, 0], U[:, 1, 0] = c["dCL"], c["dCM"]
    U[:, 0, 1] = U[:, 1, 2] = 1.0
    white = np.random.default_rng(0).standard_normal((2, n))
    U[:, 0, 3], U[:, 1, 4] = white[0] * noise_std(c["dCL"]), white[1] * noise_std(c["dCM"])
    return U, np.array([c["h"][0] / b, c["theta"][0], c["h_dot"][0] / b, c["theta_dot"][0]])


def _fit(case_id: str, c: dict[str, NDArray], X: NDArray, b: float) -> MotionFit:
    """One case's figures from its simulated states X (n, 4, N_INPUTS)."""
    measured = np.column_stack([c["h"] / b, c["theta"]])
    free, units = X[:, :2, 0], X[:, :2, 1:3]
    # the constant loads (dC_L, dC_M) that best explain what the free response leaves: rows (sample, dof)
    offset, *_ = np.linalg.lstsq(units.reshape(-1, 2), (measured - free).reshape(-1), rcond=None)
    residual = np.linalg.norm(measured - free - units @ offset, axis=0)
    rho = _relative(measured, residual)
    noise = np.linalg.norm(X[:, :2, 3:], axis=(0, 2))
    with np.errstate(divide="ignore", invalid="ignore"):
        excess = np.where(noise > 0, residual / np.where(noise > 0, noise, 1.0), np.inf)
    return MotionFit(case_id, float(rho[0]), float(rho[1]), float(excess[0]), float(excess[1]))


def motion_fits(cases: Iterable[tuple[str, NDArray, dict[str, NDArray]]], struct: Structure, ref: Reference
                ) -> list[MotionFit]:
    """The relative residuals of every ``(case_id, t, columns)`` (``t`` its times in s, increasing; ``columns``:
    :data:`COLUMNS` as arrays on them), in the given order. Cases of one uniform time step are simulated together
    (zero-padded to the longest: the padding comes after each case's samples, which it cannot reach); each case's
    figures are those of :func:`motion_fit`. A case with non-finite samples is not judged (NaN)."""
    b = ref.b
    A, B = _system(struct, ref)
    out: dict[int, MotionFit] = {}
    groups: dict[float | None, list[tuple[int, str, NDArray, dict[str, NDArray]]]] = {}
    for i, (cid, t, cols) in enumerate(cases):
        c = {k: np.asarray(cols[k], dtype=float) for k in COLUMNS}
        t = np.asarray(t, dtype=float)
        if not all(np.all(np.isfinite(v)) for v in c.values()):
            out[i] = MotionFit(cid, float("nan"), float("nan"))  # (the stages before say why)
            continue
        dt = uniform_dt(t)
        step = None if dt is None else round(dt, 12)
        groups.setdefault(step, []).append((i, cid, t, c))
    for step, members in groups.items():
        batches = [[m] for m in members] if step is None else [members]  # non-uniform steps: one case at a time
        for batch in batches:
            n = max(len(t) for _, _, t, _ in batch)
            U = np.zeros((n, 2, N_INPUTS * len(batch)))
            X0 = np.zeros((4, N_INPUTS * len(batch)))
            for j, (_, _, t, c) in enumerate(batch):
                Uj, x0 = _inputs(c, b)
                U[: len(t), :, N_INPUTS * j : N_INPUTS * (j + 1)] = Uj
                X0[:, N_INPUTS * j] = x0
            grid = batch[0][2] if step is None else step * np.arange(n)
            X = _simulate(A, B, grid, X0, U)
            for j, (i, cid, t, c) in enumerate(batch):
                out[i] = _fit(cid, c, X[: len(t), :, N_INPUTS * j : N_INPUTS * (j + 1)], b)
    return [out[i] for i in sorted(out)]


def motion_fit(case_id: str, t: NDArray, columns: dict[str, NDArray], struct: Structure, ref: Reference
               ) -> MotionFit:
    """The relative residuals of one case (:func:`motion_fits` of it alone)."""
    return motion_fits([(case_id, t, columns)], struct, ref)[0]


def _worst(fits: list[MotionFit]) -> tuple[list[MotionFit], str]:
    """The fits worst first and the first three as text (case (h rho, theta rho), ...)."""
    ranked = sorted(fits, key=lambda f: -max(f.rho_h, f.rho_theta))
    shown = ", ".join(f"{f.case_id} (h {f.rho_h:.2g}, theta {f.rho_theta:.2g})" for f in ranked[:3])
    return ranked, shown + (f", ... ({len(ranked) - 3} more)" if len(ranked) > 3 else "")


def departure_warning(fits: list[MotionFit]) -> str | None:
    """One warning naming the cases whose motion follows Eq. 1 only roughly (:attr:`MotionFit.departs`), or None."""
    rough, shown = _worst([f for f in fits if f.departs])
    if not rough:
        return None
    return (f"the motion of {len(rough)} of {len(fits)} cases departs from the structure's Eq. 1 under the measured "
            f"loads by more than {DEPART_LIMIT:g} (relative residual, over {DEPART_FACTOR:g}x what the loads' noise "
            f"explains: {shown}): the structure section (eigenvalues, x_theta, r2, mass) may be a few per cent off "
            "the data's wing, or the solver's motion integration (its time step) departs from Eq. 1. The coupled-ROM "
            "scores of the grid judge the models on the configured structure")


def motion_warning(fits: list[MotionFit]) -> str | None:
    """One warning naming the cases whose motion does not follow Eq. 1 (worst first), or None."""
    bad, shown = _worst([f for f in fits if not f.follows])
    if not bad:
        return None
    still = "no motion at all (a clamped wing?)" if all(
        np.isinf(f.rho_h) and np.isinf(f.rho_theta) for f in bad) else "another motion"
    return (f"structure.mode is free, but the motion of {len(bad)} of {len(fits)} cases does not follow the "
            f"structure's Eq. 1 under the measured loads (relative residual of the motion simulated by Eq. 1 above "
            f"{RHO_LIMIT:g}: {shown}); the data show {still}. The coupled-ROM scores of the grid then judge "
            "the models on a motion the data did not have: set structure.mode to prescribed (motion driven) or "
            "clamped (no motion), or the structure section to the data's wing")
