"""The integrators of the coupled structural-aerodynamic ROM (equations: :mod:`svgpipe.physics.rom_equations`).

The ROM integrates a SINDYc gust-load model (Eq. 12-14, ``d/dt [dCL, dCM] = Xi Theta(x, u)``) from ZERO
initial condition at ``t = 0`` together with the structure (Eq. 1, ``mode="free"``), or with a measured
motion (``"prescribed"``), or with no motion at all (``"clamped"``). The known inputs are piecewise linear
between the samples of the uniform grid.

:func:`coupled_rom` (the fast path) advances all models and all cases together: an exact first-order-hold
discretization of the linear part per model (``scipy.linalg.expm`` of an augmented matrix, batched over
models), one batched matmul per step for all cases, and the remainder r by a trapezoidal
predictor-corrector (PECE, two evaluations per step, only when there is a remainder). Linear models are
therefore exact to round-off for piecewise-linear inputs; the remainder is second-order accurate in dt.
:func:`coupled_rom_reference` integrates the SAME equations (same interpolation of the inputs) with
``solve_ivp`` (DOP853): the accuracy reference and the naive baseline.

Loads in the outputs are ``dCL = state dCL + extra dCL`` (same for dCM); the terms ``dCL``/``dCM`` of the
gust model see the gust-model states only (the extra loads, e.g. an LPV SVG model, do not feed back
into the gust model); the extra loads do force Eq. 1.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from svgpipe.physics.indicial import KUESSNER_SEARS_SPARKS, WAGNER_JONES, IndicialFunction
from svgpipe.physics.reference import Reference
from svgpipe.physics.rom_equations import (
    N_INPUTS,
    FastRemainder,
    Plant,
    linear_part,
    outputs_from_state,
    prepare,
    rhs,
)
from svgpipe.physics.rom_types import MOTION_KEYS, OUTPUTS, CaseForcing, Mode, RomResult
from svgpipe.physics.structure import Structure

DIVERGENCE_BOUND = 1e8

def _inputs(plant: Plant, cases: Sequence[CaseForcing]) -> tuple[NDArray, float, NDArray]:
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
        raise ValueError(f"all cases must share the same dt, got {sorted(set(dts))}")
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


def _motion_outputs(plant: Plant, cases: Sequence[CaseForcing], n_models: int, n_t: int
                    ) -> dict[str, NDArray]:
    """Outputs of prescribed / clamped modes that do not depend on the model (n_models, n_cases, n_t)."""
    out = {}
    for key in MOTION_KEYS:
        arr = np.full((n_models, len(cases), n_t), np.nan)
        for i, case in enumerate(cases):
            n = len(case.t)
            arr[:, i, :n] = case.motion[key][None, :] if plant.mode == "prescribed" else 0.0
        out[key] = arr
    return out


def coupled_rom(
    terms: Sequence[str],
    coefficients: NDArray,
    cases: Sequence[CaseForcing],
    *,
    structure: Structure,
    ref: Reference,
    wagner: IndicialFunction = WAGNER_JONES,
    kuessner: IndicialFunction = KUESSNER_SEARS_SPARKS,
    mode: Mode = "free",
    nonlinear_structure: bool = True,
    outputs: Sequence[str] = OUTPUTS,
    divergence_bound: float = DIVERGENCE_BOUND,
) -> RomResult:
    """Simulate n_models gust-load models on n_cases forcings, all in one batched integration.

    terms: n_terms term names shared by all models; coefficients: (n_models, 2, n_terms) (or (2, n_terms));
    cases: forcings on uniform grids with the SAME dt (lengths may differ: padded, NaN past each end).
    mode: "free" integrates Eq. 1 coupled with the model; "prescribed" feeds the measured motion of
    each case to the model (no Eq. 1); "clamped": no motion at all.
    outputs: which RomResult fields to fill (others None) -- pass ("dCL", "dCM") to save memory for big
    batches. A (model, case) whose state becomes non-finite or exceeds ``divergence_bound`` is flagged in
    ``diverged`` (outputs NaN from then on); nothing is raised.
    """
    plant, coef = prepare(terms, coefficients, structure, ref, wagner, kuessner, mode, nonlinear_structure)
    bad_out = sorted(set(outputs) - set(OUTPUTS))
    if bad_out:
        raise ValueError(f"unknown outputs {bad_out}; known: {OUTPUTS}")
    U, dt, n_samples = _inputs(plant, cases)
    n_m, n_c, n_t, n_x = coef.shape[0], len(cases), U.shape[1], plant.n_x

    import scipy.linalg  # lazy: importing scipy.linalg costs CLI start-up on every run

    A, B = linear_part(plant, coef)
    # exact FOH discretization: expm([[A, I, 0], [0, 0, I], [0, 0, 0]] dt) per model
    G = np.zeros((3 * n_x, 3 * n_x))
    G[:n_x, n_x:2 * n_x] = np.eye(n_x)
    G[n_x:2 * n_x, 2 * n_x:] = np.eye(n_x)
    Phi = np.empty((n_m, n_x, n_x))
    Gam0 = np.empty((n_m, n_x, n_x))
    Gam1 = np.empty((n_m, n_x, n_x))
    finite = np.all(np.isfinite(A), axis=(1, 2))
    with np.errstate(all="ignore"):
        for m in range(n_m):
            if not finite[m]:
                continue
            G[:n_x, :n_x] = A[m]
            E = scipy.linalg.expm(G * dt)
            Phi[m] = E[:n_x, :n_x]
            Gam1[m] = E[:n_x, 2 * n_x:] / dt
            Gam0[m] = E[:n_x, n_x:2 * n_x] - Gam1[m]
        W = np.concatenate([Phi, Gam0 @ B, Gam1 @ B], axis=2)  # (m, n_x, n_x + 2 n_U)
    finite &= np.all(np.isfinite(W), axis=(1, 2))
    W[~finite] = 0.0
    Wt = np.ascontiguousarray(np.swapaxes(W, 1, 2))

    want = [o for o in OUTPUTS if o in outputs]
    state_outputs = {"dCL", "dCM"} if mode != "free" else set(OUTPUTS)
    store = {o: np.empty((n_m, n_c, n_t)) for o in want if o in state_outputs}  # NaN-filled in _finish
    div_step = np.full((n_m, n_c), n_t, dtype=np.int64)
    div_step[~finite, :] = 1
    need_acc = mode == "free" and ("h_ddot" in want or "theta_ddot" in want)
    remainder = FastRemainder(plant, coef) if plant.has_remainder else None
    if remainder is not None:
        rows = remainder.rows
        G0t = np.ascontiguousarray(np.swapaxes(Gam0[:, :, rows], 1, 2))  # (m, k, n_x)
        G1t = np.ascontiguousarray(np.swapaxes(Gam1[:, :, rows], 1, 2))
        G0t[~finite] = 0.0
        G1t[~finite] = 0.0
    b = ref.b

    # outputs are collected per step in (chunk, m, c) buffers and flushed as blocks into (m, c, n_t):
    # one cache-friendly transposed copy instead of a strided write per step
    chunk = 64
    bufs = {o: np.empty((chunk, n_m, n_c)) for o in store}

    def flush(n_end: int) -> None:
        k = (n_end - 1) % chunk + 1
        for o, arr in store.items():
            arr[:, :, n_end - k:n_end] = np.moveaxis(bufs[o][:k], 0, -1)

    def record(n: int, xv: NDArray, uv: NDArray, ah: NDArray | None, at: NDArray | None) -> None:
        if not store:
            return
        if need_acc and ah is None:
            _, ah, at = rhs(plant, coef, xv, uv, linear=not plant.nonlinear)
        j = n % chunk
        if "dCL" in store:
            np.add(xv[..., 4], uv[..., 2], out=bufs["dCL"][j])
        if "dCM" in store:
            np.add(xv[..., 5], uv[..., 3], out=bufs["dCM"][j])
        if mode == "free":
            for o, k, scale in (("h", 0, b), ("theta", 1, 1.0), ("h_dot", 2, b), ("theta_dot", 3, 1.0)):
                if o in store:
                    np.multiply(xv[..., k], scale, out=bufs[o][j])
            if "h_ddot" in store:
                np.multiply(ah, b, out=bufs["h_ddot"][j])
            if "theta_ddot" in store:
                bufs["theta_ddot"][j] = at
        if j == chunk - 1 or n == n_t - 1:
            flush(n + 1)

    x = np.zeros((n_m, n_c, n_x))
    bound = divergence_bound
    with np.errstate(all="ignore"):
        u_n = U[None, :, 0, :]
        ah = at = None
        if remainder is not None:
            r_n, ah, at = remainder(x, u_n)
        record(0, x, u_n, ah, at)
        buf = np.empty((n_m, n_c, n_x + 2 * N_INPUTS))
        for n in range(n_t - 1):
            u_next = U[None, :, n + 1, :]
            buf[..., :n_x] = x
            buf[..., n_x:n_x + N_INPUTS] = u_n
            buf[..., n_x + N_INPUTS:] = u_next
            x = np.matmul(buf, Wt)
            if remainder is not None:
                x += np.matmul(r_n, G0t)
                r_pred, _, _ = remainder(x + np.matmul(r_n, G1t), u_next)
                x += np.matmul(r_pred, G1t)
                r_n, ah, at = remainder(x, u_next)
            # cheap divergence check on the loads every step, on the whole state every 64 steps
            bad = ~(np.abs(x[..., 4]) <= bound) | ~(np.abs(x[..., 5]) <= bound)
            if n % 64 == 63 or n == n_t - 2:
                bad |= ~(np.abs(x) <= bound).all(axis=-1)
            if bad.any():
                newly = bad & (div_step > n + 1)
                div_step[newly] = n + 1
                x[bad] = 0.0
                if remainder is not None:
                    r_n[bad] = 0.0
            record(n + 1, x, u_next, ah, at)
            u_n = u_next

    return _finish(plant, cases, store, want, div_step, n_samples, n_m, n_t, dt)


def _finish(plant: Plant, cases: Sequence[CaseForcing], store: dict[str, NDArray], want: list[str],
            div_step: NDArray, n_samples: NDArray, n_m: int, n_t: int, dt: float) -> RomResult:
    """Arrays in ``store`` are (n_models, n_cases, n_t); NaN past each case's end / from divergence on."""
    if plant.mode != "free":
        motion = _motion_outputs(plant, cases, n_m, n_t)
        store.update({k: v for k, v in motion.items() if k in want})
    steps = np.arange(n_t)[None, None, :]
    invalid = (steps >= n_samples[None, :, None]) | (steps >= div_step[:, :, None])
    fields: dict[str, NDArray | None] = {}
    for o in OUTPUTS:
        if o in store:
            arr = store[o]
            arr[invalid] = np.nan
            fields[o] = arr
        else:
            fields[o] = None
    diverged = div_step < np.minimum(n_samples[None, :], n_t)
    return RomResult(t=np.arange(n_t) * dt, diverged=diverged, n_samples=n_samples, **fields)


