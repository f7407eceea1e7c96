"""The integral (derivative-free) form of the SINDYc regression.

The paper regresses the load RATES on the library, ``x'(t) = Theta(t) Xi`` (x = [dC_L, dC_M], Eq. 5-13).
Every case starts at rest (the converged steady state, the ROM's zero initial condition at ``t[0]``), so
integrating from ``t[0]`` gives, exactly,

    x(t) = integral_{t0}^{t} Theta(tau) Xi dtau = I[Theta](t) Xi,

with the SAME coefficients Xi. Fitting x against the running integrals I[Theta] of the library columns
needs no derivative of the (noisy) loads, and the noise of the targets is no longer amplified by a
differentiator but enters as it is; the columns are integrals, which average noise instead of amplifying it.

Where a column is the time derivative of a signal the pipeline has, its running integral is that signal
(exact, no quadrature error), which also lowers the derivative order of the motion terms
(:data:`ANTIDERIVATIVES`; each input's ``integral`` in the term registry, :mod:`svgpipe.physics.term_registry`)::

    theta_dot          -> theta - theta(t0)                theta'' -> theta' - theta'(t0)
    h_ddot_b           -> (h' - h'(t0)) / b
    zW_dot_theta       -> z_W(theta) - z_W(theta)(t0)      (likewise z_W(h'/b), z_W(theta'))
    zK_dot_ug_uinf     -> z_K(u_g/u_inf) - z_K(u_g/u_inf)(t0)
    h_dddot_b          -> (h'' - h''(t0)) / b              theta_dddot -> theta'' - theta''(t0)   (apparent mass)

``z_W``, ``z_K`` are the exact Duhamel filters of :mod:`svgpipe.physics.indicial` (zero states at ``t0``),
so ``z(t) - z(t0)`` is exactly the integral of the derivative-form column ``z'``. So the integral form needs
at most FIRST derivatives of the motion (h', theta') and none of the loads (the apparent-mass terms, outside the
default library, need h'', theta'', where a config names them). Every other column (the
states dC_L, dC_M, the bias, degree-2 products) is integrated by the trapezoidal rule on the measured time
base (``scipy.integrate.cumulative_trapezoid``), per case. So is ``u_g'/u_inf``, although u_g is known: the
coupled ROM that simulates the model holds u_g' piecewise linear between the samples (a first-order hold),
whose exact integral is the trapezoidal one, while ``u_g - u_g(t0)`` integrates the continuous Eq. 4 gust;
the two differ by (omega dt)^2 / 12 relative (5e-4 for the k = 2 gust at dt = 1 ms), which would otherwise
be a systematic residual of the true model that alias terms learn to fit. (The Kuessner filter of u_g uses
the same first-order hold in the library and in the ROM; the motion terms of a free wing are ROM states,
integrated exactly.)

Targets are the measured ``dC_L(t), dC_M(t)`` themselves (dimensionless), not ``dC(t) - dC(t0)``: the
steady stage has subtracted the rest state, and the coupled ROM that scores the models starts from exactly
zero; subtracting the first (noisy) sample would put that sample's noise into the whole record.

Units: an integrated column has the unit of its term times s; the coefficients Xi are those of the
derivative form (1/s per unit of the term), so model files, equations and AIC-hat simulations are unchanged.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from svgpipe.ident.signals.series import checked_signals
from svgpipe.physics.indicial import KUESSNER_SEARS_SPARKS, WAGNER_JONES, IndicialFunction
from svgpipe.physics.reference import Reference
from svgpipe.physics.term_registry import (
    MeasuredCase,
    input_signals,
    library_signal,
    measured_order,
    running_integral,
)
from svgpipe.physics.terms import parse_term

__all__ = [
    "ANTIDERIVATIVES",
    "FORMULATIONS",
    "INTEGRAL_REQUIRED_SIGNALS",
    "INTEGRAL_TARGETS",
    "integral_column_name",
    "integral_features",
    "integral_required_signals",
    "integrated_inputs",
    "running_integral",
]

FORMULATIONS = ("integral", "derivative")
"""``library.formulation`` values: the integral form (this module) or the paper's derivative form."""

