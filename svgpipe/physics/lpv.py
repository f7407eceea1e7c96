"""Linear parameter-varying (LPV) model of the SVG-induced residual loads (paper Eq. 17-18).

    x' = (A0 + sum_i p_i A_i) x + (B0 + sum_i p_i B_i) u
    y  = (C0 + sum_i p_i C_i) x + (D0 + sum_i p_i D_i) u,        i = 1..n_p

Time t is physical, in s (x' = dx/dt). The paper's Eq. 18 has one scheduling signal (n_p = 1,
:class:`LpvModel`, matrices A0, A1, ..., D1) and p = u = theta_SVG * h_Kuessner in rad. The general form
(:class:`MultiLpvModel`) has n_p scheduling signals p_i, each in its own unit [p_i] (rad, m, rad/s, ...; the
model file names them), and an input u of any measured signal; the 1-p model is its special case and every
function here takes either. The outputs are y = [dC_L, dC_M]: residual lift and moment coefficients
(dimensionless; C_M about the moment point of the run's reference, positive nose-up), i.e. total loads minus
those the gust model predicts for the measured wing motion. The hidden states x are dimensionless and have no
fixed meaning. Units: A0 in 1/s, A_i in 1/(s [p_i]); B0 in 1/(s [u]), B_i in 1/(s [u] [p_i]); C0 dimensionless,
C_i in 1/[p_i]; D0 in 1/[u], D_i in 1/([u] [p_i]).

This module imports nothing of svgpipe (house rule for ``physics``).
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

MATRIX_KEYS: tuple[str, ...] = ("A0", "A1", "B0", "B1", "C0", "C1", "D0", "D1")


class _Sizes:
    """n_x (states), n_u (inputs), n_y (outputs) of either model class."""

    A0: np.ndarray
    B0: np.ndarray
    C0: np.ndarray

    @property
    def n_x(self) -> int:
        return self.A0.shape[0]

    @property
    def n_u(self) -> int:
        return self.B0.shape[1]

    @property
    def n_y(self) -> int:
        return self.C0.shape[0]


@dataclass(frozen=True)
class LpvModel(_Sizes):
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
            object.__setattr__(self, key, _frozen(np.array(getattr(self, key), dtype=float, ndmin=2)))
        n_x, n_u, n_y = self.n_x, self.n_u, self.n_y
        expected = {
            "A0": (n_x, n_x), "A1": (n_x, n_x), "B0": (n_x, n_u), "B1": (n_x, n_u),
            "C0": (n_y, n_x), "C1": (n_y, n_x), "D0": (n_y, n_u), "D1": (n_y, n_u),
        }
        for key, shape in expected.items():
            if getattr(self, key).shape != shape:
                raise ValueError(f"LpvModel.{key} has shape {getattr(self, key).shape}, expected {shape}")

    @property
    def n_p(self) -> int:
        return 1

    @classmethod
    def from_lti(cls, A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray) -> LpvModel:
        """An LPV model with zero scheduling matrices (A1 = B1 = C1 = D1 = 0), i.e. the LTI system (A, B, C, D)."""
        A, B, C, D = (np.array(m, dtype=float, ndmin=2) for m in (A, B, C, D))
        return cls(A, np.zeros_like(A), B, np.zeros_like(B), C, np.zeros_like(C), D, np.zeros_like(D))

    def as_multi(self) -> MultiLpvModel:
        """The same model as a :class:`MultiLpvModel` with n_p = 1."""
        return MultiLpvModel(self.A0, self.A1[None], self.B0, self.B1[None], self.C0, self.C1[None], self.D0,
                             self.D1[None])


@dataclass(frozen=True)
class MultiLpvModel(_Sizes):
    """The LPV model with n_p >= 0 scheduling signals: constant parts A0 (n_x, n_x), B0 (n_x, n_u),
    C0 (n_y, n_x), D0 (n_y, n_u) and the stacks Ap (n_p, n_x, n_x), Bp (n_p, n_x, n_u), Cp (n_p, n_y, n_x),
    Dp (n_p, n_y, n_u), Ap[i - 1] = A_i multiplying p_i (units: module docstring). n_p = 0 is an LTI model."""

    A0: np.ndarray
    Ap: np.ndarray
    B0: np.ndarray
    Bp: np.ndarray
    C0: np.ndarray
    Cp: np.ndarray
    D0: np.ndarray
    Dp: np.ndarray

    def __post_init__(self) -> None:
        for key in ("A0", "B0", "C0", "D0"):
            object.__setattr__(self, key, _frozen(np.array(getattr(self, key), dtype=float, ndmin=2)))
        n_x, n_u, n_y = self.A0.shape[0], self.B0.shape[1], self.C0.shape[0]
        n_p = int(np.shape(self.Ap)[0])
        shapes = {"A": (n_x, n_x), "B": (n_x, n_u), "C": (n_y, n_x), "D": (n_y, n_u)}
        for block, shape in shapes.items():
            stack = np.array(getattr(self, block + "p"), dtype=float)
            stack = stack.reshape((0, *shape)) if stack.size == 0 else stack
            if getattr(self, block + "0").shape != shape or stack.shape != (n_p, *shape):
                raise ValueError(f"MultiLpvModel.{block}0 / {block}p have shapes {getattr(self, block + '0').shape}"
                                 f" / {stack.shape}, expected {shape} / {(n_p, *shape)}")
            object.__setattr__(self, block + "p", _frozen(stack))

    @property
    def n_p(self) -> int:
        return self.Ap.shape[0]

    @classmethod
    def from_lti(cls, A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, n_p: int = 0) -> MultiLpvModel:
        """The LTI system (A, B, C, D) with ``n_p`` zero scheduling blocks."""
        A, B, C, D = (np.array(m, dtype=float, ndmin=2) for m in (A, B, C, D))
        z = [np.zeros((n_p, *m.shape)) for m in (A, B, C, D)]
        return cls(A, z[0], B, z[1], C, z[2], D, z[3])

    def as_multi(self) -> MultiLpvModel:
        return self

    def single(self) -> LpvModel:
        """The n_p = 1 model as today's :class:`LpvModel` (A1 = Ap[0], ...); ValueError for another n_p."""
        if self.n_p != 1:
            raise ValueError(f"the model has {self.n_p} scheduling signals, LpvModel holds exactly one")
        return LpvModel(self.A0, self.Ap[0], self.B0, self.Bp[0], self.C0, self.Cp[0], self.D0, self.Dp[0])


