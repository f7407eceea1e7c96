"""The output-error least-squares problem of the LPV fit: residuals by variable projection, exact Jacobian.

Model (``physics.lpv``): x' = (A0 + sum_i p_i A_i) x + (B0 + sum_i p_i B_i) u, y = (C0 + sum_i p_i C_i) x +
(D0 + sum_i p_i D_i) u, single input u, every case from rest. Which scheduled blocks are free is an
``LpvSupport``; the others are zero.

- State parameters theta (what ``scipy.optimize.least_squares`` sees): the n parameters of (A0, B0)
  (``ident.lpv.param``), then the entries of every free A_i (n^2) and B_i (n).
- Output parameters C0, D0 and the free C_i, D_i are eliminated by variable projection: for given state
  matrices the simulated states x(t) are fixed and y is linear in them, so they are solved by weighted linear
  least squares inside the residual (Golub-Pereyra). With ``offset`` a constant c (n_y,) shared by all cases is
  solved with them, y = ... + c: what the residual loads carry that no model from rest can produce (the error of
  the steady C_L^0, C_M^0 subtracted from every case); it is not part of the model.
- Residuals are weighted per case and output by 1/sqrt(n_cases n_y sum y^2), so the cost (sum of squares) is
  the Eq.-11 mean of sum |y - yhat|^2 / sum |y|^2; a hinge penalty on max Re eig(A0 + sum_i p_i A_i) at the
  given scheduling points keeps the frozen A(p) stable (with a margin).
- Jacobian: the exact derivative of the variable-projection residual (Golub-Pereyra) built from the exact
  state sensitivities of the discretised recursion (``ident.lpv.sensitivity``); the penalty rows (a few small
  eigenvalue problems, no simulation) by forward differences where the hinge is active (zero elsewhere).
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from svgpipe.ident.lpv.param import LpvParametrisation
from svgpipe.ident.lpv.sensitivity import (
    ScheduledCase,
    StackedCases,
    Trajectory,
    simulate_stacked,
    state_sensitivities,
)
from svgpipe.physics.lpv import MultiLpvModel

BLOCKS = "ABCD"


@dataclass(frozen=True)
class LpvSupport:
    """Which matrix blocks depend on which scheduling signal: ``blocks[i]`` is the subset of "ABCD" of the
    blocks A_{i+1}, B_{i+1}, C_{i+1}, D_{i+1} that are free (the others are zero); one entry per candidate
    signal, "" for a signal that does not enter."""

    blocks: tuple[str, ...]

    def __post_init__(self) -> None:
        canon = tuple("".join(b for b in BLOCKS if b in s) for s in self.blocks)
        if any(len(c) != len(s) for c, s in zip(canon, self.blocks, strict=True)):
            raise ValueError(f"support blocks must be subsets of 'ABCD' without repeats, got {self.blocks}")
        object.__setattr__(self, "blocks", canon)

    @classmethod
    def full(cls, n_p: int, blocks: str = BLOCKS) -> LpvSupport:
        return cls((blocks,) * n_p)

    @property
    def n_p(self) -> int:
        return len(self.blocks)

    def used(self) -> tuple[int, ...]:
        """Indices of the signals with at least one free block."""
        return tuple(i for i, b in enumerate(self.blocks) if b)

    def state_blocks(self) -> tuple[tuple[int, str], ...]:
        """(signal, "A" | "B") of the free state blocks, in parameter order."""
        return tuple((i, b) for i, s in enumerate(self.blocks) for b in "AB" if b in s)

    def without(self, i: int, block: str) -> LpvSupport:
        return LpvSupport(tuple(s.replace(block, "") if j == i else s for j, s in enumerate(self.blocks)))

    def with_block(self, i: int, block: str) -> LpvSupport:
        return LpvSupport(tuple(s + block if j == i else s for j, s in enumerate(self.blocks)))

    def label(self, names: Sequence[str]) -> str:
        """E.g. ``"z_K(theta_svg):ABCD h:AC"`` (signal: free blocks), ``"LTI"`` without any."""
        return " ".join(f"{names[i]}:{s}" for i, s in enumerate(self.blocks) if s) or "LTI"

    def groups(self) -> tuple[tuple[int, str], ...]:
        """Every free (signal, block) pair."""
        return tuple((i, b) for i, s in enumerate(self.blocks) for b in s)

    def n_params(self, n_states: int, n_y: int = 2) -> int:
        """Free parameters d: A0/B0 (n), each free A_i (n^2), B_i (n), C_i (n_y n), D_i (n_y), plus C0 and D0
        (n_y (n + 1))."""
        size = {"A": n_states * n_states, "B": n_states, "C": n_y * n_states, "D": n_y}
        return n_states + n_y * (n_states + 1) + sum(size[b] for _, b in self.groups())


def lstsq_tall(M: np.ndarray, b: np.ndarray) -> np.ndarray:
    """min ||M c - b|| for a tall, thin M by column-scaled normal equations plus one step of iterative
    refinement: an order of magnitude and more faster than ``np.linalg.lstsq``/QR on these tall, thin systems,
    at the same accuracy (the inner solve of the variable projection runs for every residual evaluation)."""
    scale = np.sqrt(np.einsum("ij,ij->j", M, M))
    scale[scale == 0] = 1.0
    Ms = M / scale
    G = Ms.T @ Ms
    c = np.linalg.lstsq(G, Ms.T @ b, rcond=1e-14)[0]
    c = c + np.linalg.lstsq(G, Ms.T @ (b - Ms @ c), rcond=1e-14)[0]
    return c / scale


class OutputErrorProblem:
    """Residuals and Jacobian of the output-error fit for one parametrisation and support (module docstring).

    cases: (t, P (n_t, n_p), u (n_t,), y (n_t, n_y)), P holding all n_p candidate signals of ``support``;
    p_points (k, n_p): where the frozen-stability penalty is evaluated; ``offset``: solve a constant output
    offset shared by all cases with the output matrices (module docstring).
    """

    def __init__(self, cases: Sequence[ScheduledCase], param: LpvParametrisation, support: LpvSupport,
                 p_points: np.ndarray, stability_margin: float, stability_weight: float, offset: bool = False
                 ) -> None:
        self.param = param
        self.offset = offset
        self.support = support
        self.n = param.n_states
        self.used = support.used()
        self.local = LpvSupport(tuple(support.blocks[i] for i in self.used))  # the used signals only
        cols = list(self.used)
        self.data = StackedCases.from_cases([(t, np.asarray(P, float).reshape(len(t), -1)[:, cols], u, y)
                                             for t, P, u, y in cases], len(cols))
        self.p_points = np.asarray(p_points, dtype=float).reshape(-1, support.n_p)[:, cols]
        self.margin = stability_margin
        self.stab_w = stability_weight
        self.n_y = self.data.y.shape[1]
        # per case and output weight 1/sqrt(sum y^2 * n_cases * n_y): sum of squares = mean normalized error
        n_terms = self.data.n_cases * self.n_y
        w = [1.0 / np.sqrt(np.maximum(np.sum(self.data.y[sl] ** 2, axis=0), 1e-300) * n_terms)
             for sl in self.data.case_slices()]
        self.weights = np.asarray(w)[self.data.case_index()]  # (N, n_y)
        self.state_blocks = self.local.state_blocks()
        self.n_theta = self.n + sum(self.n * self.n if b == "A" else self.n for _, b in self.state_blocks)
        self.n_evals = 0
        self.n_jacobians = 0
        self._last: tuple[bytes, Trajectory] | None = None  # the simulation at the last theta
        self._last_jacobian: tuple[bytes, np.ndarray] | None = None
        self._last_outputs: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # (x, Phi, coef)
        self._last_sensitivities: tuple[bytes, np.ndarray] | None = None
        self._last_penalty: tuple[bytes, np.ndarray] | None = None

    def simulate(self, theta: np.ndarray, generators: bool = False) -> Trajectory:
        """The stacked simulation for theta (``simulate_stacked``), reused when least_squares asks for the
        Jacobian at the point whose residuals it just evaluated."""
        key = np.asarray(theta, dtype=float).tobytes()
        if self._last is None or self._last[0] != key or (generators and self._last[1].Omega is None):
            self._last = (key, simulate_stacked(self.data, *self.state_matrices(theta), generators=generators))
        return self._last[1]

    def reparametrised(self, param: LpvParametrisation) -> OutputErrorProblem:
        """The same problem (data, weights, support) with another parametrisation of (A0, B0) and fresh
        counters."""
        if param.n_states != self.n:
            raise ValueError(f"parametrisation has {param.n_states} states, the problem {self.n}")
        new = copy.copy(self)
        new.param, new.n_evals, new.n_jacobians, new._last, new._last_jacobian = param, 0, 0, None, None
        new._last_outputs = new._last_sensitivities = new._last_penalty = None
        return new

    # ---------------------------------------------------------------------------------------- matrices
    def state_matrices(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(A0, Ap, B0, Bp) over the used signals (zero where a block is not free)."""
        n, k = self.n, self.n
        A0, B0 = self.param.a0_b0(theta[:n])
        Ap = np.zeros((len(self.used), n, n))
        Bp = np.zeros((len(self.used), n, 1))
        for i, block in self.state_blocks:
            if block == "A":
                Ap[i] = theta[k : k + n * n].reshape(n, n)
                k += n * n
            else:
                Bp[i, :, 0] = theta[k : k + n]
                k += n
        return A0, Ap, B0, Bp

    def regressors(self, x: np.ndarray) -> np.ndarray:
        """Output regressors [x, p_i x (free C_i), u, p_i u (free D_i)] and, with ``offset``, a column of ones
        last: (N, q)."""
        P, u = self.data.P, self.data.u
        cols = [x, *(P[:, i, None] * x for i, s in enumerate(self.local.blocks) if "C" in s), u,
                *(P[:, i, None] * u for i, s in enumerate(self.local.blocks) if "D" in s)]
        if self.offset:
            cols.append(np.ones((len(x), 1)))
        return np.concatenate(cols, axis=1)

    def output_offset(self, coef: np.ndarray) -> np.ndarray:
        """The constant output offset c (n_y,) of the output coefficients (zeros without ``offset``)."""
        return coef[:, -1].copy() if self.offset else np.zeros(self.n_y)

    def outputs(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(Phi (N, q), coefficients (n_y, q)) of the weighted least-squares output fit per output. The last
        result is kept for the same states array (``x`` of the kept trajectory): the Jacobian at the point whose
        residuals least_squares just evaluated, and the fit's model and offset, need the same solve. Callers
        must not modify the arrays returned."""
        if self._last_outputs is not None and self._last_outputs[0] is x:
            return self._last_outputs[1], self._last_outputs[2]
        Phi = self.regressors(x)
        coef = np.array([lstsq_tall(self.weights[:, o, None] * Phi, self.weights[:, o] * self.data.y[:, o])
                         for o in range(self.n_y)])
        self._last_outputs = (x, Phi, coef)
        return Phi, coef

    def sensitivities(self, theta: np.ndarray) -> np.ndarray:
        """S = dx/dtheta (N, n, n_theta) at theta (``state_sensitivities`` of ``simulate(theta, generators=True)``);
        the last one is kept: the backward step's group importance (``criteria.group_importance``) needs it at
        the fit's end point, where least_squares evaluated its last Jacobian. Callers must not modify it."""
        key = np.asarray(theta, dtype=float).tobytes()
        if self._last_sensitivities is not None and self._last_sensitivities[0] == key:
            return self._last_sensitivities[1]
        S = state_sensitivities(self.data, self.simulate(theta, generators=True),
                                a0_directions=self.param.a0_directions(theta), free_blocks=self.state_blocks)
        self._last_sensitivities = (key, S)
        return S

    def output_matrices(self, coef: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(C0, Cp, D0, Dp) over the used signals from the output coefficients."""
        n, m = self.n, len(self.used)
        Cp, Dp = np.zeros((m, self.n_y, n)), np.zeros((m, self.n_y, 1))
        C0, k = coef[:, :n], n
        for i, s in enumerate(self.local.blocks):
            if "C" in s:
                Cp[i], k = coef[:, k : k + n], k + n
        D0, k = coef[:, k : k + 1], k + 1
        for i, s in enumerate(self.local.blocks):
            if "D" in s:
                Dp[i], k = coef[:, k : k + 1], k + 1
        return C0, Cp, D0, Dp

    def model(self, theta: np.ndarray) -> MultiLpvModel:
        """The fitted model over all n_p candidate signals (zero blocks for the signals not used)."""
        A0, Ap, B0, Bp = self.state_matrices(theta)
        _, coef = self.outputs(self.simulate(theta).x)
        C0, Cp, D0, Dp = self.output_matrices(coef)
        n_p, cols = self.support.n_p, list(self.used)
        full = [np.zeros((n_p, *m.shape[1:])) for m in (Ap, Bp, Cp, Dp)]
        for f, m in zip(full, (Ap, Bp, Cp, Dp), strict=True):
            f[cols] = m
        return MultiLpvModel(A0, full[0], B0, full[1], C0, full[2], D0, full[3])

    # ---------------------------------------------------------------------------------------- residuals
    def penalty(self, theta: np.ndarray) -> np.ndarray:
        """stab_w * max(max Re eig(A(p)) + margin, 0) / max(max |A0|, 1) at each scheduling point. The last one
        is kept: the Jacobian at the point whose residuals were just evaluated needs it again (do not modify)."""
        key = np.asarray(theta, dtype=float).tobytes()
        if self._last_penalty is None or self._last_penalty[0] != key:
            self._last_penalty = (key, self._penalties(theta[None])[0])
        return self._last_penalty[1]

    def _penalties(self, thetas: np.ndarray, points: np.ndarray | None = None) -> np.ndarray:
        """``penalty`` for a stack of parameter vectors (r, n_theta) in one batched eigenvalue call: (r, k), or
        (r, len(points)) at the scheduling points selected by ``points`` (a boolean mask or indices)."""
        mats = [self.state_matrices(th) for th in thetas]
        A0 = np.stack([m[0] for m in mats])
        p_points = self.p_points if points is None else self.p_points[points]
        if any(b == "A" for _, b in self.state_blocks):
            Ap = np.stack([m[1] for m in mats])
            A = A0[:, None] + np.einsum("ki,riab->rkab", p_points, Ap)
            alpha = np.linalg.eigvals(A).real.max(axis=-1)
        else:
            alpha = np.repeat(np.linalg.eigvals(A0).real.max(axis=-1)[:, None], len(p_points), axis=1)
        scale = np.maximum(np.abs(A0).max(axis=(1, 2)), 1.0)
        return self.stab_w * np.maximum(alpha + self.margin, 0.0) / scale[:, None]

    def _diverged(self, x: np.ndarray) -> bool:
        return not (np.all(np.isfinite(x)) and np.max(np.abs(x), initial=0.0) < 1e8)

    def residuals(self, theta: np.ndarray) -> np.ndarray:
        """Weighted output errors (sample-major, then output) followed by the stability penalty."""
        self.n_evals += 1
        x = self.simulate(theta).x
        if self._diverged(x):
            return np.full(self.data.y.size + len(self.p_points), 1e3)
        Phi, coef = self.outputs(x)
        res = (Phi @ coef.T - self.data.y) * self.weights
        return np.concatenate([res.ravel(), self.penalty(theta)])

    def jacobian(self, theta: np.ndarray) -> np.ndarray:
        """Exact Jacobian of ``residuals`` (module docstring), (n_residuals, n_theta). The last one is kept: a
        fit continued from the point where the screening stopped starts with the Jacobian already known."""
        key = np.asarray(theta, dtype=float).tobytes()
        if self._last_jacobian is not None and self._last_jacobian[0] == key:
            return self._last_jacobian[1].copy()
        J = self._jacobian(theta)
        self._last_jacobian = (key, J.copy())
        return J

    def _jacobian(self, theta: np.ndarray) -> np.ndarray:
        self.n_jacobians += 1
        traj = self.simulate(theta, generators=True)
        x = traj.x
        J = np.zeros((self.data.y.size + len(self.p_points), self.n_theta))
        if self._diverged(x):
            return J
        S = self.sensitivities(theta)
        Phi, coef = self.outputs(x)
        C0, Cp, _, _ = self.output_matrices(coef)
        P = self.data.P
        pc = [(i, P[:, i]) for i, s in enumerate(self.local.blocks) if "C" in s]
        rows = J[: self.data.y.size].reshape(len(x), self.n_y, self.n_theta)
        for o in range(self.n_y):
            w = self.weights[:, o]
            M = w[:, None] * Phi
            r = M @ coef[o] - w * self.data.y[:, o]
            # dyhat_o/dtheta = C_o(p(t)) S(t): the output map applied to the state sensitivities
            Ceff = C0[o][None, :] + sum(p[:, None] * Cp[i, o][None, :] for i, p in pc)
            Z = w[:, None] * np.einsum("ta,taj->tj", Ceff, S)
            wr = w * r
            V = np.zeros((Phi.shape[1], self.n_theta))
            V[: self.n] = np.einsum("taj,t->aj", S, wr)
            for k, (_, p) in enumerate(pc):
                V[self.n * (k + 1) : self.n * (k + 2)] = np.einsum("taj,t->aj", S, p * wr)
            rows[:, o, :] = Z - M @ lstsq_tall_normal(M, M.T @ Z + V)
        # penalty rows by forward differences, at the points where the hinge is active (elsewhere it is flat)
        active = np.flatnonzero(self.penalty(theta) > 0)
        if len(active):
            steps = np.sqrt(np.finfo(float).eps) * np.maximum(1.0, np.abs(theta))
            pen = self._penalties(np.vstack([theta, theta + np.diag(steps)]), active)
            J[self.data.y.size + active] = ((pen[1:] - pen[0]) / steps[:, None]).T
        return J


def lstsq_tall_normal(M: np.ndarray, R: np.ndarray) -> np.ndarray:
    """(M^T M)^+ R with column scaling, for the (q, m) right-hand sides R of the Golub-Pereyra Jacobian."""
    scale = np.sqrt(np.einsum("ij,ij->j", M, M))
    scale[scale == 0] = 1.0
    Ms = M / scale
    return np.linalg.lstsq(Ms.T @ Ms, R / scale[:, None], rcond=1e-14)[0] / scale[:, None]