INTEGRAL_TARGETS = ("dCL", "dCM")
"""Targets of the integral form: the load increments themselves (dimensionless)."""

def _exact_inputs() -> tuple:
    """The registered inputs whose running integral is known (their ``integral``)."""
    return tuple(s for s in input_signals() if s.integral is not None)


ANTIDERIVATIVES = {s.name: s.integral_text for s in _exact_inputs()}
"""Eq. 13 input -> the signal whose change since ``t0`` is its running integral (exact, or as the ROM
integrates it); the built-in inputs' (the term registry's ``integral_text``)."""


def integral_required_signals() -> tuple[str, ...]:
    """Signals :func:`integrated_inputs` needs: those of every default input's integral (an input outside the
    default library, e.g. the apparent-mass h'''/b, is integrated when its signals are given)."""
    return measured_order({n for s in _exact_inputs() if s.default for n in s.integral_requires})


INTEGRAL_REQUIRED_SIGNALS = integral_required_signals()
"""Signals :func:`integrated_inputs` needs (no second derivative, no derivative of the loads)."""


def integral_column_name(term: str) -> str:
    """The features-table column holding the running integral of ``term``: ``"int:<term>"``."""
    return f"int:{term}"


def integrated_inputs(
    t: ArrayLike,
    signals: Mapping[str, ArrayLike],
    ref: Reference,
    *,
    wagner: IndicialFunction = WAGNER_JONES,
    kuessner: IndicialFunction = KUESSNER_SEARS_SPARKS,
) -> dict[str, NDArray[np.float64]]:
    """Running integrals from ``t[0]`` of the Eq. 13 inputs with a known one (:data:`ANTIDERIVATIVES`), keyed
    by their names (the term registry's inputs that have an ``integral``).

    ``t`` (n_t,) s; ``signals`` needs :func:`integral_required_signals` (SI, h positive up, theta nose-up,
    u_g positive up). Units: theta_dot -> rad, h_ddot_b -> 1/s, theta_ddot -> rad/s, z_W(.) like its
    input, u_g terms dimensionless.
    """
    optional = {n for s in _exact_inputs() for n in s.integral_requires if n in signals}
    tt, sig = checked_signals(t, signals, measured_order({*integral_required_signals(), *optional}),
                              "the integral form")
    case = MeasuredCase(tt, sig, ref, wagner=wagner, kuessner=kuessner)
    values = {s.name: s.integral(case) for s in _exact_inputs() if set(s.integral_requires) <= set(sig)}
    return {name: v - v[0] for name, v in values.items()}


def integral_features(
    terms: Sequence[str],
    t: ArrayLike,
    derivative_columns: NDArray[np.float64],
    exact: Mapping[str, ArrayLike],
) -> NDArray[np.float64]:
    """``I[Theta]`` (n_t, n_terms): per term its exact running integral from ``exact`` (a linear Eq. 13
    input, see :func:`integrated_inputs`) or else the trapezoidal running integral of its derivative-form
    column ``derivative_columns[:, j]`` (states, bias, products, inputs without a known integral)."""
    cols = np.asarray(derivative_columns, dtype=float)
    if cols.ndim != 2 or cols.shape[1] != len(terms):
        raise ValueError(f"derivative-form columns {cols.shape} do not match {len(terms)} terms")
    out = running_integral(cols, t)
    for j, term in enumerate(terms):
        parsed = parse_term(term)
        if parsed.is_linear and parsed.factors[0][0] in exact:
            out[:, j] = np.asarray(exact[parsed.factors[0][0]], dtype=float)
        elif parsed.is_linear and library_signal(parsed.factors[0][0]).integral is not None:
            raise ValueError(f"no exact integral given for input {term!r}")
    return out
