"""The integrators of the coupled structural-aerodynamic ROM (equations: :mod:`svgpipe.physics.rom_equations`).

The ROM integrates a SINDYc gust-load model (Eq. 12-14, ``d/dt [dCL, dCM] = Xi Theta(x, u)``) from ZERO
initial condition at ``t = 0`` together with the structure (Eq. 1, ``mode="free"``), or with a measured
motion (``"prescribed"``), or with no motion at all (``"clamped"``). The known inputs are piecewise linear
between the samples of the uniform grid, except a gust given analytically (``CaseForcing.gust``), which is
integrated exactly (:mod:`svgpipe.physics.rom_gust`).

:func:`coupled_rom` (the fast path) advances all models and all cases together
(:mod:`svgpipe.physics.rom_stepping`): an exact first-order-hold discretization of the linear part per model
(``scipy.linalg.expm`` of an augmented matrix), one batched matmul per step for all cases, and the remainder r
by a trapezoidal predictor-corrector (PECE, two evaluations per step, only when there is a remainder). Linear
models are therefore exact to round-off; the remainder is second-order accurate in dt (2e-10 of the peak at
dt = 1 ms for Eq. 14 with the nonlinear Eq. 1). Models leave the batch when all their cases diverged or when
the caller's ``on_block`` drops them, without changing the others' results. :func:`coupled_rom_reference`
integrates the SAME equations (same interpolation of the sampled inputs, the analytic gust evaluated at every
stage) with ``solve_ivp`` (DOP853): the accuracy reference and the naive baseline. The linear part alone, for
screening many models: :func:`svgpipe.physics.rom_linear.linear_rom_response`.

Loads in the outputs are ``dCL = state dCL + extra dCL`` (same for dCM); the terms ``dCL``/``dCM`` of the
gust model see the gust-model states only (the extra loads, e.g. an LPV SVG model, do not feed back
into the gust model); the extra loads do force Eq. 1.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from svgpipe.physics.rom_equations import Plant, linear_part, outputs_from_state, prepare, rhs
from svgpipe.physics.rom_gust import gust_increments, hold_inputs
from svgpipe.physics.rom_stepping import (
    DIVERGENCE_BOUND,
    BlockCallback,
    finish_result,
    foh_system,
    integrate_foh,
    rom_inputs,
)
from svgpipe.physics.rom_types import OUTPUTS, CaseForcing, CoupledRom, Mode, RomResult
from svgpipe.physics.terms import Term, parse_term


def coupled_rom(
    terms: Sequence[str],
    coefficients: NDArray,
    cases: Sequence[CaseForcing],
    rom: CoupledRom | None = None,
    *,
    outputs: Sequence[str] = OUTPUTS,
    divergence_bound: float = DIVERGENCE_BOUND,
    on_block: BlockCallback | None = None,
    **rom_fields: Any,
) -> RomResult:
    """Simulate n_models gust-load models on n_cases forcings, all in one batched integration.

    Parameters
    ----------
    terms : sequence of str
        n_terms term names shared by all models (:mod:`svgpipe.physics.terms`).
    coefficients : array_like, (n_models, 2, n_terms) or (2, n_terms)
        Rows: the dCL' and dCM' equations (1/s per unit of each term).
    cases : sequence of CaseForcing
        Forcings on uniform grids with the SAME dt (lengths may differ: padded, NaN past each end).
    rom : CoupledRom, optional
        The ROM (:class:`~svgpipe.physics.rom_types.CoupledRom`: structure, reference, indicial functions,
        mode: ``"free"`` integrates Eq. 1 coupled with the model, ``"prescribed"`` feeds the measured motion of
        each case to the model (no Eq. 1), ``"clamped"`` no motion at all); or its fields as keywords
        (``structure=..., ref=..., mode=...``), which also override those of ``rom``.
    outputs : sequence of str
        Which RomResult fields to fill (others None): ("dCL", "dCM") saves memory for big batches.
    divergence_bound : float
        A (model, case) whose state becomes non-finite or exceeds it is flagged in ``diverged`` (outputs NaN
        from then on); nothing is raised. A model whose cases have all diverged leaves the batch.
    on_block : BlockCallback, optional
        May drop models every 64 steps (``RomResult.stopped_at``; see
        :data:`~svgpipe.physics.rom_stepping.BlockCallback`). Neither changes the results of the models that
        stay.

    Returns
    -------
    RomResult
        Each output (n_models, n_cases, n_t): dCL, dCM (-), h (m, up), theta (rad, nose-up) and their rates.

    Example
    -------
    A first-order lift lag driven by the Kuessner-filtered gust, on the free paper wing:

    >>> import numpy as np
    >>> from svgpipe.physics.gust import gust_1cos
    >>> from svgpipe.physics.reference import Reference
    >>> from svgpipe.physics.rom_types import CaseForcing, CoupledRom
    >>> from svgpipe.physics.structure import PAPER_STRUCTURE
    >>> ref = Reference(chord=3.54, span=0.708, u_inf=70.0, rho=1.225)
    >>> t = np.arange(0.0, 0.5, 1e-3)
    >>> u_g, u_g_dot = gust_1cos(t, amplitude=1.0, H=10.0, t0=0.05, ref=ref)
    >>> coef = np.array([[-20.0, 0.0, 20.0], [0.0, -20.0, 0.0]])  # dCL' = 20 (z_K(u_g / u_inf)' ... - dCL)
    >>> res = coupled_rom(("dCL", "dCM", "zK_dot_ug_uinf"), coef, [CaseForcing(t=t, u_g=u_g, u_g_dot=u_g_dot)],
    ...                   CoupledRom(PAPER_STRUCTURE, ref))
    >>> res.dCL.shape, bool(res.diverged.any()), bool(np.nanmax(res.dCL) > 0)
    ((1, 1, 500), False, True)
    """
    rom = CoupledRom.of(rom, **rom_fields)
    ref, mode = rom.ref, rom.mode
    plant, coef = prepare(terms, coefficients, rom.structure, ref, rom.wagner, rom.kuessner, mode,
                          rom.nonlinear_structure)
    bad_out = sorted(set(outputs) - set(OUTPUTS))
    if bad_out:
        raise ValueError(f"unknown outputs {bad_out}; known: {OUTPUTS}")
    U, dt, n_samples = rom_inputs(plant, cases)
    n_m, n_t = coef.shape[0], U.shape[1]
    A, B = linear_part(plant, coef)
    foh = foh_system(A, B, dt)
    want = [o for o in OUTPUTS if o in outputs]
    state_outputs = {"dCL", "dCM"} if mode != "free" else set(OUTPUTS)
    run = integrate_foh(plant, coef, foh, U, n_samples, store_names=[o for o in want if o in state_outputs],
                        need_acc=mode == "free" and ("h_ddot" in want or "theta_ddot" in want),
                        bound=divergence_bound, on_block=on_block,
                        forcing=gust_increments(A, B, cases, dt, ref.u_inf, n_t), U_hold=hold_inputs(U, cases))
    return finish_result(plant, cases, run.store, want, run.div_step, n_samples, n_m, n_t, dt, run.stop_step)


def samples_at_rest(terms: Sequence[str], coefficients: NDArray, cases: Sequence[CaseForcing], *,
                    mode: Mode = "free") -> NDArray[np.int64]:
    """(n_models, n_cases): how many leading samples of each simulation are exactly zero whatever the model.

    From zero initial condition the ROM stays exactly at rest (dCL = dCM = 0, no motion) until the first
    sample at which a known input is non-zero: the gust, the extra loads, the prescribed motion, or the bias
    term "1" of a model with a non-zero bias coefficient (which acts from t = 0). With the first-order hold,
    sample n depends on the inputs up to sample n, so samples 0 .. n0 - 1 are zero for n0 the index of the
    first non-zero input. (The Eq. 1 nonlinearity and the nonlinear library terms vanish at rest.)
    """
    parsed = [t if isinstance(t, Term) else parse_term(t) for t in terms]
    coef = np.asarray(coefficients, dtype=float)
    coef = coef[None] if coef.ndim == 2 else coef
    bias = np.zeros(coef.shape[0], dtype=bool)
    for j, term in enumerate(parsed):
        if not term.factors:
            bias |= np.any(coef[:, :, j] != 0, axis=1)
    first = np.empty(len(cases), dtype=np.int64)
    for i, case in enumerate(cases):
        active = (case.u_g != 0) | (case.u_g_dot != 0)
        if case.extra_loads is not None:
            active |= np.any(case.extra_loads != 0, axis=1)
        if mode == "prescribed" and case.motion is not None:
            for v in case.motion.values():
                active |= v != 0
        nz = np.flatnonzero(active)
        first[i] = nz[0] if len(nz) else len(case.t)
    return np.where(bias[:, None], 0, first[None, :])


def coupled_rom_reference(
    terms: Sequence[str],
    coefficients: NDArray,
    cases: Sequence[CaseForcing],
    rom: CoupledRom | None = None,
    *,
    outputs: Sequence[str] = OUTPUTS,
    divergence_bound: float = DIVERGENCE_BOUND,
    rtol: float = 1e-10,
    atol: float = 1e-14,
    stack_cases: bool = False,
    **rom_fields: Any,
) -> RomResult:
    """The same ROM integrated by ``scipy.integrate.solve_ivp`` (DOP853) for ONE model.

    Inputs are interpolated linearly between the samples, exactly as in :func:`coupled_rom`, so both
    integrate the same ODE; a case with an analytic gust (``CaseForcing.gust``) gets u_g, u_g' from the gust
    function itself at every solver stage, the integration split at the gust's start and end (where u_g''
    jumps). ``stack_cases=False`` (default, the naive baseline): one solve_ivp call per case; ``True``: all
    cases stacked into one ODE (one call, same error control per component; faster for tests because the
    cases share the grid and so the input kinks). Returns n_models = 1. ``rom`` and its fields as in
    :func:`coupled_rom`.
    """
    rom = CoupledRom.of(rom, **rom_fields)
    mode = rom.mode
    plant, coef = prepare(terms, coefficients, rom.structure, rom.ref, rom.wagner, rom.kuessner, mode,
                          rom.nonlinear_structure)
    if coef.shape[0] != 1:
        raise ValueError("coupled_rom_reference simulates one model")
    U, dt, n_samples = rom_inputs(plant, cases)
    n_c, n_t = len(cases), U.shape[1]
    want = [o for o in OUTPUTS if o in outputs]
    state_outputs = {"dCL", "dCM"} if mode != "free" else set(OUTPUTS)
    store = {o: np.full((1, n_c, n_t), np.nan) for o in want if o in state_outputs}
    div_step = np.full((1, n_c), n_t, dtype=np.int64)
    groups = [list(range(n_c))] if stack_cases else [[i] for i in range(n_c)]
    for group in groups:
        ys = _solve_group(plant, coef, U, dt, int(n_samples[group].max()), [cases[i] for i in group],
                          group, (rtol, atol, divergence_bound))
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
            vals = outputs_from_state(plant, xs, us, ah, at, coef)
            for o, arr in store.items():
                arr[0, i, :mi] = vals[o][0]
    return finish_result(plant, cases, store, want, div_step, n_samples, 1, n_t, dt)


def _solve_group(plant: Plant, coef: NDArray, U: NDArray, dt: float, n: int, cases: Sequence[CaseForcing],
                 group: Sequence[int], tol: tuple[float, float, float]) -> NDArray:
    """solve_ivp (DOP853) of the cases ``group`` stacked: states at the samples 0 .. n-1 until a blow-up,
    (n_done, len(group), n_x). Integrated piecewise between the starts and ends of the analytic gusts."""
    from scipy.integrate import solve_ivp  # lazy: scipy.integrate costs CLI start-up on every run

    rtol, atol, bound = tol
    n_x, g, u_inf = plant.n_x, len(group), plant.ref.u_inf
    Ug = U[list(group), :n]  # (g, n, n_U)
    gusts = [(j, c.gust) for j, c in enumerate(cases) if c.gust is not None]

    def u_at(t: float) -> NDArray:
        pos = min(max(t / dt, 0.0), n - 1.0)
        k = min(int(pos), n - 2)
        u = Ug[:, k] + (pos - k) * (Ug[:, k + 1] - Ug[:, k])
        for j, gust in gusts:
            ug, ugd = gust.velocity(t)
            u[j, 0], u[j, 1] = ug / u_inf, ugd / u_inf
        return u

    def fun(t: float, y: NDArray) -> NDArray:
        dx, _, _ = rhs(plant, coef, y.reshape(1, g, n_x), u_at(t)[None], linear=False)
        return dx.ravel()

    def blowup(t: float, y: NDArray) -> float:
        return bound - np.max(np.abs(y))

    blowup.terminal = True  # type: ignore[attr-defined]
    t_eval = np.arange(n) * dt
    edges = sorted({e for _, gust in gusts for e in (gust.t0, gust.t_end) if 0.0 < e < t_eval[-1]})
    bounds = [0.0, *edges, float(t_eval[-1])]
    y0, out = np.zeros(g * n_x), [np.zeros((1, g * n_x))]
    with np.errstate(all="ignore"):
        for a, b in zip(bounds[:-1], bounds[1:], strict=True):
            pts = t_eval[(t_eval > a) & (t_eval <= b)]
            ends_on_sample = pts.size > 0 and pts[-1] == b
            sol = solve_ivp(fun, (a, b), y0, method="DOP853", t_eval=pts if ends_on_sample else np.append(pts, b),
                            rtol=rtol, atol=atol, events=blowup)
            ys = sol.y.T
            done = sol.status == 0
            out.append(ys[:len(pts)] if done else ys[:min(len(pts), len(ys))])
            if not done:
                break
            y0 = ys[-1]
    return np.concatenate(out).reshape(-1, g, n_x)
