"""States of the LPV model on all cases at once, and their exact derivatives with respect to the state matrices.

The simulation is ``physics.lpv.simulate_lpv``'s: per step the map x[k+1] = Phi[k] x[k] + g[k] with
[[Phi, g], [0, 1]] = expm(Omega[k]) (4th-order Magnus, ``magnus_exponent``), evaluated by a prefix scan. Here
every case is laid end to end in one sequence (``StackedCases``): the transition from the last sample of one
case to the first of the next is a reset (Phi = 0, g = 0), so each case starts from rest and one batched
matrix exponential and one scan serve all cases.

Derivatives (forward sensitivities of the discretised recursion, exact to round-off): Omega is a polynomial in
the state matrices (A0, A_i, B0, B_i), so its derivative in a direction of those matrices is exact, the
derivative of the exponential is the forward-mode derivative of the same Taylor-Horner algorithm
(``expm_frechet_rows``), and the sensitivity s = dx/dtheta obeys s[k+1] = Phi[k] s[k] + dPhi[k] x[k] + dg[k],
solved by the same scan for all parameters at once.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from svgpipe.physics.lpv import (
    MultiLpvModel,
    affine_recurrence,
    as_schedule,
    batched_expm,
    expm_plan,
    magnus_exponent,
    magnus_generators,
)

ScheduledCase = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
"""(t (n_t,) in s, P (n_t, n_p) scheduling signals, u (n_t,) input, y (n_t, n_y) outputs), from rest at t[0]."""


def expm_frechet_rows(M: np.ndarray, z: np.ndarray, n_rows: int, tol: float = 1e-16) -> np.ndarray:
    """The exact derivatives of ``physics.lpv.batched_expm(M)`` (K, N, N) in the rank-one directions
    e_c z^T, c = 0..n_rows-1 (z (K, N)): (K, n_rows, N, N).

    Forward mode through the same scaling, Taylor-Horner and squaring steps (same ``expm_plan``, from M
    alone), i.e. the derivative of the computed exponential. A direction with one non-zero row c makes
    dX E = e_c (z^T E) / 2^s, a vector-matrix product shared by all c; E and the n_rows derivatives are kept side
    by side, Y = [E | dE_0 | ...] (K, N, (n_rows + 1) N), so each Horner step is one batched product X Y.
    """
    return _frechet_rows_native(M, z, n_rows, tol).swapaxes(1, 2)


def _frechet_rows_native(M: np.ndarray, z: np.ndarray, n_rows: int, tol: float = 1e-16) -> np.ndarray:
    """``expm_frechet_rows`` in the layout of its Horner steps: (K, N, n_rows, N), [k, a, c, b] = dE_c[a, b]
    (C-contiguous)."""
    K, N = M.shape[0], M.shape[-1]
    eye = np.eye(N)
    squarings, order = expm_plan(float(np.abs(M).sum(axis=-2).max()) if M.size else 0.0, tol)
    X = M / 2.0**squarings
    zs = z / 2.0**squarings
    rows = np.arange(n_rows)
    Y = np.zeros((K, N, n_rows + 1, N))  # Y[:, :, 0] = E, Y[:, :, c + 1] = dE_c
    Y[:, :, 0] = eye + X / order
    Y[:, rows, rows + 1, :] = zs[:, None, :] / order
    diagonal = np.arange(N) * ((n_rows + 1) * N + 1)  # E's diagonal in the flattened (N, n_rows + 1, N) block
    spare = np.empty_like(Y)

    def rank_one_rows(Y: np.ndarray) -> np.ndarray:
        """The rows Y[:, c, c + 1, :], c < n_rows = N - 1, as one strided view (K, n_rows, N): row c starts at
        c (n_rows + 2) N + N in the flattened (N, n_rows + 1, N) block."""
        flat = Y.reshape(K, -1)[:, N:]  # (K, n_rows (n_rows + 2) N): exactly the rows' span
        return flat.reshape(K, n_rows, (n_rows + 2) * N)[:, :, :N]

    for k in range(order - 1, 0, -1):  # the same operations as before, without temporaries or fancy indexing
        zE = np.einsum("ka,kab->kb", zs, Y[:, :, 0])
        np.matmul(X, Y.reshape(K, N, -1), out=spare.reshape(K, N, -1))
        Y, spare = spare, Y
        if n_rows == N - 1:  # every row but the last (the sensitivities' case): one addition
            rank_one_rows(Y)[...] += zE[:, None, :]
        else:
            for c in rows:
                Y[:, c, c + 1, :] += zE
        Y *= 1.0 / k
        Y.reshape(K, -1)[:, diagonal] += 1.0
    for _ in range(squarings):  # d(E E) = E dE + dE E
        E = Y[:, :, 0].copy()
        # dE_c E for every c in one product per sample: the rows (a, c) of Y times E (the rows of E E unused);
        # each entry is the same dot product as in a product per c (BLAS sums over the inner index in order)
        right = Y.reshape(K, N * (n_rows + 1), N) @ E
        np.matmul(E, Y.reshape(K, N, -1), out=spare.reshape(K, N, -1))
        Y, spare = spare, Y
        Y[:, :, 1:] += right.reshape(K, N, n_rows + 1, N)[:, :, 1:]
    return np.ascontiguousarray(Y[:, :, 1:])


@dataclass(frozen=True)
class StackedCases:
    """Cases laid end to end: t (N,) continuous (each case shifted to follow the previous one by its first
    step), P (N, n_p), u (N, 1), y (N, n_y), ``starts`` the index of each case's first sample, ``resets`` the
    indices (into the N - 1 transitions) that cross from one case to the next."""

    t: np.ndarray
    P: np.ndarray
    u: np.ndarray
    y: np.ndarray
    starts: np.ndarray
    resets: np.ndarray

    @classmethod
    def from_cases(cls, cases: Sequence[ScheduledCase], n_p: int) -> StackedCases:
        ts, Ps, us, ys, starts = [], [], [], [], []
        offset, n = 0.0, 0
        for t, P, u, y in cases:
            t = np.asarray(t, dtype=float)
            if len(t) < 2:
                raise ValueError("every case needs at least two samples")
            ts.append(t - t[0] + offset)
            offset = ts[-1][-1] + (t[1] - t[0])
            Ps.append(as_schedule(P, len(t), n_p))
            us.append(np.asarray(u, dtype=float).reshape(len(t), -1))
            y2 = np.asarray(y, dtype=float)
            ys.append(y2[:, None] if y2.ndim == 1 else y2)
            starts.append(n)
            n += len(t)
        starts_arr = np.array(starts)
        return cls(np.concatenate(ts), np.concatenate(Ps), np.concatenate(us), np.concatenate(ys), starts_arr,
                   starts_arr[1:] - 1)

    @property
    def n_cases(self) -> int:
        return len(self.starts)

    def case_slices(self) -> list[slice]:
        ends = [*self.starts[1:], len(self.t)]
        return [slice(int(a), int(b)) for a, b in zip(self.starts, ends, strict=True)]

    def case_index(self) -> np.ndarray:
        """The case number of every sample, (N,)."""
        return np.repeat(np.arange(self.n_cases), np.diff([*self.starts, len(self.t)]))


def _state_model(A0: np.ndarray, Ap: np.ndarray, B0: np.ndarray, Bp: np.ndarray) -> MultiLpvModel:
    n_p, n = Ap.shape[0], A0.shape[0]
    return MultiLpvModel(A0, Ap, B0, Bp, np.zeros((1, n)), np.zeros((n_p, 1, n)), np.zeros((1, B0.shape[1])),
                         np.zeros((n_p, 1, B0.shape[1])))


@dataclass(frozen=True)
class Trajectory:
    """The simulation of all stacked cases for one set of state matrices: per transition the step h (s), the
    Magnus generators M1, M2 and exponent Omega (K, n + 1, n + 1) (None when not needed), the map Phi
    (K, n, n) (0 at the resets), and the states x (N, n)."""

    h: np.ndarray
    M1: np.ndarray | None
    M2: np.ndarray | None
    Omega: np.ndarray | None
    Phi: np.ndarray
    x: np.ndarray


def _reset(data: StackedCases, Phi: np.ndarray, g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    Phi, g = np.array(Phi), np.array(g)
    Phi[data.resets] = 0.0
    g[data.resets] = 0.0
    return Phi, g


def _lti_trajectory(data: StackedCases, A0: np.ndarray, B0: np.ndarray) -> Trajectory | None:
    """The same simulation when A and B do not depend on p and the step h is uniform, without a matrix
    exponential per step (None if h is not uniform). With M_g = [[A0, B0 u_g], [0, 0]] the Magnus exponent is
    [[h A0, beta_k], [0, 0]], beta_k = h B0 (u_k + u_k+1)/2 + sqrt(3)/12 h^2 A0 B0 (u_g1 - u_g2), whose
    exponential is [[e^(h A0), phi(h A0) beta_k], [0, 1]]: one exponential of an (n + 2) matrix gives e^(h A0)
    and phi(h A0) applied to both parts of beta."""
    h = np.diff(data.t)
    if np.ptp(h) > 1e-12 * h[0]:
        return None
    hh, n = float(h[0]), A0.shape[0]
    aug = np.zeros((1, n + 2, n + 2))
    aug[0, :n, :n] = hh * A0
    aug[0, :n, n] = hh * B0[:, 0]
    aug[0, :n, n + 1] = (np.sqrt(3.0) / 12.0) * hh**2 * (A0 @ B0)[:, 0]
    E = batched_expm(aug)[0]
    u = data.u[:, 0]
    # u_g1 - u_g2 = -(sqrt(3)/3) (u_k+1 - u_k) at the Gauss points
    g = np.outer(0.5 * (u[:-1] + u[1:]), E[:n, n]) - np.outer(np.diff(u) / np.sqrt(3.0), E[:n, n + 1])
    Phi, g = _reset(data, np.broadcast_to(E[:n, :n], (len(h), n, n)), g)
    return Trajectory(h, None, None, None, Phi, affine_recurrence(Phi, g, np.zeros(n)))


def simulate_stacked(data: StackedCases, A0: np.ndarray, Ap: np.ndarray, B0: np.ndarray, Bp: np.ndarray, *,
                     generators: bool = True) -> Trajectory:
    """Every case from rest for the state matrices (A0, Ap, B0, Bp) (single input), as ``simulate_lpv``.
    Without ``generators`` (no Jacobian to follow) an LTI model on a uniform grid takes ``_lti_trajectory``."""
    if not generators and not np.any(Ap) and not np.any(Bp):
        traj = _lti_trajectory(data, A0, B0)
        if traj is not None:
            return traj
    model = _state_model(A0, Ap, B0, Bp)
    h, M1, M2 = magnus_generators(model, data.t, data.P, data.u)
    Omega = magnus_exponent(h, M1, M2)
    E = batched_expm(Omega)
    n = model.n_x
    Phi, g = _reset(data, E[:, :n, :n], E[:, :n, n])
    return Trajectory(h, M1, M2, Omega, Phi, affine_recurrence(Phi, g, np.zeros(n)))


def state_sensitivities(data: StackedCases, traj: Trajectory, *, a0_directions: np.ndarray,
                        free_blocks: Sequence[tuple[int, str]]) -> np.ndarray:
    """S (N, n, m): the exact derivatives dx/dtheta_j of the states of ``traj`` (``simulate_stacked``), every
    case from rest. Parameters, in this column order: m0 parameters of A0 with dA0/dtheta_j = a0_directions[j]
    (m0, n, n); then for each (i, block) of ``free_blocks`` the entries of A_{i+1} (block "A", n^2, row-major)
    or of B_{i+1} (block "B", n).

    How (exact, and n Frechet directions whatever m is): with z = [x; 1], the forcing of the sensitivity
    recursion is e_c^T dE z = <W_c, dOmega> with W_c = L(Omega^T, e_c z^T) (the adjoint of the Frechet
    derivative L of exp is L at the transpose), and dOmega = T1(dM1) + T2(dM2) is linear in the generators'
    derivatives, so <W_c, dOmega> = <T1*(W_c), dM1> + <T2*(W_c), dM2>, where dM is a single entry of A(p) or
    B(p) u for every parameter.
    """
    h, M1, M2, Phi, x = traj.h, traj.M1, traj.M2, traj.Phi, traj.x
    if M1 is None or M2 is None or traj.Omega is None:
        raise ValueError("state_sensitivities needs a trajectory simulated with generators=True")
    n = x.shape[1]
    K, N = len(h), n + 1
    z = np.concatenate([x[:-1], np.ones((K, 1))], axis=1)
    Wn = _frechet_rows_native(np.swapaxes(traj.Omega, -1, -2), z, n)  # (K, a, c, b) = W_c[a, b]
    hh = h[:, None, None, None]
    c2 = (np.sqrt(3.0) / 12.0) * hh**2
    M1t, M2t = np.swapaxes(M1, -1, -2), np.swapaxes(M2, -1, -2)

    def left(Mt: np.ndarray) -> np.ndarray:  # Mt W_c for every c: one product per sample, (K, a, c, b)
        return (Mt @ Wn.reshape(K, N, n * N)).reshape(K, N, n, N)

    def right(Mt: np.ndarray) -> np.ndarray:  # W_c Mt for every c
        return (Wn.reshape(K, N * n, N) @ Mt).reshape(K, N, n, N)

    # the adjoints T1*(W), T2*(W) (dOmega/dM1, dOmega/dM2), here as (K, a, c, b); every entry is computed
    # with the same operations as by a product per (sample, c) (BLAS sums over the inner index in order)
    half = 0.5 * hh * Wn  # shared by both: the same numbers as computed twice
    V1n = np.subtract(left(M2t), right(M2t))
    np.multiply(c2, V1n, out=V1n)
    np.add(half, V1n, out=V1n)
    V2n = np.subtract(right(M1t), left(M1t))
    np.multiply(c2, V2n, out=V2n)
    np.add(half, V2n, out=V2n)
    V1, V2 = V1n.swapaxes(1, 2), V2n.swapaxes(1, 2)  # (K, c, a, b)
    VA1, VA2 = V1[:, :, :n, :n], V2[:, :, :n, :n]  # (K, c, a, b): weight of an entry (a, b) of A
    VB1, VB2 = V1[:, :, :n, n], V2[:, :, :n, n]  # (K, c, a): weight of an entry a of B u
    gauss = (0.5 - np.sqrt(3.0) / 6.0, 0.5 + np.sqrt(3.0) / 6.0)
    P1, P2 = (data.P[:-1] + c * (data.P[1:] - data.P[:-1]) for c in gauss)
    u1, u2 = (data.u[:-1, 0] + c * (data.u[1:, 0] - data.u[:-1, 0]) for c in gauss)
    # VA1 + VA2 in the memory order (K, a, c, b) it always had: einsum's order of summation follows the strides
    cols = [np.einsum("jab,kcab->kcj", a0_directions, VA1 + VA2)]
    for i, block in free_blocks:
        if block == "A":
            F = P1[:, i, None, None, None] * VA1 + P2[:, i, None, None, None] * VA2
            cols.append(F.reshape(len(h), n, n * n))
        elif block == "B":
            cols.append((P1[:, i] * u1)[:, None, None] * VB1 + (P2[:, i] * u2)[:, None, None] * VB2)
        else:
            raise ValueError(f"state blocks are 'A' or 'B', got {block!r}")
    forcing = np.concatenate(cols, axis=2)
    forcing[data.resets] = 0.0
    return affine_recurrence(Phi, forcing, np.zeros((n, forcing.shape[-1])))
