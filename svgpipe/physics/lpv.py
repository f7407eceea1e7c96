"""Linear parameter-varying (LPV) model of the SVG-induced residual loads (paper Eq. 18).

    x' = (A0 + p A1) x + (B0 + p B1) u
    y  = (C0 + p C1) x + (D0 + p D1) u

Time t is physical, in s (x' = dx/dt). The scheduling parameter p and the input u are both the
Kuessner-filtered SVG rotation angle theta_SVG * h_Kuessner, in rad (p = u in the paper; the code
keeps them separate so that p may be any scalar signal and u may have several columns).
The outputs are y = [dC_L, dC_M]: residual lift and moment coefficients (dimensionless; C_M about the
moment point of the run's reference, positive nose-up), i.e. total loads minus those the gust model
predicts for the measured wing motion. The hidden states x are dimensionless and have no fixed meaning.

This module imports nothing of svgpipe (house rule for ``physics``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

MATRIX_KEYS: tuple[str, ...] = ("A0", "A1", "B0", "B1", "C0", "C1", "D0", "D1")



@dataclass(frozen=True)
class LpvModel:
    """Eq.-18 matrices. Shapes: A0, A1 (n_x, n_x); B0, B1 (n_x, n_u); C0, C1 (n_y, n_x); D0, D1 (n_y, n_u).

    Units: A in 1/s, B in 1/(s rad) per unit u (u in rad), C dimensionless, D in 1/rad; the "1" matrices carry
    one extra 1/rad (they multiply p in rad).
    """

    A0: np.ndarray
    A1: np.ndarray
    B0: np.ndarray
    B1: np.ndarray
    C0: np.ndarray
    C1: np.ndarray
    D0: np.ndarray
    D1: np.ndarray

    def __post_init__(self) -> None:
        for key in MATRIX_KEYS:
            arr = np.array(getattr(self, key), dtype=float, ndmin=2)
            arr.setflags(write=False)
            object.__setattr__(self, key, arr)
        n_x, n_u, n_y = self.n_x, self.n_u, self.n_y
        expected = {
            "A0": (n_x, n_x), "A1": (n_x, n_x), "B0": (n_x, n_u), "B1": (n_x, n_u),
            "C0": (n_y, n_x), "C1": (n_y, n_x), "D0": (n_y, n_u), "D1": (n_y, n_u),
        }
        for key, shape in expected.items():
            if getattr(self, key).shape != shape:
                raise ValueError(f"LpvModel.{key} has shape {getattr(self, key).shape}, expected {shape}")

    @property
    def n_x(self) -> int:
        return self.A0.shape[0]

    @property
    def n_u(self) -> int:
        return self.B0.shape[1]

    @property
    def n_y(self) -> int:
        return self.C0.shape[0]

    @classmethod
    def from_lti(cls, A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray) -> LpvModel:
        """An LPV model with zero scheduling matrices (A1 = B1 = C1 = D1 = 0), i.e. the LTI system (A, B, C, D)."""
        A, B, C, D = (np.array(m, dtype=float, ndmin=2) for m in (A, B, C, D))
        return cls(A, np.zeros_like(A), B, np.zeros_like(B), C, np.zeros_like(C), D, np.zeros_like(D))


# --------------------------------------------------------------------------------------------------
# simulation
# --------------------------------------------------------------------------------------------------

_SQRT3_6 = np.sqrt(3.0) / 6.0


def batched_expm(M: np.ndarray, tol: float = 1e-16) -> np.ndarray:
    """exp of a stack of small square matrices (..., n, n): Taylor series with scaling and squaring.

    The stack is scaled by 2^-s so that its largest 1-norm r is <= 1/4, and the Taylor degree m is the
    smallest with r^(m+1)/(m+1)! <= tol (m = 6 for the r ~ 0.04 of a 1 ms step at 40/s, at most 11), so the
    truncation error is below tol relative. Own code because ``scipy.linalg.expm`` on a stack of 2000 3x3
    matrices is ~20x slower (bench/bench_lpv.py records it); it runs for every step of every simulation
    inside least_squares.
    """
    n = M.shape[-1]
    eye = np.eye(n)
    norm = float(np.abs(M).sum(axis=-2).max()) if M.size else 0.0
    squarings = int(np.ceil(np.log2(norm / 0.25))) if norm > 0.25 else 0
    r = norm / 2.0**squarings
    order, term = 1, r
    while order < 11 and term * r / (order + 1) > tol:
        order += 1
        term *= r / order
    X = M / 2.0**squarings if squarings else M
    E = eye + X / order
    for k in range(order - 1, 0, -1):
        E = eye + (X @ E) / k
    for _ in range(squarings):
        E = E @ E
    return E


def affine_recurrence(Phi: np.ndarray, g: np.ndarray, x0: np.ndarray) -> np.ndarray:
    """States of x[k+1] = Phi[k] x[k] + g[k], k = 0..K-1, from x[0] = x0: array (K + 1, n).

    A Hillis-Steele parallel prefix scan over the affine maps (log2 K batched matmuls) instead of a Python loop
    over K steps: ~1 ms against ~7 ms for K = 2000, n = 2 (own code: numpy/scipy have no linear-recurrence scan
    for matrix coefficients; ``scipy.signal.lfilter`` handles only constant coefficients).
    """
    P = np.array(Phi, dtype=float)
    G = np.array(g, dtype=float)
    K = len(P)
    offset = 1
    while offset < K:
        G_new = G.copy()
        G_new[offset:] = np.einsum("kij,kj->ki", P[offset:], G[:-offset]) + G[offset:]
        P_new = P.copy()
        P_new[offset:] = P[offset:] @ P[:-offset]
        P, G = P_new, G_new
        offset *= 2
    # after the scan P[k] = Phi[k]...Phi[0] and G[k] = x[k+1] for x[0] = 0
    x = np.empty((K + 1, len(x0)))
    x[0] = x0
    x[1:] = G + np.einsum("kij,j->ki", P, x0) if np.any(x0) else G
    return x


def _as_inputs(u: np.ndarray, n_t: int) -> np.ndarray:
    u = np.asarray(u, dtype=float)
    if u.ndim == 1:
        u = u[:, None]
    if u.shape[0] != n_t:
        raise ValueError(f"u has {u.shape[0]} samples, t has {n_t}")
    return u


def lpv_step_maps(model: LpvModel, t: np.ndarray, p: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Exact-to-4th-order one-step maps x[k+1] = Phi[k] x[k] + g[k] of the LPV ODE with p and u linear in t
    between samples. Returns (Phi (K, n_x, n_x), g (K, n_x)), K = len(t) - 1.

    Scheme: the state is augmented with a constant 1, z = [x; 1], z' = M(t) z with
    M = [[A(p), B(p) u], [0, 0]]; over each step the 4th-order Magnus expansion with the two Gauss points
    Omega = h/2 (M1 + M2) + sqrt(3)/12 h^2 [M2, M1] is exponentiated (global error O(h^4); on the paper-like
    truth with a fast SVG deployment the peak-relative error against solve_ivp is 4e-10 at h = 1 ms and 6e-9
    at h = 2 ms, see tests/physics/test_lpv.py).
    """
    t = np.asarray(t, dtype=float)
    p = np.asarray(p, dtype=float)
    u = _as_inputs(u, len(t))
    h = np.diff(t)
    if np.any(h <= 0):
        raise ValueError("t must be strictly increasing")
    n = model.n_x
    K = len(h)
    Omega = np.zeros((K, n + 1, n + 1))
    Ms = []
    for c in (0.5 - _SQRT3_6, 0.5 + _SQRT3_6):
        pc = p[:-1] + c * (p[1:] - p[:-1])
        uc = u[:-1] + c * (u[1:] - u[:-1])
        M = np.zeros((K, n + 1, n + 1))
        M[:, :n, :n] = model.A0 + pc[:, None, None] * model.A1
        M[:, :n, n] = uc @ model.B0.T + (pc[:, None] * uc) @ model.B1.T
        Ms.append(M)
    M1, M2 = Ms
    Omega = 0.5 * h[:, None, None] * (M1 + M2) + (np.sqrt(3.0) / 12.0) * (h**2)[:, None, None] * (
        M2 @ M1 - M1 @ M2
    )
    E = batched_expm(Omega)
    return E[:, :n, :n], E[:, :n, n]


