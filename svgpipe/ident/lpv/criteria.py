"""What the LPV selection scores: relative simulation errors, the effective sample count, the criteria, and the
importance of each free block group of a fitted model.

Errors (the fit's cost, Eq. 11's per-case relative error taken per output): for case k and output o,
e_ko = sum_t (y - yhat)^2 / sum_t y^2, and the case error e_k = mean_o e_ko; E = mean_k e_k. Simulations from
rest, on the case's own samples.

Criteria, with d the number of free parameters (``LpvSupport.n_params``: the scheduled blocks and the hidden
states counted, as the paper's future work proposes) and N_eff the effective sample count:

- ``"bic-eff"`` (the selection's default): N_eff ln(E) + d ln(N_eff), BIC with the effective sample count and the
  in-sample error (as ``sindy-grid``'s default for the gust model);
- ``"aic-eff"``: N_eff ln(E) + 2 d;
- ``"cv"``: N_eff ln(E_cv) + 2 d with E_cv the leave-one-schedule-out error (each case simulated by the model
  fitted to the others);
- ``"eq11"``: 2 ln(E) + 2 d, the form of the paper's Eq. 11 (no sample count: its 2 d dominates, so it prefers
  too few states); ``"eq11-cv"``: 2 ln(E_cv) + 2 d.

Error floor (the effective-sample criteria only): E + f with f the relative squared error below which a better fit
is no evidence (``SelectionOptions.error_floor``, default 1e-6, i.e. 0.1 % NRMSE). Without it, data with no noise
reward any systematic improvement: on noise-free synthetic SVG data the residuals keep the error of the gust model
driven by the differentiated motion at fast SVG steps (NRMSE ~2e-4), and |theta_SVG'| as a second scheduling signal
absorbs a third of it; with noise 5e-4 (E ~ 1e-4) the floor changes the criteria by 1 %.
A model that uses a rate signal (``RATE_SIGNALS``, |theta_SVG'|) has the floor ``SelectionOptions.rate_floor``
(default 1e-5, 0.3 % NRMSE) instead: the rate is large only during fast steps, exactly where that gust-model error
is, and a model scheduled on a derivative is stiff at steps, so a rate must earn its place by more than it (issue
27's truth (d), noise-free: |theta_SVG'| in C and D takes the relative error of the true 3-state structure from
3.5e-7 to 1.1e-7, which wins the BIC with the floor 1e-6 and loses it with 1e-5; a truth whose loads depend on the
rate, (e), gains orders of magnitude).

N_eff = sum over cases and outputs of n_t / tau, tau = 1 + 2 sum_k rho_k the integrated autocorrelation time of
the residual (Sokal's automatic window), so that correlated residuals count as fewer independent samples; white
noise gives N_eff = the number of samples x outputs.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from svgpipe.ident.lpv.core import SupportFit
from svgpipe.ident.lpv.criterion_registry import (  # noqa: F401 - CRITERIA, CROSS_VALIDATED re-exported
    CRITERIA,
    CROSS_VALIDATED,
    choice_criterion,
    lpv_criterion,
)
from svgpipe.ident.lpv.sensitivity import ScheduledCase
from svgpipe.physics.lpv import AnyLpvModel, simulate_lpv

# the criteria themselves (names, errors, weights, penalties): svgpipe.ident.lpv.criterion_registry
RATE_SIGNALS: tuple[str, ...] = ("|theta_svg'|",)
"""Scheduling signals that are time derivatives: their error floor is ``SelectionOptions.rate_floor``."""
"""The criteria that need the leave-one-schedule-out refits."""


def in_sample_companion(name: str) -> str:
    """The in-sample criterion that ranks like ``name`` without cross-validation (cv -> aic-eff, eq11-cv -> eq11;
    the others are in-sample)."""
    return {"cv": "aic-eff", "eq11-cv": "eq11"}.get(name, name)


def model_outputs(model: AnyLpvModel, cases: Sequence[ScheduledCase]) -> list[np.ndarray]:
    """yhat (n_t, n_y) of the model simulated from rest on each case (without a fit's output offset)."""
    with np.errstate(all="ignore"):  # a diverging candidate's error is inf (its problem is reported by its fit)
        return [simulate_lpv(model, t, P, u)[0] for t, P, u, _ in cases]


def errors_of_outputs(outputs: Sequence[np.ndarray], cases: Sequence[ScheduledCase],
                      offset: np.ndarray | None = None) -> np.ndarray:
    """``case_errors`` from the model's outputs on the cases (``model_outputs``)."""
    out = []
    with np.errstate(all="ignore"):
        for yh, (t, _, _, y) in zip(outputs, cases, strict=True):
            yh = yh if offset is None else yh + offset
            y2 = np.asarray(y, dtype=float).reshape(len(t), -1)
            e = np.sum((yh - y2) ** 2, axis=0) / np.maximum(np.sum(y2**2, axis=0), 1e-300)
            out.append(np.where(np.isfinite(e), e, np.inf))
    return np.array(out)


def residuals_of_outputs(outputs: Sequence[np.ndarray], cases: Sequence[ScheduledCase],
                         offset: np.ndarray | None = None) -> list[np.ndarray]:
    """``residual_series`` from the model's outputs on the cases (``model_outputs``)."""
    c = 0.0 if offset is None else offset
    with np.errstate(all="ignore"):
        return [np.asarray(y, float).reshape(len(t), -1) - yh - c
                for yh, (t, _, _, y) in zip(outputs, cases, strict=True)]


def case_errors(model: AnyLpvModel, cases: Sequence[ScheduledCase], offset: np.ndarray | None = None
                ) -> np.ndarray:
    """(n_cases, n_y) relative errors e_ko of the model simulated from rest on each case (inf if not finite),
    plus the constant output ``offset`` (n_y,) of its fit when it has one."""
    return errors_of_outputs(model_outputs(model, cases), cases, offset)


def residual_series(model: AnyLpvModel, cases: Sequence[ScheduledCase], offset: np.ndarray | None = None
                    ) -> list[np.ndarray]:
    """y - yhat per case, (n_t, n_y) (yhat with the fit's constant output ``offset`` when given)."""
    return residuals_of_outputs(model_outputs(model, cases), cases, offset)


def integrated_autocorrelation_time(e: np.ndarray, window: float = 5.0) -> float:
    """tau = 1 + 2 sum_{k=1..M} rho_k of a residual series with Sokal's automatic window: the smallest M with
    M >= ``window`` tau(M) (>= 1)."""
    e = np.asarray(e, dtype=float) - np.mean(e)
    n = len(e)
    var = float(e @ e)
    if n < 3 or var <= 0:
        return 1.0
    f = np.fft.rfft(e, 2 * n)
    acf = np.fft.irfft(f * np.conj(f))[:n] / var
    taus = 1.0 + 2.0 * np.cumsum(acf[1:])
    lags = np.arange(1, n)
    ok = lags >= window * taus
    tau = taus[np.argmax(ok)] if np.any(ok) else taus[-1]
    return float(max(tau, 1.0))


def effective_sample_count(residuals: Sequence[np.ndarray]) -> float:
    """N_eff = sum over cases and outputs of n_t / tau (module docstring)."""
    total = 0.0
    for r in residuals:
        r2 = np.asarray(r, dtype=float).reshape(len(r), -1)
        total += sum(len(r2) / integrated_autocorrelation_time(r2[:, o]) for o in range(r2.shape[1]))
    return total


def criterion(name: str, error: float, cv_error: float, d: int, n_eff: float, floor: float = 0.0) -> float:
    """The criterion ``name`` (``CRITERIA``) from the mean in-sample and cross-validated errors; ``floor`` is added
    to the error of the effective-sample criteria (bic-eff, aic-eff, cv; not Eq. 11's forms), so that fitting
    below it is no evidence (module docstring)."""
    entry = lpv_criterion(name)
    e = cv_error if entry.cross_validated else error
    if not np.isfinite(e):
        return float("inf")
    weight = n_eff if entry.effective else 2.0
    with np.errstate(divide="ignore"):
        return float(weight * np.log(e + (floor if entry.effective else 0.0)) + entry.penalty(n_eff) * d)


def rom_loso_criterion(loso_error: float, d: int, n_eff: float, floor: float, name: str = "rom-loso") -> float:
    """The ``lpv`` stage's final score ``name`` of an admissible candidate (``ident.lpv.choice``; its entry in
    ``criterion_registry.CHOICE_CRITERIA``): N_eff ln(E + f) + d ln(N_eff), ``bic-eff``'s form with E the mean
    relative squared error of the coupled ROM -- on the training schedules (``rom``) or on each training schedule
    simulated with the model refitted to the other schedules (``rom-loso``); inf when not finite."""
    entry = choice_criterion(name)
    if not np.isfinite(loso_error):
        return float("inf")
    return float(n_eff * np.log(loso_error + floor) + entry.penalty(n_eff) * d)


def group_importance(fit: SupportFit, floor: float = 0.0) -> dict[tuple[int, str], float]:
    """For every free (signal, block) group of a fit: the relative cost increase per parameter if the group
    were set to zero and every other parameter (state and output) re-optimised, to first order (the Wald
    statistic of the group, theta_G^T [(J^T J)^-1]_GG^-1 theta_G, divided by the cost plus the error ``floor``
    and by the group's size).

    J is the Jacobian of the weighted residuals with respect to all parameters, the output matrices included
    (without variable projection): the state columns are the output map applied to the exact state
    sensitivities, the output columns the weighted regressors.
    """
    prob = fit.problem
    traj = prob.simulate(fit.theta, generators=True)
    S = prob.sensitivities(fit.theta)  # kept from the fit's last Jacobian when it ended there
    Phi, coef = prob.outputs(traj.x)
    C0, Cp, _, _ = prob.output_matrices(coef)
    P = prob.data.P
    q, n_y, N = Phi.shape[1], prob.n_y, len(Phi)
    J = np.zeros((N, n_y, prob.n_theta + n_y * q))
    for o in range(n_y):
        w = prob.weights[:, o]
        Ceff = C0[o][None, :] + sum(P[:, i, None] * Cp[i, o][None, :]
                                    for i, s in enumerate(prob.local.blocks) if "C" in s)
        J[:, o, : prob.n_theta] = w[:, None] * np.einsum("ta,taj->tj", Ceff, S)
        J[:, o, prob.n_theta + o * q : prob.n_theta + (o + 1) * q] = w[:, None] * Phi
    J = J.reshape(N * n_y, -1)
    phi = np.concatenate([fit.theta, coef.ravel()])
    cov = np.linalg.pinv(J.T @ J, rcond=1e-12, hermitian=True)
    cost = max(float(np.sum(((Phi @ coef.T - prob.data.y) * prob.weights) ** 2)), 1e-300)
    out = {}
    for group, cols in _group_columns(fit, q).items():
        block = cov[np.ix_(cols, cols)]
        wald = float(phi[cols] @ np.linalg.pinv(block, rcond=1e-12, hermitian=True) @ phi[cols])
        out[group] = wald / ((cost + floor) * len(cols))
    return out


def _group_columns(fit: SupportFit, q: int) -> dict[tuple[int, str], list[int]]:
    """Columns of each (global signal, block) group in [theta, output coefficients (output-major)]."""
    prob = fit.problem
    n, n_y = prob.n, prob.n_y
    cols: dict[tuple[int, str], list[int]] = {}
    k = n
    for i_local, block in prob.state_blocks:
        size = n * n if block == "A" else n
        cols[(prob.used[i_local], block)] = list(range(k, k + size))
        k += size
    # output regressors: [x (n), p_i x for C groups (n each), u (1), p_i u for D groups (1 each)]
    pos = n
    offsets: dict[tuple[int, str], list[int]] = {}
    for i_local, s in enumerate(prob.local.blocks):
        if "C" in s:
            offsets[(prob.used[i_local], "C")] = list(range(pos, pos + n))
            pos += n
    pos += 1
    for i_local, s in enumerate(prob.local.blocks):
        if "D" in s:
            offsets[(prob.used[i_local], "D")] = [pos]
            pos += 1
    for group, local_cols in offsets.items():
        cols[group] = [prob.n_theta + o * q + c for o in range(n_y) for c in local_cols]
    return cols