def coupled_rom_reference(
    terms: Sequence[str],
    coefficients: NDArray,
    cases: Sequence[CaseForcing],
    *,
    structure: Structure,
    ref: Reference,
    wagner: IndicialFunction = WAGNER_JONES,
    kuessner: IndicialFunction = KUESSNER_SEARS_SPARKS,
    mode: Mode = "free",
    nonlinear_structure: bool = True,
    outputs: Sequence[str] = OUTPUTS,
    divergence_bound: float = DIVERGENCE_BOUND,
    rtol: float = 1e-10,
    atol: float = 1e-14,
    stack_cases: bool = False,
) -> RomResult:
    """The same ROM integrated by ``scipy.integrate.solve_ivp`` (DOP853) for ONE model.

    Inputs are interpolated linearly between the samples, exactly as in :func:`coupled_rom`, so both
    integrate the same ODE. ``stack_cases=False`` (default, the naive baseline): one solve_ivp call per
    case; ``True``: all cases stacked into one ODE (one call, same error control per component; faster
    for tests because the cases share the grid and so the input kinks). Returns n_models = 1.
    """
    from scipy.integrate import solve_ivp  # lazy: scipy.integrate costs CLI start-up on every run

    plant, coef = prepare(terms, coefficients, structure, ref, wagner, kuessner, mode, nonlinear_structure)
    if coef.shape[0] != 1:
        raise ValueError("coupled_rom_reference simulates one model")
    U, dt, n_samples = _inputs(plant, cases)
    n_c, n_t, n_x = len(cases), U.shape[1], plant.n_x
    want = [o for o in OUTPUTS if o in outputs]
    state_outputs = {"dCL", "dCM"} if mode != "free" else set(OUTPUTS)
    store = {o: np.full((1, n_c, n_t), np.nan) for o in want if o in state_outputs}
    div_step = np.full((1, n_c), n_t, dtype=np.int64)
    groups = [list(range(n_c))] if stack_cases else [[i] for i in range(n_c)]
    for group in groups:
        n = int(n_samples[group].max())
        Ug = U[group, :n]  # (g, n, n_U)

        def u_at(t: float, Ug: NDArray = Ug, n: int = n) -> NDArray:
            pos = min(max(t / dt, 0.0), n - 1.0)
            k = min(int(pos), n - 2)
            frac = pos - k
            return Ug[:, k] + frac * (Ug[:, k + 1] - Ug[:, k])

        def fun(t: float, y: NDArray, u_at=u_at, g: int = len(group)) -> NDArray:
            dx, _, _ = rhs(plant, coef, y.reshape(1, g, n_x), u_at(t)[None], linear=False)
            return dx.ravel()

        def blowup(t: float, y: NDArray) -> float:
            return divergence_bound - np.max(np.abs(y))

        blowup.terminal = True  # type: ignore[attr-defined]
        t_eval = np.arange(n) * dt
        with np.errstate(all="ignore"):
            sol = solve_ivp(fun, (0.0, t_eval[-1]), np.zeros(len(group) * n_x), method="DOP853",
                            t_eval=t_eval, rtol=rtol, atol=atol, events=blowup)
        ys = sol.y.T.reshape(-1, len(group), n_x)  # (m, g, n_x)
        m = ys.shape[0]
        finite = np.all(np.isfinite(ys), axis=(1, 2))
        if not finite.all():
            m = int(np.argmin(finite))
        for j, i in enumerate(group):
            ni = int(n_samples[i])
            if m < ni:
                div_step[0, i] = m
            mi = min(m, ni)
            xs = ys[None, :mi, j]
            us = U[i, :mi][None]
            _, ah, at = rhs(plant, coef, xs, us, linear=False)
            vals = outputs_from_state(plant, xs, us, ah, at)
            for o, arr in store.items():
                arr[0, i, :mi] = vals[o][0]
    return _finish(plant, cases, store, want, div_step, n_samples, 1, n_t, dt)
