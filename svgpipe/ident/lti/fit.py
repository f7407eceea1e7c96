"""LTI fit of the SVG residual loads (the diagnosis of the paper's Fig. 9): OKID -> ERA -> continuous time.

Data: several cases (t, u, y), t in s on a uniform grid, u (n_t,) or (n_t, n_u) (for the SVG, the
Kuessner-filtered theta_SVG in rad), y (n_t, n_y) = [dC_L, dC_M]. Every case is assumed to start at rest
(zero state, u = y = 0 before t[0]), which is how the SVG runs begin.

Steps:
1. ``okid_markov``: observer Markov parameters by least squares on an ARX model of order ``n_observer``
   (OKID, Juang et al. 1993), pooled over the cases, then the system Markov parameters by the OKID recursion.
   Own code: python-control's ``markov`` fits a finite impulse response, which is ill-conditioned for smooth
   inputs and needs hundreds of taps here; OKID needs a handful.
2. ``era``: ERA (python-control's ``eigensys_realization``, its operations) on those Markov parameters, order
   from the Hankel singular values (or given).
3. ``d2c``: discrete -> continuous. A = logm(A_d)/h (the pole map z = e^{s h} inverted exactly); B, D by the
   hold the data obey: "foh" (input linear between samples, the default, which is how ``simulate_lpv`` and
   smooth CFD inputs behave), "zoh", or "impulse" (Markov parameters are h times the sampled impulse
   response, Y_0 = D).
4. optional ``refine_bd``: with A and C fixed the simulated output is linear in B and D, so they are re-fitted
   by linear least squares on the simulated outputs of all cases (an output-error refit, cheap and exact).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from svgpipe.ident.metrics import aic_from_nrmse, nrmse_per_column
from svgpipe.ident.signals.series import as_columns, uniform_dt
from svgpipe.physics.lpv import LpvModel, simulate_lpv

Hold = Literal["foh", "zoh", "impulse"]
Case = tuple[np.ndarray, np.ndarray, np.ndarray]  # (t, u, y)


def _uniform_dt(t: np.ndarray) -> float:
    """The sample step of a uniform time grid t (s); ValueError if the grid is not uniform."""
    dt = uniform_dt(t)
    if dt is None:
        raise ValueError("the LTI fit needs a uniform time grid")
    return dt


# --------------------------------------------------------------------------------------------------
# OKID
# --------------------------------------------------------------------------------------------------


def okid_markov(
    records: Sequence[tuple[np.ndarray, np.ndarray]], n_observer: int, n_markov: int, ridge: float = 0.0
) -> np.ndarray:
    """System Markov parameters Y_0..Y_{n_markov} (array (n_markov + 1, n_y, n_u)) from sampled records (u, y).

    ARX (observer) model, zero history before the first sample:
        y_k = Ybar_0 u_k + sum_{j=1..q} (Ybar_u_j u_{k-j} + Ybar_y_j y_{k-j}),  q = n_observer,
    solved jointly over all records by least squares (optional ridge, relative to the regressor scale); then
    Y_0 = Ybar_0, Y_k = Ybar_u_k + sum_{i=1..min(k,q)} Ybar_y_i Y_{k-i} (Ybar_u_k = 0 for k > q).
    """
    rows_phi, rows_y = [], []
    for u, y in records:
        u, y = as_columns(u), as_columns(y)
        n_t = len(u)
        cols = [u]
        for j in range(1, n_observer + 1):
            uj = np.zeros_like(u)
            yj = np.zeros_like(y)
            uj[j:] = u[: n_t - j]
            yj[j:] = y[: n_t - j]
            cols.extend([uj, yj])
        rows_phi.append(np.hstack(cols))
        rows_y.append(y)
    Phi = np.vstack(rows_phi)
    Y = np.vstack(rows_y)
    n_u = as_columns(records[0][0]).shape[1]
    n_y = Y.shape[1]
    if ridge > 0:
        scale = np.sqrt(np.mean(Phi**2, axis=0)) + 1e-300
        Phi_s = Phi / scale
        theta = np.linalg.solve(Phi_s.T @ Phi_s + ridge * len(Phi_s) * np.eye(Phi_s.shape[1]), Phi_s.T @ Y)
        theta = theta / scale[:, None]
    else:
        theta = np.linalg.lstsq(Phi, Y, rcond=None)[0]
    coef = theta.T  # (n_y, n_cols)
    Y0 = coef[:, :n_u]
    blk = n_u + n_y
    Yu = [coef[:, n_u + (j - 1) * blk : n_u + (j - 1) * blk + n_u] for j in range(1, n_observer + 1)]
    Yy = [coef[:, n_u + (j - 1) * blk + n_u : n_u + j * blk] for j in range(1, n_observer + 1)]
    markov = np.zeros((n_markov + 1, n_y, n_u))
    markov[0] = Y0
    for k in range(1, n_markov + 1):
        acc = Yu[k - 1].copy() if k <= n_observer else np.zeros((n_y, n_u))
        for i in range(1, min(k, n_observer) + 1):
            acc += Yy[i - 1] @ markov[k - i]
        markov[k] = acc
    return markov


# --------------------------------------------------------------------------------------------------
# ERA and discrete -> continuous
# --------------------------------------------------------------------------------------------------


def _phi12(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """phi1(X) = int_0^1 e^{X s} ds and phi2(X) = int_0^1 e^{X (1-s)} s ds by Van Loan's block exponential."""
    n = X.shape[0]
    Z = np.zeros((3 * n, 3 * n))
    Z[:n, :n] = X
    Z[:n, n : 2 * n] = np.eye(n)
    Z[n : 2 * n, 2 * n :] = np.eye(n)
    import scipy.linalg  # lazy, as in d2c: scipy.linalg costs CLI start-up

    E = scipy.linalg.expm(Z)
    return E[:n, n : 2 * n], E[:n, 2 * n :]