def lpv_output(model: LpvModel, p: np.ndarray, u: np.ndarray, x: np.ndarray) -> np.ndarray:
    """y = (C0 + p C1) x + (D0 + p D1) u at every sample: (n_t, n_y)."""
    p = np.asarray(p, dtype=float)[:, None]
    u = _as_inputs(u, len(p))
    return x @ model.C0.T + p * (x @ model.C1.T) + u @ model.D0.T + p * (u @ model.D1.T)


def simulate_lpv(
    model: LpvModel, t: np.ndarray, p: np.ndarray, u: np.ndarray, x0: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Simulate Eq. 18 on the samples t (s, strictly increasing, not necessarily uniform).

    p (n_t,) in rad and u (n_t,) or (n_t, n_u) in rad are taken as linear between samples. x0 defaults to zero.
    Returns (y (n_t, n_y) = [dC_L, dC_M], x (n_t, n_x)). Scheme and accuracy: see ``lpv_step_maps``; the
    recurrence is evaluated by a parallel prefix scan (``affine_recurrence``).
    """
    t = np.asarray(t, dtype=float)
    u2 = _as_inputs(u, len(t))
    x0v = np.zeros(model.n_x) if x0 is None else np.asarray(x0, dtype=float).reshape(model.n_x)
    Phi, g = lpv_step_maps(model, t, p, u2)
    x = affine_recurrence(Phi, g, x0v)
    return lpv_output(model, p, u2, x), x


# --------------------------------------------------------------------------------------------------
# frozen-p analysis
# --------------------------------------------------------------------------------------------------


def frozen_statespace(model: LpvModel, p: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, C, D) of the LTI system obtained by freezing the scheduling parameter at p (rad)."""
    return (
        model.A0 + p * model.A1,
        model.B0 + p * model.B1,
        model.C0 + p * model.C1,
        model.D0 + p * model.D1,
    )


@dataclass(frozen=True)
class FrozenPoleZero:
    """Poles (1/s) of the frozen A(p) and, per output i, the zeros (1/s) of the SISO transfer function
    from the first input to y_i (invariant zeros of (A, B[:, 0], C[i], D[i, 0]))."""

    p: float
    poles: np.ndarray
    zeros: tuple[np.ndarray, ...]

    def rhp_zero(self, output: int, tol: float = 0.0) -> bool:
        """True when output ``output`` has a zero with real part > tol (non-minimum phase)."""
        z = self.zeros[output]
        return bool(np.any(z.real > tol))


def _siso_zeros(A: np.ndarray, b: np.ndarray, c: np.ndarray, d: float) -> np.ndarray:
    import control  # lazy: importing python-control costs ~0.4 s of CLI start-up

    z = control.ss(A, b.reshape(-1, 1), c.reshape(1, -1), [[d]]).zeros()
    z = np.asarray(z, dtype=complex)
    # the QZ fallback (no slycot) reports the infinite eigenvalues of the singular pencil as huge finite numbers
    return np.sort_complex(z[np.isfinite(z) & (np.abs(z) < 1e10)])


def frozen_poles_zeros(model: LpvModel, p_values: Sequence[float] | np.ndarray) -> list[FrozenPoleZero]:
    """Poles and per-output SISO zeros (python-control ``StateSpace.zeros``) of the frozen system at each p."""
    out = []
    for p in np.asarray(p_values, dtype=float).ravel():
        A, B, C, D = frozen_statespace(model, float(p))
        zeros = tuple(_siso_zeros(A, B[:, 0], C[i], D[i, 0]) for i in range(model.n_y))
        out.append(FrozenPoleZero(float(p), np.sort_complex(np.linalg.eigvals(A)), zeros))
    return out


def transform_lpv(model: LpvModel, T: np.ndarray) -> LpvModel:
    """The same input-output LPV model in new state coordinates x = T x_new (T invertible, constant)."""
    T = np.asarray(T, dtype=float)
    Ti = np.linalg.inv(T)
    return LpvModel(
        Ti @ model.A0 @ T, Ti @ model.A1 @ T, Ti @ model.B0, Ti @ model.B1,
        model.C0 @ T, model.C1 @ T, model.D0, model.D1,
    )


def frozen_spectral_abscissa(model: LpvModel, p_values: np.ndarray) -> np.ndarray:
    """max Re(eig(A0 + p A1)) (1/s) for each p."""
    p_values = np.asarray(p_values, dtype=float).ravel()
    A = model.A0[None] + p_values[:, None, None] * model.A1[None]
    return np.linalg.eigvals(A).real.max(axis=-1)


def is_frozen_stable(model: LpvModel, p_min: float, p_max: float, n: int = 201, margin: float = 0.0) -> bool:
    """True when every frozen A(p) on n evenly spaced p in [p_min, p_max] (rad) has all eigenvalues with
    real part < -margin (1/s). Frozen stability is necessary, not sufficient, for stability of the LPV system
    under fast variation of p."""
    return bool(np.all(frozen_spectral_abscissa(model, np.linspace(p_min, p_max, n)) < -margin))


# --------------------------------------------------------------------------------------------------
# serialization (schema svgpipe.lpv/1: the matrices as lists of rows)
# --------------------------------------------------------------------------------------------------


def lpv_to_dict(model: LpvModel) -> dict[str, list[list[float]]]:
    """The eight matrices under keys A0..D1 as lists of rows of Python floats (JSON-ready, exact round trip)."""
    return {key: [[float(v) for v in row] for row in getattr(model, key)] for key in MATRIX_KEYS}


def lpv_from_dict(d: Mapping[str, object]) -> LpvModel:
    """Inverse of ``lpv_to_dict``; extra keys are ignored, missing keys raise KeyError."""
    return LpvModel(**{key: np.array(d[key], dtype=float, ndmin=2) for key in MATRIX_KEYS})
