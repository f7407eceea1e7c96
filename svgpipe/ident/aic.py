"""The continuous-time Akaike criterion AIC-hat of the paper (Eq. 11) and Delta AIC (Fig. 5).

    AIC-hat = 2 ln( (1/N) sum_i  int |x_i(t) - x_hat_i(t)|^2 dt / int |x_i(t)|^2 dt ) + 2 d

x_i the measured state of evaluation case i (here [dC_L, dC_M], dimensionless), x_hat_i its simulation
by the coupled ROM from zero initial condition, |.| the Euclidean norm over the state components, the
integrals by the trapezoidal rule over each case's own time samples t (s; the unit cancels), d the number
of non-zero model coefficients. Natural logarithm.

``per_state=True`` is a variant (not the paper's): each state's error is normalized by its own energy,
int |x_s - x_hat_s|^2 dt / int |x_s|^2 dt, averaged over the states. Eq. 11 sums the states before
normalizing, so a state much smaller than the other (dC_M is about dC_L / 4 here, 1/16 of the energy)
hardly counts, and the 2d penalty then prefers an empty equation for it.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray


def relative_errors(
    t: ArrayLike | Sequence[ArrayLike], x_list: Sequence[ArrayLike], xhat_list: Sequence[ArrayLike],
    *, per_state: bool = False,
) -> NDArray[np.float64]:
    """Per-case ``int |x - x_hat|^2 dt / int |x|^2 dt`` (trapezoidal); +inf where x_hat is not finite.

    ``t``: one time vector shared by all cases or one per case; ``x_list[i]``, ``xhat_list[i]``:
    (n_t,) or (n_t, n_states) arrays.
    """
    if len(x_list) != len(xhat_list) or len(x_list) == 0:
        raise ValueError(f"need as many simulations as measurements (>= 1): "
                         f"{len(x_list)} vs {len(xhat_list)}")
    shared = not isinstance(t, list | tuple)
    out = np.empty(len(x_list))
    for i, (x, xh) in enumerate(zip(x_list, xhat_list, strict=True)):
        ti = np.asarray(t if shared else t[i], dtype=float)
        xa = np.asarray(x, dtype=float).reshape(ti.shape[0], -1)
        xha = np.asarray(xh, dtype=float).reshape(ti.shape[0], -1)
        if not np.isfinite(xha).all():
            out[i] = np.inf
            continue
        if per_state:
            den_s = np.trapezoid(xa**2, ti, axis=0)
            if not np.all(den_s > 0):
                raise ValueError(f"case {i}: a measured state is identically zero, per-state AIC-hat is undefined")
            out[i] = float(np.mean(np.trapezoid((xa - xha) ** 2, ti, axis=0) / den_s))
            continue
        den = np.trapezoid(np.sum(xa**2, axis=1), ti)
        if not den > 0:
            raise ValueError(f"case {i}: the measured state is identically zero, AIC-hat is undefined")
        out[i] = np.trapezoid(np.sum((xa - xha) ** 2, axis=1), ti) / den
    return out


def aic_from_errors(errors: ArrayLike, d: int, log_weight: float = 2.0) -> float:
    """``w ln(mean(errors)) + 2 d`` from per-case relative errors, w = ``log_weight`` (2: Eq. 11 exactly);
    +inf if any error is not finite.

    A larger w is the classical AIC's effective number of independent samples (n ln(RSS/n) + 2d): with
    w = 2 an extra term must cut the mean relative error by a factor e to pay for itself, which keeps
    out every alias term but also the genuine small terms of a dense truth (the paper's Eq. 16).
    """
    e = np.asarray(errors, dtype=float)
    if not np.isfinite(e).all():
        return float("inf")
    with np.errstate(divide="ignore"):
        return float(log_weight * np.log(np.mean(e)) + 2.0 * d)


def aic_hat(
    t: ArrayLike | Sequence[ArrayLike], x_list: Sequence[ArrayLike], xhat_list: Sequence[ArrayLike], d: int
) -> float:
    """AIC-hat of Eq. 11 over the evaluation cases (see the module docstring); +inf if a simulation
    is not finite (a diverged model)."""
    return aic_from_errors(relative_errors(t, x_list, xhat_list), d)


def delta_aic(values: ArrayLike) -> NDArray[np.float64]:
    """Delta AIC = AIC - min AIC (the paper's Fig. 5); +inf (diverged) and NaN stay +inf.

    All values +inf -> all +inf. A -inf (a simulation matching the data exactly) is the minimum: 0 there.
    """
    v = np.asarray(values, dtype=float)
    usable = ~np.isnan(v) & (v < np.inf)
    if not usable.any():
        return np.full(v.shape, np.inf)
    vmin = v[usable].min()
    if vmin == -np.inf:
        return np.where(v == -np.inf, 0.0, np.inf)
    return np.where(usable, v - vmin, np.inf)


def nrmse(y: ArrayLike, yhat: ArrayLike) -> float:
    """Normalized RMS error sqrt(sum |y - yhat|^2 / sum |y|^2): the pipeline's per-case error
    (inf for a non-finite prediction, NaN for an identically zero y)."""
    y = np.asarray(y, dtype=float)
    yhat = np.asarray(yhat, dtype=float)
    if not np.isfinite(yhat).all():
        return float("inf")
    den = float(np.sum(y**2))
    return float(np.sqrt(np.sum((y - yhat) ** 2) / den)) if den > 0 else float("nan")


def nrmse_per_column(y: ArrayLike, yhat: ArrayLike) -> NDArray[np.float64]:
    """:func:`nrmse` of each column of (n_t, n_y) signals (a 1-D signal is one column): an array (n_y,).
    A column with a non-finite prediction gets inf; an identically zero y column gets NaN."""
    from svgpipe.ident.series import as_columns

    y, yhat = as_columns(y), as_columns(yhat)
    return np.array([nrmse(y[:, j], yhat[:, j]) for j in range(y.shape[1])])

