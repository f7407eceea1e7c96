"""The exact response of the LINEAR part of the coupled ROM, for many models at once (a cheap screen).

The linear part (:func:`~svgpipe.physics.rom_equations.linear_part`: Eq. 1 linearized at theta = 0, the
linear library terms, the Wagner/Kuessner filters; nonlinear library terms dropped) is
``dx/dt = A_m x + B_m u(t)`` with u piecewise linear between the samples. Its exact first-order-hold step
(:func:`~svgpipe.physics.rom_stepping.foh_system`) is restricted to the input channels in use (the gust
channels, say)::

    x_{n+1} = [Phi, Gam0 B_k, Gam1 B_k] [x_n; u_n,k; u_{n+1},k]

one product per model and step of (n_x + 2k) columns instead of n_x + 20, without the nonlinear remainder
and its two evaluations per step of :func:`~svgpipe.physics.rom.coupled_rom`, and only the loads are kept.
The two agree to round-off, not bit for bit (the sums run over fewer zero terms); analytic gusts are integrated
exactly in both (:mod:`svgpipe.physics.rom_gust`). Divergence is flagged
as there (a load beyond the bound at any sample, the whole state every 64 steps); a model whose cases have
all diverged leaves the batch.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from svgpipe.physics.rom_equations import N_INPUTS, linear_part, load_matrices, prepare
from svgpipe.physics.rom_gust import gust_increments, hold_inputs
from svgpipe.physics.rom_stepping import BLOCK, DIVERGENCE_BOUND, finish_result, foh_system, rom_inputs
from svgpipe.physics.rom_types import CaseForcing, CoupledRom, RomResult
from svgpipe.physics.terms import Term, parse_term


def linear_rom_response(
    terms: Sequence[str],
    coefficients: NDArray,
    cases: Sequence[CaseForcing],
    rom: CoupledRom | None = None,
    *,
    divergence_bound: float = DIVERGENCE_BOUND,
    **rom_fields: Any,
) -> RomResult:
    """dCL, dCM of the linear part of the coupled ROM of every model on every case (module docstring).

    Same arguments and result layout as :func:`~svgpipe.physics.rom.coupled_rom` (outputs other than dCL and
    dCM are None): (n_models, n_cases, n_t), NaN past each case's end and from a divergence on. The linear
    part of Eq. 1 is used whatever ``rom.nonlinear_structure`` says.
    """
    rom = CoupledRom.of(rom, **rom_fields)
    ref = rom.ref
    parsed = [t if isinstance(t, Term) else parse_term(t) for t in terms]
    coef_all = np.asarray(coefficients, dtype=float)
    coef_all = coef_all[None] if coef_all.ndim == 2 else coef_all
    keep = [j for j, t in enumerate(parsed) if not (t.factors and not t.is_linear)]  # linear terms and bias
    plant, coef = prepare([parsed[j] for j in keep], coef_all[..., keep], rom.structure, ref, rom.wagner,
                          rom.kuessner, rom.mode, False)
    U, dt, n_samples = rom_inputs(plant, cases)
    n_m, n_c, n_t, n_x = coef.shape[0], U.shape[0], U.shape[1], plant.n_x
    A, B = linear_part(plant, coef)
    foh = foh_system(A, B, dt)
    # the loads: the states dCL, dCM, or with apparent-mass terms x Cx + u Du (feed-through of the accelerations)
    Cx, Du = load_matrices(plant, coef) if plant.apparent_mass else (None, None)
    gusts = gust_increments(A, B, cases, dt, ref.u_inf, n_t)  # analytic gusts: exact (rom_gust)
    U0, U = U, hold_inputs(U, cases)  # U0: the samples (the loads' feed-through), U: the hold's inputs
    ch = [j for j in range(N_INPUTS) if np.any(U[:, :, j] != 0) and np.any(B[:, :, j] != 0)]
    rows = list(range(n_x)) + [n_x + j for j in ch] + [n_x + N_INPUTS + j for j in ch]
    Wt = np.ascontiguousarray(foh.Wt[:, rows])  # (m, n_x + 2k, n_x): [Phi, Gam0 B, Gam1 B] on the used inputs
    Uc = U[:, :, ch]
    steps_u = np.ascontiguousarray(np.concatenate([Uc[:, :-1], Uc[:, 1:]], axis=-1).swapaxes(0, 1))  # (n_t-1, c, 2k)
    out = {o: np.empty((n_m, n_c, n_t)) for o in ("dCL", "dCM")}
    div_step = np.full((n_m, n_c), n_t, dtype=np.int64)
    div_step[~foh.finite] = 1
    alive = np.flatnonzero(foh.finite)
    cur = np.zeros((len(alive), n_c, len(rows)))  # [x_n, u_n, u_{n+1}]
    with np.errstate(all="ignore"):
        for s0 in range(1, n_t, BLOCK):
            if len(alive) == 0:
                break
            s1 = min(s0 + BLOCK, n_t)
            W_a, nxt, L = Wt[alive], np.empty_like(cur), s1 - s0
            Y = np.empty((L, len(alive), n_c, 2))
            for j in range(L):
                cur[..., n_x:] = steps_u[s0 + j - 1]
                np.matmul(cur, W_a, out=nxt[..., :n_x])
                if gusts is not None and (q := gusts.at(s0 + j - 1, alive)) is not None:
                    nxt[..., :n_x] += q
                if Cx is None:
                    Y[j] = nxt[..., 4:6]
                else:
                    np.matmul(nxt[..., :n_x], Cx[alive], out=Y[j])
                cur, nxt = nxt, cur
            bad = ~(np.abs(Y) <= divergence_bound).all(axis=-1)  # the loads at every sample: (L, m, c)
            bad[-1] |= ~(np.abs(cur[..., :n_x]) <= divergence_bound).all(axis=-1)  # the state at the block's end
            if bad.any():
                first = np.where(bad.any(axis=0), np.argmax(bad, axis=0), L)
                hit = first < L
                _mark(div_step, alive, hit, s0 + first)
                cur[hit] = 0.0
            for k, o in enumerate(("dCL", "dCM")):
                out[o][alive, :, s0:s1] = np.moveaxis(Y[..., k], 0, -1) + U[None, :, s0:s1, 2 + k]
                if Du is not None:
                    out[o][alive, :, s0:s1] += np.matmul(U0[None, :, s0:s1], Du[alive][:, None, :, k:k + 1])[..., 0]
            live = ~np.all(div_step[alive] < s1, axis=1)
            if not live.all():
                alive, cur = alive[live], np.ascontiguousarray(cur[live])
    for k, o in enumerate(("dCL", "dCM")):
        out[o][:, :, 0] = U[None, :, 0, 2 + k] + (0.0 if Du is None else np.matmul(U0[:, 0], Du[:, :, k].T).T)
    return finish_result(plant, cases, out, ["dCL", "dCM"], div_step, n_samples, n_m, n_t, dt)


def _mark(div_step: NDArray, alive: NDArray, bad: NDArray[np.bool_], step: int | NDArray) -> None:
    """Record the first divergence step of the (alive model, case) pairs in ``bad``."""
    sub = div_step[alive]
    steps = np.broadcast_to(step, sub.shape)
    newly = bad & (sub > steps)
    sub[newly] = steps[newly]
    div_step[alive] = sub


__all__ = ["linear_rom_response"]
