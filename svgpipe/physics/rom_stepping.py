"""The stepping engine of the coupled ROM: exact first-order-hold (FOH) steps of the linear part, batched over
models and cases, and a trapezoidal predictor-corrector (PECE) for the nonlinear remainder.

For ``dx/dt = A_m x + B_m u(t) + r(x, u)`` (:mod:`svgpipe.physics.rom_equations`) on a uniform grid of step
dt, with u linear between the samples::

    x_{n+1} = Phi x_n + Gam0 B u_n + Gam1 B u_{n+1} + Gam0 r_n + Gam1 r~_{n+1}

with ``Phi = exp(A dt)``, ``Gam0 + Gam1 = int_0^dt exp(A s) ds``, ``Gam1 = (1/dt) int_0^dt exp(A s) (dt - s) ds``
(one ``scipy.linalg.expm`` of an augmented matrix per model) and r~_{n+1} the remainder at the predicted
state. A (model, case) whose state becomes non-finite or exceeds the divergence bound is flagged (its state is
reset to zero and its outputs become NaN from that step on). Models can leave the batch at the end of an
output block: those whose cases have all diverged, and those an ``on_block`` callback drops (e.g. a model
that can no longer win a model selection); every other model's arithmetic is the same whatever the batch,
so results do not depend on which models are simulated together.

Units: t and dt in s; states and inputs as documented in :mod:`svgpipe.physics.rom_equations`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from svgpipe.physics.discretize import foh
from svgpipe.physics.rom_equations import N_INPUTS, FastRemainder, Plant, gust_loads, rhs
from svgpipe.physics.rom_gust import GustIncrements
from svgpipe.physics.rom_types import MOTION_KEYS, OUTPUTS, CaseForcing, RomResult

DIVERGENCE_BOUND = 1e8
BLOCK = 64
"""Steps per output block: outputs are flushed, and models may leave the batch, every BLOCK steps."""

BlockCallback = Callable[[int, int, NDArray[np.int64], dict[str, NDArray[np.float64]]], "NDArray[np.bool_] | None"]
"""``on_block(n_start, n_end, models, block) -> keep``: called after samples ``n_start..n_end-1`` are known;
``models`` are the indices of the models still in the batch, ``block[o]`` (len(models), n_cases,
n_end - n_start) their outputs (NaN where a case has ended or diverged). Return a bool mask over ``models``
(False: stop simulating that model; its outputs become NaN from n_end on) or None to keep all."""


def rom_inputs(plant: Plant, cases: Sequence[CaseForcing]) -> tuple[NDArray, float, NDArray]:
    """(U (c, n_t, n_U) zero-padded, dt, n_samples) after checking the grids."""
    if len(cases) == 0:
        raise ValueError("no cases given")
    dts = []
    for i, case in enumerate(cases):
        d = np.diff(case.t)
        if abs(case.t[0]) > 1e-12 * max(1.0, abs(case.t[-1])):
            raise ValueError(f"case {i}: t[0] must be 0 (the ROM starts there), got {case.t[0]}")
        if np.any(d <= 0) or np.max(np.abs(d - d.mean())) > 1e-9 * d.mean():
            raise ValueError(f"case {i}: t must be uniform")
        dts.append((case.t[-1] - case.t[0]) / (len(case.t) - 1))
    dt = float(dts[0])
    if any(abs(d - dt) > 1e-9 * dt for d in dts):
        raise ValueError(f"all cases must share the same dt, got [{', '.join(f'{d:g}' for d in sorted(set(dts)))}]")
    n_samples = np.array([len(c.t) for c in cases], dtype=np.int64)
    U = np.zeros((len(cases), int(n_samples.max()), N_INPUTS))
    u_inf, b = plant.ref.u_inf, plant.ref.b
    for i, case in enumerate(cases):
        n = n_samples[i]
        U[i, :n, 0] = case.u_g / u_inf
        U[i, :n, 1] = case.u_g_dot / u_inf
        if case.extra_loads is not None:
            U[i, :n, 2:4] = case.extra_loads
        if plant.mode == "prescribed":
            if case.motion is None or any(k not in case.motion for k in MOTION_KEYS):
                raise ValueError(f"case {i}: mode='prescribed' needs motion with keys {MOTION_KEYS}")
            m = case.motion
            U[i, :n, 4] = m["theta"]
            U[i, :n, 5] = m["theta_dot"]
            U[i, :n, 6] = m["h_dot"] / b
            U[i, :n, 7] = m["h_ddot"] / b
            U[i, :n, 8] = m["theta_ddot"]
        U[i, :n, 9] = 1.0
    return U, dt, n_samples


@dataclass(frozen=True)
class FohSystem:
    """The exact FOH step of each model's linear part (see the module docstring).

    Wt: (m, n_x + 2 n_U, n_x), the transposed ``[Phi, Gam0 B, Gam1 B]``; Gam0, Gam1: (m, n_x, n_x);
    finite: (m,) False where A, B or the exponential is not finite (such a model diverges at step 1).
    """

    Wt: NDArray[np.float64]
    Gam0: NDArray[np.float64]
    Gam1: NDArray[np.float64]
    finite: NDArray[np.bool_]


def foh_system(A: NDArray, B: NDArray, dt: float) -> FohSystem:
    """Exact FOH discretization per model (:func:`svgpipe.physics.discretize.foh` with B = I, then times B)."""
    n_m, n_x = A.shape[0], A.shape[1]
    eye = np.eye(n_x)
    Phi = np.empty((n_m, n_x, n_x))
    Gam0 = np.empty((n_m, n_x, n_x))
    Gam1 = np.empty((n_m, n_x, n_x))
    finite = np.all(np.isfinite(A), axis=(1, 2)) & np.all(np.isfinite(B), axis=(1, 2))
    with np.errstate(all="ignore"):
        for m in range(n_m):
            if finite[m]:
                Phi[m], Gam0[m], Gam1[m] = foh(A[m], eye, dt)  # the FOH of x' = A x + u, per model
        W = np.concatenate([Phi, Gam0 @ B, Gam1 @ B], axis=2)  # (m, n_x, n_x + 2 n_U)
    finite &= np.all(np.isfinite(W), axis=(1, 2))
    W[~finite] = 0.0
    Gam0[~finite] = 0.0
    Gam1[~finite] = 0.0
    return FohSystem(np.ascontiguousarray(np.swapaxes(W, 1, 2)), Gam0, Gam1, finite)


class _Batch:
    """The per-model arrays of the models still being simulated (subset when models leave)."""

    def __init__(self, plant: Plant, coef: NDArray, foh: FohSystem, remainder: FastRemainder | None) -> None:
        self.plant, self.coef = plant, coef
        self.idx = np.arange(coef.shape[0])
        self.Wt = foh.Wt
        self.remainder = remainder
        if remainder is not None:
            rows = remainder.rows
            self.G0t = np.ascontiguousarray(np.swapaxes(foh.Gam0[:, :, rows], 1, 2))  # (m, k, n_x)
            self.G1t = np.ascontiguousarray(np.swapaxes(foh.Gam1[:, :, rows], 1, 2))

    def keep(self, mask: NDArray[np.bool_]) -> None:
        self.idx = self.idx[mask]
        self.coef = self.coef[mask]
        self.Wt = np.ascontiguousarray(self.Wt[mask])
        if self.remainder is not None:
            self.G0t = np.ascontiguousarray(self.G0t[mask])
            self.G1t = np.ascontiguousarray(self.G1t[mask])
            self.remainder = FastRemainder(self.plant, self.coef)


@dataclass
class Integration:
    """What :func:`integrate_foh` returns: outputs (n_models, n_cases, n_t) for the stored names (values past
    each model's stop step are unset), the step of divergence per (model, case) (n_t: never) and the step
    from which each model was no longer simulated (n_t: simulated to the end)."""

    store: dict[str, NDArray[np.float64]]
    div_step: NDArray[np.int64]
    stop_step: NDArray[np.int64]


def integrate_foh(plant: Plant, coef: NDArray, foh: FohSystem, U: NDArray, n_samples: NDArray, *,
                  store_names: Sequence[str], need_acc: bool, bound: float = DIVERGENCE_BOUND,
                  on_block: BlockCallback | None = None, forcing: GustIncrements | None = None,
                  U_hold: NDArray | None = None) -> Integration:
    """Step all models on all cases (the loop of the module docstring).

    ``store_names``: outputs to keep (OUTPUTS names the mode provides); ``need_acc``: h_ddot/theta_ddot among
    them (mode free); ``forcing``: exact increments of analytic gusts added to each step
    (:mod:`svgpipe.physics.rom_gust`), with ``U_hold`` the inputs of the first-order hold (their gust channels
    zero for those cases); the remainder and the outputs always see U.
    """
    Uh = U if U_hold is None else U_hold
    n_m, n_c, n_t, n_x = coef.shape[0], U.shape[0], U.shape[1], plant.n_x
    mode, b = plant.mode, plant.ref.b
    store = {o: np.empty((n_m, n_c, n_t)) for o in store_names}
    div_step = np.full((n_m, n_c), n_t, dtype=np.int64)
    div_step[~foh.finite, :] = 1
    stop_step = np.full(n_m, n_t, dtype=np.int64)
    batch = _Batch(plant, coef, foh, FastRemainder(plant, coef) if plant.has_remainder else None)
    ends = np.minimum(n_samples, n_t)
    bufs = {o: np.empty((BLOCK, n_m, n_c)) for o in store}

    def record(n: int, xv: NDArray, uv: NDArray, ah: NDArray | None, at: NDArray | None) -> None:
        if not store:
            return
        if need_acc and ah is None:
            _, ah, at = rhs(plant, batch.coef, xv, uv, linear=not plant.nonlinear)
        j, mm = n % BLOCK, len(batch.idx)
        dl, dm = (gust_loads(plant, batch.coef, xv, uv, linear=not plant.nonlinear) if plant.apparent_mass
                  else (xv[..., 4], xv[..., 5]))  # the apparent mass: a feed-through of the accelerations
        if "dCL" in store:
            np.add(dl, uv[..., 2], out=bufs["dCL"][j, :mm])
        if "dCM" in store:
            np.add(dm, uv[..., 3], out=bufs["dCM"][j, :mm])
        if mode == "free":
            for o, k, scale in (("h", 0, b), ("theta", 1, 1.0), ("h_dot", 2, b), ("theta_dot", 3, 1.0)):
                if o in store:
                    np.multiply(xv[..., k], scale, out=bufs[o][j, :mm])
            if "h_ddot" in store:
                np.multiply(ah, b, out=bufs["h_ddot"][j, :mm])
            if "theta_ddot" in store:
                bufs["theta_ddot"][j, :mm] = at

    def flush(n_end: int) -> NDArray[np.bool_] | None:
        """Write the block ending at sample n_end; returns the mask of models that stay (or None)."""
        k = (n_end - 1) % BLOCK + 1
        idx = batch.idx
        whole = len(idx) == n_m
        for o, arr in store.items():
            if whole:
                arr[:, :, n_end - k:n_end] = np.moveaxis(bufs[o][:k], 0, -1)
            else:
                arr[idx, :, n_end - k:n_end] = np.moveaxis(bufs[o][:k, :len(idx)], 0, -1)
        keep = ~np.all(div_step[idx] < n_end, axis=1)  # every case diverged: nothing left to simulate
        if on_block is not None and n_end < n_t:
            steps = np.arange(n_end - k, n_end)[None, None, :]
            invalid = (steps >= ends[None, :, None]) | (steps >= div_step[idx][:, :, None])
            block = {}
            for o in store:
                vals = store[o][idx, :, n_end - k:n_end]
                vals[invalid] = np.nan
                block[o] = vals
            wanted = on_block(n_end - k, n_end, idx, block)
            if wanted is not None:
                keep &= np.asarray(wanted, dtype=bool)
        return None if keep.all() else keep

    x = np.zeros((n_m, n_c, n_x))
    with np.errstate(all="ignore"):
        u_n = U[None, :, 0, :]
        ah = at = r_n = None
        if batch.remainder is not None:
            r_n, ah, at = batch.remainder(x, u_n)
        record(0, x, u_n, ah, at)
        buf = np.empty((n_m, n_c, n_x + 2 * N_INPUTS))
        for n in range(n_t - 1):
            u_next = U[None, :, n + 1, :]
            buf[..., :n_x] = x
            buf[..., n_x:n_x + N_INPUTS] = Uh[None, :, n, :]
            buf[..., n_x + N_INPUTS:] = Uh[None, :, n + 1, :]
            x = np.matmul(buf, batch.Wt)
            if forcing is not None and (q := forcing.at(n, batch.idx if len(batch.idx) < n_m else None)) is not None:
                x += q
            if batch.remainder is not None:
                x += np.matmul(r_n, batch.G0t)
                r_pred, _, _ = batch.remainder(x + np.matmul(r_n, batch.G1t), u_next)
                x += np.matmul(r_pred, batch.G1t)
                r_n, ah, at = batch.remainder(x, u_next)
            # cheap divergence check on the loads every step, on the whole state every 64 steps
            bad = ~(np.abs(x[..., 4]) <= bound) | ~(np.abs(x[..., 5]) <= bound)
            if n % 64 == 63 or n == n_t - 2:
                bad |= ~(np.abs(x) <= bound).all(axis=-1)
            if bad.any():
                rows = batch.idx
                newly = bad & (div_step[rows] > n + 1)
                sub = div_step[rows]
                sub[newly] = n + 1
                div_step[rows] = sub
                x[bad] = 0.0
                if r_n is not None:
                    r_n[bad] = 0.0
            record(n + 1, x, u_next, ah, at)
            u_n = u_next
            if (n + 1) % BLOCK == BLOCK - 1 or n + 1 == n_t - 1:
                keep = flush(n + 2)
                if keep is not None:
                    stop_step[batch.idx[~keep]] = n + 2
                    batch.keep(keep)
                    if len(batch.idx) == 0:
                        break
                    x, buf = np.ascontiguousarray(x[keep]), np.empty((len(batch.idx), n_c, buf.shape[-1]))
                    if r_n is not None:
                        r_n = np.ascontiguousarray(r_n[keep])
    if n_t == 1:
        flush(1)
    return Integration(store, div_step, stop_step)


def motion_outputs(plant: Plant, cases: Sequence[CaseForcing], n_models: int, n_t: int,
                   keys: Sequence[str] = MOTION_KEYS) -> dict[str, NDArray]:
    """Outputs ``keys`` of prescribed / clamped modes, which do not depend on the model (n_models, n_cases, n_t)."""
    out = {}
    for key in keys:
        arr = np.full((n_models, len(cases), n_t), np.nan)
        for i, case in enumerate(cases):
            n = len(case.t)
            arr[:, i, :n] = case.motion[key][None, :] if plant.mode == "prescribed" else 0.0
        out[key] = arr
    return out


def finish_result(plant: Plant, cases: Sequence[CaseForcing], store: dict[str, NDArray], want: list[str],
                  div_step: NDArray, n_samples: NDArray, n_m: int, n_t: int, dt: float,
                  stop_step: NDArray | None = None) -> RomResult:
    """Arrays in ``store`` are (n_models, n_cases, n_t); NaN past each case's end / from divergence on / from
    the step a model stopped being simulated (``stop_step``, (n_models,))."""
    if plant.mode != "free":
        store.update(motion_outputs(plant, cases, n_m, n_t, [k for k in MOTION_KEYS if k in want]))
    steps = np.arange(n_t)[None, None, :]
    invalid = (steps >= n_samples[None, :, None]) | (steps >= div_step[:, :, None])
    if stop_step is not None:
        invalid |= steps >= stop_step[:, None, None]
    fields: dict[str, NDArray | None] = {}
    for o in OUTPUTS:
        if o in store:
            arr = store[o]
            arr[invalid] = np.nan
            fields[o] = arr
        else:
            fields[o] = None
    diverged = div_step < np.minimum(n_samples[None, :], n_t)
    stopped = None if stop_step is None else stop_step.copy()
    return RomResult(t=np.arange(n_t) * dt, diverged=diverged, n_samples=n_samples, stopped_at=stopped, **fields)
