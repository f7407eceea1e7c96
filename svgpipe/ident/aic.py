"""The continuous-time Akaike criterion AIC-hat of the paper (Eq. 11) and Delta AIC (Fig. 5).

    AIC-hat = 2 ln( (1/N) sum_i  int |x_i(t) - x_hat_i(t)|^2 dt / int |x_i(t)|^2 dt ) + 2 d

x_i the measured state of evaluation case i (here [dC_L, dC_M], dimensionless), x_hat_i its simulation
by the coupled ROM from zero initial condition, |.| the Euclidean norm over the state components, the
integrals by the trapezoidal rule over each case's own time samples t (s; the unit cancels), d the number
of non-zero model coefficients. Natural logarithm.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray


def relative_errors(
    t: ArrayLike | Sequence[ArrayLike], x_list: Sequence[ArrayLike], xhat_list: Sequence[ArrayLike]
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
        den = np.trapezoid(np.sum(xa**2, axis=1), ti)
        if not den > 0:
            raise ValueError(f"case {i}: the measured state is identically zero, AIC-hat is undefined")
        out[i] = np.trapezoid(np.sum((xa - xha) ** 2, axis=1), ti) / den
    return out


def aic_from_errors(errors: ArrayLike, d: int) -> float:
    """``2 ln(mean(errors)) + 2 d`` from per-case relative errors; +inf if any error is not finite."""
    e = np.asarray(errors, dtype=float)
    if not np.isfinite(e).all():
        return float("inf")
    with np.errstate(divide="ignore"):
        return float(2.0 * np.log(np.mean(e)) + 2.0 * d)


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