def d2c(
    Ad: np.ndarray, Bd: np.ndarray, Cd: np.ndarray, Dd: np.ndarray, dt: float, hold: Hold = "foh"
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Continuous (A, B, C, D) (t in s) whose sampled response with the given hold is the discrete system.

    A = logm(Ad)/dt; C = Cd; and
      foh:     Bd = dt phi1(A dt)^2 B,  Dd = D + dt C phi2(A dt) B   (input linear between samples)
      zoh:     Bd = dt phi1(A dt) B,    Dd = D
      impulse: Bd = dt e^{A dt} B,      Dd = D                        (Y_k = dt g(k dt), Y_0 = D)
    ValueError when Ad has an eigenvalue on the closed negative real axis (no real logarithm).
    """
    Ad, Bd, Cd, Dd = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (Ad, Bd, Cd, Dd))
    lam = np.linalg.eigvals(Ad)
    if np.any((np.abs(lam.imag) < 1e-12) & (lam.real <= 0)):
        raise ValueError("discrete A has an eigenvalue on the negative real axis: no real continuous equivalent")
    import scipy.linalg  # lazy: scipy.linalg costs CLI start-up

    A = scipy.linalg.logm(Ad)
    A = np.real_if_close(A, tol=1e6)
    if np.iscomplexobj(A):
        raise ValueError("logm(A_d) is not real")
    A = np.asarray(A, dtype=float) / dt
    phi1, phi2 = _phi12(A * dt)
    if hold == "foh":
        B = np.linalg.solve(dt * phi1 @ phi1, Bd)
        D = Dd - dt * Cd @ phi2 @ B
    elif hold == "zoh":
        B = np.linalg.solve(dt * phi1, Bd)
        D = Dd.copy()
    elif hold == "impulse":
        B = np.linalg.solve(dt * Ad, Bd)
        D = Dd.copy()
    else:
        raise ValueError(f"unknown hold {hold!r}")
    return A, B, Cd.copy(), D


@dataclass(frozen=True)
class EraResult:
    """ERA realization: continuous (A, B, C, D) (t in s), the discrete one, Hankel singular values, order."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    Ad: np.ndarray
    Bd: np.ndarray
    Cd: np.ndarray
    Dd: np.ndarray
    hankel_sv: np.ndarray
    order: int
    dt: float


def order_from_singular_values(sv: np.ndarray, rel_tol: float = 1e-3, max_order: int | None = None) -> int:
    """Smallest r with sigma_{r+1} / sigma_1 < rel_tol (at least 1, at most max_order)."""
    sv = np.asarray(sv, dtype=float)
    r = int(np.sum(sv / sv[0] >= rel_tol))
    r = max(r, 1)
    return min(r, max_order) if max_order else r


def era(
    markov: np.ndarray,
    dt: float,
    order: int | None = None,
    *,
    hold: Hold = "foh",
    sv_rel_tol: float = 1e-3,
    max_order: int = 8,
    hankel_size: int | None = None,
) -> EraResult:
    """ERA on Markov parameters (array (L, n_y, n_u), Y_0 = D first), then ``d2c``. ``order=None`` picks the order
    from the Hankel singular values (``sv_rel_tol``); the Hankel matrix has ``hankel_size`` block rows and
    columns (default (L - 1) // 2). The balanced realization is ``control.eigensys_realization``'s, operation for
    operation (the same numbers), without importing python-control (~0.5 s of CPU in every worker of a run)."""
    markov = np.asarray(markov, dtype=float)
    if markov.ndim == 1:
        markov = markov[:, None, None]
    q, p, size = markov.shape[1], markov.shape[2], hankel_size or (markov.shape[0] - 1) // 2
    Y = np.transpose(markov, (1, 0, 2))[:, 1:]  # (n_y, L - 1, n_u): python-control's block-Hankel layout
    H = np.zeros((q * size, p * (size + 1)))
    for row in range(size):
        H[q * row : q * (row + 1), :] = Y[:, row : row + size + 1, :].reshape(q, p * (size + 1))
    Hf, Hl = H[:, :-p], H[:, p:]
    U, sv, Vh = np.linalg.svd(Hf, True)
    r = order_from_singular_values(sv, sv_rel_tol, max_order) if order is None else order
    Ur, Vhr, Sigma_inv = U[:, 0:r], Vh[0:r, :], np.diag(1.0 / np.sqrt(sv[0:r]))
    Ad, Bd = Sigma_inv @ Ur.T @ Hl @ Vhr.T @ Sigma_inv, Sigma_inv @ Ur.T @ Hf[:, 0:p]
    Cd, Dd = Hf[0:q, :] @ Vhr.T @ Sigma_inv, markov[0].copy()
    A, B, C, D = d2c(Ad, Bd, Cd, Dd, dt, hold)
    return EraResult(A, B, C, D, Ad, Bd, Cd, Dd, np.asarray(sv), r, dt)


# --------------------------------------------------------------------------------------------------
# simulation, B/D refit and fit metrics
# --------------------------------------------------------------------------------------------------


def simulate_lti(
    A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, t: np.ndarray, u: np.ndarray
) -> np.ndarray:
    """Output (n_t, n_y) of x' = A x + B u, y = C x + D u from rest, u linear between samples."""
    y, _ = simulate_lpv(LpvModel.from_lti(A, B, C, D), t, np.zeros(len(t)), u)
    return y


def refine_bd(
    A: np.ndarray, C: np.ndarray, cases: Sequence[Case], *, feedthrough: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares (B, D) for fixed (A, C) on the simulated outputs of all cases (zero initial state).

    y(t) = sum_{i,j} B_ij C x^{(ij)}(t) + D u(t), with x^{(ij)} the state response to input j entering state i,
    so (B, D) solve one linear least-squares problem per output jointly (shared B).
    """
    n = A.shape[0]
    n_y = C.shape[0]
    blocks, targets = [], []
    n_u = as_columns(cases[0][1]).shape[1]
    for t, u, y in cases:
        u2, y2 = as_columns(u), as_columns(y)
        cols = []
        for j in range(n_u):
            for i in range(n):
                b = np.zeros((n, n_u))
                b[i, j] = 1.0
                _, x = simulate_lpv(LpvModel.from_lti(A, b, C, np.zeros((n_y, n_u))), t, np.zeros(len(t)), u2)
                cols.append(x @ C.T)  # (n_t, n_y): response of every output to B_ij = 1
        feats = np.stack(cols, axis=-1)  # (n_t, n_y, n*n_u)
        if feedthrough:
            dcols = np.zeros((len(t), n_y, n_y * n_u))
            for o in range(n_y):
                dcols[:, o, o * n_u : (o + 1) * n_u] = u2
            feats = np.concatenate([feats, dcols], axis=-1)
        blocks.append(feats.reshape(-1, feats.shape[-1]))
        targets.append(y2.reshape(-1))
    X = np.vstack(blocks)
    theta = np.linalg.lstsq(X, np.concatenate(targets), rcond=None)[0]
    B = theta[: n * n_u].reshape(n_u, n).T
    D = theta[n * n_u :].reshape(n_y, n_u) if feedthrough else np.zeros((n_y, n_u))
    return B, D


@dataclass(frozen=True)
class ResponseMismatch:
    """Per-output comparison of a simulated response with the data (arrays of length n_y).

    nrmse: sqrt(int |y - yhat|^2 dt / int |y|^2 dt) (dimensionless; 0 is perfect).
    amplitude_ratio: max|yhat| / max|y| (1 is perfect).
    lag_s: time (s) by which the model lags the data, from the peak of their cross-correlation, refined by a
    parabola through the three samples around it (positive: the model responds later than the data).
    """

    nrmse: np.ndarray
    amplitude_ratio: np.ndarray
    lag_s: np.ndarray


def response_mismatch(t: np.ndarray, y: np.ndarray, yhat: np.ndarray) -> ResponseMismatch:
    """NRMSE, amplitude ratio and lag of a model response yhat against data y (both (n_t, n_y), t in s)."""
    y, yhat = as_columns(y), as_columns(yhat)
    dt = float(np.mean(np.diff(t)))
    import scipy.signal  # lazy: ~0.4 s of CLI start-up

    lags = scipy.signal.correlation_lags(len(t), len(t))
    lag_s, amp = [], []
    for o in range(y.shape[1]):
        c = scipy.signal.correlate(yhat[:, o], y[:, o], mode="full", method="fft")
        k = int(np.argmax(c))
        frac = 0.0
        if 0 < k < len(c) - 1:
            den = c[k - 1] - 2 * c[k] + c[k + 1]
            frac = 0.5 * (c[k - 1] - c[k + 1]) / den if den != 0 else 0.0
        lag_s.append((lags[k] + frac) * dt)
        amp.append(np.max(np.abs(yhat[:, o])) / max(np.max(np.abs(y[:, o])), 1e-300))
    return ResponseMismatch(nrmse_per_column(y, yhat), np.array(amp), np.array(lag_s))


# --------------------------------------------------------------------------------------------------
# the whole LTI fit
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class LtiFit:
    """Continuous LTI model (t in s) fitted to all cases, with the per-case comparison (same case order)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    order: int
    hankel_sv: np.ndarray
    mismatch: tuple[ResponseMismatch, ...]
    aic: float

    @property
    def poles(self) -> np.ndarray:
        return np.sort_complex(np.linalg.eigvals(self.A))


def aic_of_fit(cases_y: Sequence[np.ndarray], cases_yhat: Sequence[np.ndarray], n_params: int) -> float:
    """Eq.-11 form: 2 log( mean over cases and outputs of int |y - yhat|^2 / int |y|^2 ) + 2 d."""
    return aic_from_nrmse(np.concatenate([nrmse_per_column(y, yh) for y, yh in zip(cases_y, cases_yhat, strict=True)]),
                          n_params)


def lti_n_params(n_x: int, n_u: int, n_y: int) -> int:
    """Free parameters of an n_x-state LTI system modulo state coordinates: modal A (n_x) + B (n_x n_u) minus
    the n_x state scalings + C (n_y n_x) + D (n_y n_u) = n_x (n_u + n_y) + n_y n_u."""
    return n_x * (n_u + n_y) + n_y * n_u


def _decimated(cases: Sequence[Case], decimate: int) -> list[tuple[np.ndarray, np.ndarray]]:
    return [(as_columns(u)[::decimate], as_columns(y)[::decimate]) for _, u, y in cases]


def era_state_matrices(cases: Sequence[Case], orders: Sequence[int], *, n_observer: int = 10, n_markov: int = 200,
                       decimate: int = 1, hold: Hold = "foh", sv_rel_tol: float = 1e-3, max_order: int = 6
                       ) -> Iterator[tuple[int, np.ndarray]]:
    """``(order, A)`` of the continuous ERA realization of each of ``orders`` (1/s), from ONE OKID run: what
    ``fit_lti(cases, order, refine=False).A`` gives, without its simulations and scores (the LPV fit's starts
    need only the poles). Orders without a real continuous equivalent are left out; ``sv_rel_tol`` and
    ``max_order`` are accepted as ``fit_lti`` takes them (unused: the orders are given)."""
    dt = _uniform_dt(cases[0][0])
    for t, _, _ in cases[1:]:
        if abs(_uniform_dt(t) - dt) > 1e-9 * dt:
            raise ValueError("all cases must share one sample step")
    markov = okid_markov(_decimated(cases, decimate), n_observer, n_markov)
    for r in orders:
        try:
            yield r, era(markov, dt * decimate, r, hold=hold, hankel_size=n_markov // 2).A
        except (ValueError, np.linalg.LinAlgError):
            continue


def fit_lti(
    cases: Sequence[Case],
    order: int | Literal["sv", "aic"] = "sv",
    *,
    n_observer: int = 10,
    n_markov: int = 200,
    decimate: int = 1,
    hold: Hold = "foh",
    sv_rel_tol: float = 1e-3,
    max_order: int = 6,
    refine: bool = True,
) -> LtiFit:
    """OKID/ERA LTI fit of y = G u over all cases (see module docstring).

    order: an int, "sv" (Hankel singular values, ``sv_rel_tol``) or "aic" (each order 1..max_order, scored by
    ``aic_of_fit`` with d = ``lti_n_params``; orders without a stable real continuous equivalent are skipped).
    ``decimate`` takes every k-th sample for OKID/ERA only (the Markov parameters then span n_markov * k * dt);
    it breaks the linear-between-samples assumption of the FOH map, so the poles are then biased (10% for a
    pole at 45/s with k = 2 and dt = 1 ms in tests/ident/lti/test_fit.py): keep 1 unless the grid is very fine.
    """
    dt = _uniform_dt(cases[0][0])
    for t, _, _ in cases[1:]:
        if abs(_uniform_dt(t) - dt) > 1e-9 * dt:
            raise ValueError("all cases must share one sample step")
    markov = okid_markov(_decimated(cases, decimate), n_observer, n_markov)
    dtd = dt * decimate
    size = (n_markov) // 2
    n_u = as_columns(cases[0][1]).shape[1]
    n_y = as_columns(cases[0][2]).shape[1]

    def build(r: int | None) -> tuple[LtiFit, float]:
        res = era(markov, dtd, r, hold=hold, sv_rel_tol=sv_rel_tol, max_order=max_order, hankel_size=size)
        A, B, C, D = res.A, res.B, res.C, res.D
        if refine:
            B, D = refine_bd(A, C, cases)
        yhat = [simulate_lti(A, B, C, D, t, u) for t, u, _ in cases]
        mism = tuple(response_mismatch(t, as_columns(y), yh) for (t, _, y), yh in zip(cases, yhat, strict=True))
        aic = aic_of_fit([as_columns(y) for _, _, y in cases], yhat, lti_n_params(res.order, n_u, n_y))
        return LtiFit(A, B, C, D, res.order, res.hankel_sv, mism, aic), aic

    if order == "aic":
        best: LtiFit | None = None
        for r in range(1, max_order + 1):
            try:
                fit, aic = build(r)
            except (ValueError, np.linalg.LinAlgError):
                continue
            if np.max(fit.poles.real) >= 0:  # unstable realizations (noise modes) are not candidates
                continue
            if best is None or aic < best.aic:
                best = fit
        if best is None:
            raise ValueError("no LTI order gave a real continuous model")
        return best
    return build(None if order == "sv" else int(order))[0]


@dataclass(frozen=True)
class LtiDiagnosis:
    """The outcome of :func:`diagnose_lti`: the fit (None when no realisation gave a stable, real continuous
    model) and what was tried, in order (``"order 2, decimate 5: <why it failed>"`` or ``"... ok"``)."""

    fit: LtiFit | None
    attempts: tuple[str, ...]


def diagnose_lti(cases: Sequence[Case], order: int | Literal["sv", "aic"] = "aic", *, decimate: int = 1,
                 **kw) -> LtiDiagnosis:
    """:func:`fit_lti` that does not give up on the first realisation: a diagnosis, not a requirement.

    When an order has no real continuous equivalent (a discrete pole on the negative real axis, typical of a
    noise mode or of aliasing after decimation) or is unstable, the neighbouring orders are tried, then the
    same orders without decimation (another realisation of the same data). Returns the first stable fit, or
    ``fit=None`` with every attempt's reason; never raises for such data.
    """
    max_order = int(kw.get("max_order", 6))
    orders: list[int | Literal["sv", "aic"]] = [order]
    if isinstance(order, int):
        orders += [r for r in (order + 1, order - 1, order + 2) if 1 <= r <= max(max_order, order + 2)]
    attempts = []
    for k in dict.fromkeys([decimate, 1]):
        for r in orders:
            label = f"order {r}, decimate {k}"
            try:
                fit = fit_lti(cases, r, decimate=k, **kw)
            except (ValueError, np.linalg.LinAlgError) as exc:
                attempts.append(f"{label}: {exc}")
                continue
            if not np.all(np.isfinite(fit.A)) or np.max(fit.poles.real) >= 0:
                attempts.append(f"{label}: unstable (largest pole real part {np.max(fit.poles.real):.3g} 1/s)")
                continue
            attempts.append(f"{label}: ok")
            return LtiDiagnosis(fit, tuple(attempts))
    return LtiDiagnosis(None, tuple(attempts))