AnyLpvModel = LpvModel | MultiLpvModel


def _frozen(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


def _as_inputs(u: np.ndarray, n_t: int) -> np.ndarray:
    u = np.asarray(u, dtype=float)
    u = u[:, None] if u.ndim == 1 else u
    if u.shape[0] != n_t:
        raise ValueError(f"u has {u.shape[0]} samples, t has {n_t}")
    return u


def as_schedule(p: np.ndarray, n_t: int, n_p: int) -> np.ndarray:
    """Scheduling samples as an (n_t, n_p) array: p may be (n_t,) when n_p = 1, or (n_t, n_p)."""
    p = np.asarray(p, dtype=float)
    if n_p == 0:  # an LTI model ignores p
        return np.zeros((n_t, 0))
    p = p[:, None] if p.ndim == 1 and n_p == 1 else p
    if p.shape != (n_t, n_p):
        raise ValueError(f"p has shape {p.shape}, expected ({n_t}, {n_p}) (n_t samples, n_p scheduling signals)")
    return p


# --------------------------------------------------------------------------------------------------
# simulation
# --------------------------------------------------------------------------------------------------

_SQRT3_6 = np.sqrt(3.0) / 6.0


def expm_plan(norm: float, tol: float = 1e-16) -> tuple[int, int]:
    """(squarings s, Taylor degree m) of ``batched_expm`` for a stack whose largest 1-norm is ``norm``: scaled by
    2^-s so that r = norm / 2^s <= 1/4, m is the smallest with r^(m+1)/(m+1)! <= tol (at most 11)."""
    squarings = int(np.ceil(np.log2(norm / 0.25))) if norm > 0.25 else 0
    r = norm / 2.0**squarings
    order, term = 1, r
    while order < 11 and term * r / (order + 1) > tol:
        order += 1
        term *= r / order
    return squarings, order


def batched_expm(M: np.ndarray, tol: float = 1e-16) -> np.ndarray:
    """exp of a stack of small square matrices (..., n, n): Taylor series with scaling and squaring.

    Scaling and degree from ``expm_plan`` (m = 6 for the r ~ 0.04 of a 1 ms step at 40/s), so the truncation
    error is below tol relative. Own code because ``scipy.linalg.expm`` on a stack of 2000 3x3 matrices is
    ~20x slower (bench/bench_lpv.py records it); it runs for every step of every simulation inside the fit.
    """
    eye = np.eye(M.shape[-1])
    squarings, order = expm_plan(float(np.abs(M).sum(axis=-2).max()) if M.size else 0.0, tol)
    X = M / 2.0**squarings if squarings else M
    E = eye + X / order
    for k in range(order - 1, 0, -1):
        E = eye + (X @ E) / k
    for _ in range(squarings):
        E = E @ E
    return E


def affine_recurrence(Phi: np.ndarray, g: np.ndarray, x0: np.ndarray) -> np.ndarray:
    """States of x[k+1] = Phi[k] x[k] + g[k], k = 0..K-1, from x[0] = x0: array (K + 1, n), or (K + 1, n, r)
    for r columns g (K, n, r) and x0 (n, r) sharing the same Phi.

    A blocked scan: the K steps are cut into L ~ sqrt(K) blocks of B steps; a loop over the B positions runs
    all blocks at once from zero (local states and the products of the Phi), a loop over the L blocks chains
    their entry states, and one product per block (its B products of the Phi stacked; each entry the same sum
    as in a product per step) adds each block's entry state: B + L small batched products instead of K, faster
    than a Hillis-Steele prefix scan or a Python loop (numpy/scipy have no scan for matrix coefficients).
    """
    P = np.asarray(Phi, dtype=float)
    G = np.asarray(g, dtype=float)
    x0 = np.asarray(x0, dtype=float)
    vector = G.ndim == 2
    if vector:
        G, x0 = G[..., None], x0[:, None]
    K, n, r = G.shape
    x = np.empty((K + 1, n, r))
    x[0] = x0
    if K:
        B = int(np.ceil(np.sqrt(K)))
        L = -(-K // B)
        pad = L * B - K  # identity steps at the end
        P = np.concatenate([P, np.broadcast_to(np.eye(n), (pad, n, n))]).reshape(L, B, n, n).swapaxes(0, 1)
        G = np.concatenate([G, np.zeros((pad, n, r))]).reshape(L, B, n, r).swapaxes(0, 1)
        acc = np.empty((B, L, n, r + n))  # [local state from zero | product of the Phi] at each position
        acc[0] = np.concatenate([G[0], P[0]], axis=-1)
        for j in range(1, B):
            np.matmul(P[j], acc[j - 1], out=acc[j])
            acc[j, :, :, :r] += G[j]
        local, prod = acc[..., :r], acc[..., r:]
        entry = np.empty((L, n, r))
        entry[0] = x0
        for block in range(L - 1):
            entry[block + 1] = prod[-1, block] @ entry[block] + local[-1, block]
        carried = (np.ascontiguousarray(prod.swapaxes(0, 1)).reshape(L, B * n, n) @ entry).reshape(L, B, n, r)
        x[1:] = (local.swapaxes(0, 1) + carried).reshape(L * B, n, r)[:K]
    return x[..., 0] if vector else x


def magnus_generators(model: AnyLpvModel, t: np.ndarray, p: np.ndarray, u: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(h (K,), M1, M2 (K, n_x + 1, n_x + 1)): the generator M = [[A(p), B(p) u], [0, 0]] of the augmented ODE
    z' = M z, z = [x; 1], at the two Gauss points t_k + (1/2 -+ sqrt(3)/6) h_k of every step, with p and u
    linear between samples. M is linear in the model's state matrices (A0, Ap, B0, Bp): the fit's
    sensitivities use that (``ident.lpv.sensitivity``)."""
    m = model.as_multi()
    t = np.asarray(t, dtype=float)
    P = as_schedule(p, len(t), m.n_p)
    U = _as_inputs(u, len(t))
    h = np.diff(t)
    if np.any(h <= 0):
        raise ValueError("t must be strictly increasing")
    n = m.n_x
    Ms = []
    for c in (0.5 - _SQRT3_6, 0.5 + _SQRT3_6):
        pc = P[:-1] + c * (P[1:] - P[:-1])
        uc = U[:-1] + c * (U[1:] - U[:-1])
        M = np.zeros((len(h), n + 1, n + 1))
        M[:, :n, :n] = m.A0 + np.einsum("ki,iab->kab", pc, m.Ap)
        M[:, :n, n] = uc @ m.B0.T + np.einsum("ki,iab,kb->ka", pc, m.Bp, uc)
        Ms.append(M)
    return h, Ms[0], Ms[1]


def magnus_exponent(h: np.ndarray, M1: np.ndarray, M2: np.ndarray) -> np.ndarray:
    """Omega = h/2 (M1 + M2) + sqrt(3)/12 h^2 [M2, M1] per step: the 4th-order Magnus expansion."""
    return 0.5 * h[:, None, None] * (M1 + M2) + (np.sqrt(3.0) / 12.0) * (h**2)[:, None, None] * (M2 @ M1 - M1 @ M2)


def lpv_step_maps(model: AnyLpvModel, t: np.ndarray, p: np.ndarray, u: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Exact-to-4th-order one-step maps x[k+1] = Phi[k] x[k] + g[k] of the LPV ODE with p and u linear in t
    between samples. Returns (Phi (K, n_x, n_x), g (K, n_x)), K = len(t) - 1.

    Scheme: the state is augmented with a constant 1, z = [x; 1], z' = M(t) z (``magnus_generators``); over
    each step the 4th-order Magnus expansion with the two Gauss points (``magnus_exponent``) is exponentiated
    (global error O(h^4); on the paper-like truth with a fast SVG deployment the peak-relative error against
    solve_ivp is 4e-10 at h = 1 ms and 6e-9 at h = 2 ms, see tests/physics/test_lpv.py).
    """
    h, M1, M2 = magnus_generators(model, t, p, u)
    E = batched_expm(magnus_exponent(h, M1, M2))
    n = model.n_x
    return E[:, :n, :n], E[:, :n, n]


def lpv_output(model: AnyLpvModel, p: np.ndarray, u: np.ndarray, x: np.ndarray) -> np.ndarray:
    """y = (C0 + sum_i p_i C_i) x + (D0 + sum_i p_i D_i) u at every sample: (n_t, n_y)."""
    m = model.as_multi()
    P = as_schedule(p, len(x), m.n_p)
    U = _as_inputs(u, len(x))
    return (x @ m.C0.T + U @ m.D0.T + np.einsum("ki,iya,ka->ky", P, m.Cp, x)
            + np.einsum("ki,iya,ka->ky", P, m.Dp, U))


def simulate_lpv(
    model: AnyLpvModel, t: np.ndarray, p: np.ndarray, u: np.ndarray, x0: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Simulate the LPV model on the samples t (s, strictly increasing, not necessarily uniform).

    p (n_t,) (one scheduling signal) or (n_t, n_p), each in its unit, and u (n_t,) or (n_t, n_u) are taken as
    linear between samples. x0 defaults to zero. Returns (y (n_t, n_y) = [dC_L, dC_M], x (n_t, n_x)). Scheme
    and accuracy: see ``lpv_step_maps``; the recurrence is evaluated by a parallel prefix scan
    (``affine_recurrence``).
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


def frozen_statespace(model: AnyLpvModel, p: float | Sequence[float] | np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, C, D) of the LTI system with the scheduling signals frozen at p (one number or n_p, in units)."""
    if isinstance(model, LpvModel):
        p = float(np.asarray(p, dtype=float).reshape(-1)[0]) if np.ndim(p) else float(p)
        return model.A0 + p * model.A1, model.B0 + p * model.B1, model.C0 + p * model.C1, model.D0 + p * model.D1
    pv = np.asarray(p, dtype=float).reshape(model.n_p)
    A, B, C, D = (getattr(model, k + "0") + np.tensordot(pv, getattr(model, k + "p"), axes=1) for k in "ABCD")
    return A, B, C, D


@dataclass(frozen=True)
class FrozenPoleZero:
    """Poles (1/s) of the frozen A(p) and, per output i, the zeros (1/s) of the SISO transfer function
    from the first input to y_i (invariant zeros of (A, B[:, 0], C[i], D[i, 0])). ``p`` is the first
    scheduling value (the only one of a 1-p model), ``p_vector`` all n_p of them."""

    p: float
    poles: np.ndarray
    zeros: tuple[np.ndarray, ...]
    p_vector: tuple[float, ...] = ()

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


def _p_rows(model: AnyLpvModel, p_values: Sequence[float] | np.ndarray) -> np.ndarray:
    """Frozen scheduling points as (k, n_p): a flat sequence is k points of a 1-p model."""
    pv = np.asarray(p_values, dtype=float)
    if model.n_p == 0:  # an LTI model: one frozen point per row given (no coordinates)
        return np.zeros((len(pv) if pv.ndim == 2 else 1, 0))
    return pv.reshape(-1, 1) if pv.ndim <= 1 and model.n_p == 1 else pv.reshape(-1, model.n_p)


def frozen_poles_zeros(model: AnyLpvModel, p_values: Sequence[float] | np.ndarray) -> list[FrozenPoleZero]:
    """Poles and per-output SISO zeros (python-control ``StateSpace.zeros``) of the frozen system at each
    scheduling point (p_values: (k,) for one signal, (k, n_p) for several)."""
    out = []
    for pv in _p_rows(model, p_values):
        A, B, C, D = frozen_statespace(model, pv)
        zeros = tuple(_siso_zeros(A, B[:, 0], C[i], D[i, 0]) for i in range(model.n_y))
        first = float(pv[0]) if len(pv) else 0.0
        out.append(FrozenPoleZero(first, np.sort_complex(np.linalg.eigvals(A)), zeros, tuple(float(v) for v in pv)))
    return out


def transform_lpv(model: AnyLpvModel, T: np.ndarray) -> AnyLpvModel:
    """The same input-output LPV model in new state coordinates x = T x_new (T invertible, constant)."""
    T = np.asarray(T, dtype=float)
    Ti = np.linalg.inv(T)
    if isinstance(model, LpvModel):
        return LpvModel(Ti @ model.A0 @ T, Ti @ model.A1 @ T, Ti @ model.B0, Ti @ model.B1,
                        model.C0 @ T, model.C1 @ T, model.D0, model.D1)
    return MultiLpvModel(Ti @ model.A0 @ T, Ti @ model.Ap @ T, Ti @ model.B0, Ti @ model.Bp,
                         model.C0 @ T, model.Cp @ T, model.D0, model.Dp)


def frozen_spectral_abscissa(model: AnyLpvModel, p_values: np.ndarray) -> np.ndarray:
    """max Re(eig(A0 + sum_i p_i A_i)) (1/s) at each scheduling point ((k,) for one signal, (k, n_p))."""
    m = model.as_multi()
    A = m.A0[None] + np.einsum("ki,iab->kab", _p_rows(model, p_values), m.Ap)
    return np.linalg.eigvals(A).real.max(axis=-1)


def is_frozen_stable(model: AnyLpvModel, p_min: float | Sequence[float], p_max: float | Sequence[float],
                     n: int = 201, margin: float = 0.0) -> bool:
    """True when every frozen A(p) has all eigenvalues with real part < -margin (1/s), on n evenly spaced p in
    [p_min, p_max] for one signal, or on a tensor grid of max(3, round(n^(1/n_p))) values per signal for n_p
    signals (p_min, p_max sequences). Frozen stability is necessary, not sufficient, for stability of the LPV
    system under fast variation of p."""
    lo, hi = np.atleast_1d(np.asarray(p_min, dtype=float)), np.atleast_1d(np.asarray(p_max, dtype=float))
    per = n if len(lo) <= 1 else max(3, round(n ** (1.0 / len(lo))))  # no signal (an LTI model): A0 alone
    grid = np.array(list(itertools.product(*(np.linspace(a, b, per) for a, b in zip(lo, hi, strict=True)))))
    return bool(np.all(frozen_spectral_abscissa(model, grid) < -margin))


# --------------------------------------------------------------------------------------------------
# serialization (schema svgpipe.lpv/1: the matrices as lists of rows)
# --------------------------------------------------------------------------------------------------


def matrix_keys(n_p: int) -> tuple[str, ...]:
    """The matrix keys of an n_p-signal model: A0, A1, ..., A{n_p}, B0, ..., D{n_p} (n_p = 1: MATRIX_KEYS)."""
    return tuple(f"{block}{i}" for block in "ABCD" for i in range(n_p + 1))


def lpv_to_dict(model: AnyLpvModel) -> dict[str, list[list[float]]]:
    """The matrices under keys ``matrix_keys(n_p)`` as lists of rows of Python floats (JSON-ready, exact round
    trip): the 1-p model gives today's eight keys A0..D1; n_p = 0 raises ValueError (write LpvModel.from_lti)."""
    if (m := model.as_multi()).n_p == 0:
        raise ValueError("a model without scheduling signals is written as LpvModel.from_lti (zero A1..D1)")
    mats = {f"{b}{i}": getattr(m, b + "0") if i == 0 else getattr(m, b + "p")[i - 1]
            for b in "ABCD" for i in range(m.n_p + 1)}
    return {key: [[float(v) for v in row] for row in mats[key]] for key in matrix_keys(m.n_p)}


def n_scheduling_blocks(d: Mapping[str, object]) -> int:
    """n_p of a serialized model: the number of consecutive keys A1, A2, ... (at least 1 is required)."""
    n = 1
    while f"A{n + 1}" in d:
        n += 1
    return n


def lpv_from_dict(d: Mapping[str, object]) -> AnyLpvModel:
    """Inverse of ``lpv_to_dict``: an :class:`LpvModel` for the keys A0..D1, a :class:`MultiLpvModel` when A2, ...
    are present too; extra keys are ignored, missing keys raise KeyError."""
    n_p = n_scheduling_blocks(d)
    mats = {key: np.array(d[key], dtype=float, ndmin=2) for key in matrix_keys(n_p)}
    if n_p == 1:
        return LpvModel(**mats)
    return MultiLpvModel(**{b + "0": mats[b + "0"] for b in "ABCD"},
                         **{b + "p": np.stack([mats[f"{b}{i}"] for i in range(1, n_p + 1)]) for b in "ABCD"})
