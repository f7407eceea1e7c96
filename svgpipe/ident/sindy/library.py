"""The SINDYc feature library: the Eq. 13 inputs of a case, the candidate terms, the feature matrix Theta.

Input data (per case, a mapping of 1-D arrays on the uniform time grid ``t`` in s, as the lead's
``library`` stage passes them from the differentiated table):

    dCL, dCM                   load-coefficient increments C - C0 (-), the states X
    h_dot, h_ddot              heave rate (m/s) and acceleration (m/s^2), h positive UP (paper Eq. 1)
    theta, theta_dot, theta_ddot   pitch (rad, nose up), rate (rad/s), acceleration (rad/s^2)
    u_g, u_g_dot               gust vertical velocity (m/s, positive up) and its rate (m/s^2)

The Eq. 13 inputs are the input signals of the term registry (:mod:`svgpipe.physics.term_registry`, which
defines how each is computed); they use the physics core's exact Wagner and Kuessner filters (zero state at
``t[0]``), each fed with the *measured* derivative of its input so that ``z'`` includes the feed-through
``phi0 y'`` without numerical differentiation:

    theta_dot         = theta'                    zW_dot_theta      = z_W'(theta)
    h_ddot_b          = h'' / b                   zW_dot_hdot_b     = z_W'(h'/b)
    theta_ddot        = theta''                   zW_dot_theta_dot  = z_W'(theta')
    ug_dot_uinf       = u_g' / u_inf              zK_dot_ug_uinf    = z_K'(u_g / u_inf)

Theta = [X, U] by default (terms ``dCL, dCM`` then the 8 inputs); optionally the bias ``1`` and the
degree-2 monomials (squares, and products when ``cross_terms``), named canonically by
:func:`svgpipe.physics.terms.term_name` (e.g. ``dCL*theta_dot``, ``h_ddot_b^2``).
Targets are ``dCL_dot, dCM_dot`` (1/s). :func:`case_features` also builds the integral (derivative-free)
form of the same regression (:mod:`svgpipe.ident.sindy.integral_form`): running integrals of the terms against
``dCL, dCM``, with the same coefficients.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from itertools import combinations_with_replacement

import numpy as np
from numpy.typing import ArrayLike, NDArray

from svgpipe.ident.signals.series import checked_signals
from svgpipe.ident.sindy.integral_form import (
    FORMULATIONS,
    INTEGRAL_TARGETS,
    integral_features,
    integrated_inputs,
)
from svgpipe.physics.indicial import KUESSNER_SEARS_SPARKS, WAGNER_JONES, IndicialFunction
from svgpipe.physics.reference import Reference
from svgpipe.physics.term_registry import (
    MeasuredCase,
    input_signals,
    library_signal,
    measured_order,
    state_signals,
)
from svgpipe.physics.terms import evaluate_terms, parse_term, term_name


def required_signals() -> tuple[str, ...]:
    """Signals :func:`eq13_inputs` needs for one case: those of every registered input."""
    return measured_order({n for s in input_signals() for n in s.requires})


REQUIRED_SIGNALS = required_signals()
"""Signals :func:`eq13_inputs` needs for one case (the built-in inputs')."""

TARGETS = ("dCL_dot", "dCM_dot")
"""Regression targets: time derivatives of the states (1/s)."""


def eq13_inputs(
    t: ArrayLike,
    signals: Mapping[str, ArrayLike],
    ref: Reference,
    *,
    wagner: IndicialFunction = WAGNER_JONES,
    kuessner: IndicialFunction = KUESSNER_SEARS_SPARKS,
) -> dict[str, NDArray[np.float64]]:
    """The control inputs of Eq. 13 for one case, keyed by the registered inputs' names (see module docstring).

    ``t`` (n_t,) s with ``t[0]`` the zero initial state of the filters (gust front at the leading edge);
    ``signals`` needs :func:`required_signals` (SI units, h positive up). Raises ``KeyError`` for a
    missing signal, ``ValueError`` for a shape mismatch.
    """
    tt, sig = checked_signals(t, signals, required_signals(), "the Eq. 13 inputs")
    case = MeasuredCase(tt, sig, ref, wagner=wagner, kuessner=kuessner)
    return {s.name: s.measured(case) for s in input_signals()}


def library_terms(
    include_states: bool = True, degree: int = 1, cross_terms: bool = True, bias: bool = False,
    all_signals: bool = False,
) -> tuple[str, ...]:
    """Candidate term names in a deterministic order: ``1`` (if bias), the linear signals
    (the registry's states if included, then its inputs), then for degree 2 the monomials
    ``s_i * s_j`` (i <= j in that order; only squares unless ``cross_terms``).

    The inputs are those of the DEFAULT library (``library.inputs``' default: the registry's signals with
    ``default=True``); ``all_signals``: every registered input, the apparent-mass jerks h'''/b and theta''' too
    (the library stage takes them all and keeps those its config names)."""
    if degree not in (1, 2):
        raise ValueError(f"library degree must be 1 or 2, got {degree}")
    inputs = tuple(s for s in input_signals() if all_signals or s.default)
    base = tuple(s.name for s in (state_signals() if include_states else ()) + inputs)
    names = ["1"] if bias else []
    names += list(base)
    if degree == 2:
        for a, c in combinations_with_replacement(base, 2):
            if a == c or cross_terms:
                names.append(term_name(f"{a}*{c}"))
    return tuple(names)


def feature_matrix(terms: Sequence[str], signals: Mapping[str, ArrayLike]) -> NDArray[np.float64]:
    """Theta (n_t, n_terms): the terms evaluated on ``signals`` (states + Eq. 13 inputs, 1-D arrays)."""
    return evaluate_terms(list(terms), {k: np.asarray(v, dtype=float) for k, v in signals.items()})


def negligible_columns(theta: ArrayLike, names: Sequence[str], rtol: float = 1e-10) -> list[str]:
    """Names of columns that are not finite, identically zero or whose 2-norm is below ``rtol`` times
    the largest column norm (over the data given, e.g. all training cases stacked): to be dropped, with
    a warning, before STLSQ so that normalizing columns never divides by zero."""
    th = np.asarray(theta, dtype=float)
    if th.ndim != 2 or th.shape[1] != len(names):
        raise ValueError(f"Theta shape {th.shape} does not match {len(names)} names")
    finite = np.isfinite(th).all(axis=0)
    norms = np.where(finite, np.linalg.norm(np.where(np.isfinite(th), th, 0.0), axis=0), 0.0)
    top = norms.max() if norms.size else 0.0
    bad = ~finite | (norms <= rtol * top) | (norms == 0.0)
    return [n for n, b in zip(names, bad, strict=True) if b]


def case_features(
    t: ArrayLike,
    signals: Mapping[str, ArrayLike],
    ref: Reference,
    terms: Sequence[str],
    *,
    wagner: IndicialFunction = WAGNER_JONES,
    kuessner: IndicialFunction = KUESSNER_SEARS_SPARKS,
    formulation: str = "derivative",
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(Theta (n_t, n_terms), Y (n_t, 2))`` of one case, the regression ``Y ~ Theta Xi``.

    ``formulation="derivative"`` (the paper's): the terms over the states and the Eq. 13 inputs, and the
    targets :data:`TARGETS` (``signals`` also needs ``dCL, dCM, dCL_dot, dCM_dot``).
    ``formulation="integral"``: the running integrals of the terms from ``t[0]`` and the targets
    ``dCL, dCM`` (:mod:`svgpipe.ident.sindy.integral_form`; ``signals`` needs ``dCL, dCM`` and
    :data:`~svgpipe.ident.sindy.integral_form.INTEGRAL_REQUIRED_SIGNALS`, plus the derivative-form signals only
    when a term other than a state or a linear input is in ``terms``). Same Xi in both forms.
    """
    if formulation == "derivative":
        inputs = eq13_inputs(t, signals, ref, wagner=wagner, kuessner=kuessner)
        theta = feature_matrix(terms, {**_states(signals), **inputs})
        y = np.column_stack([np.asarray(signals[k], dtype=float) for k in TARGETS])
        return theta, y
    if formulation != "integral":
        raise ValueError(f"unknown formulation {formulation!r}; use one of {', '.join(FORMULATIONS)}")
    exact = integrated_inputs(t, signals, ref, wagner=wagner, kuessner=kuessner)
    states = _states(signals)
    parsed = [parse_term(term) for term in terms]
    quadrature = [j for j, p in enumerate(parsed) if not (p.is_linear and p.factors[0][0] in exact)]
    cols = np.zeros((np.asarray(t).shape[0], len(terms)))
    if quadrature:
        needs_inputs = any(library_signal(name).kind == "input" for j in quadrature for name, _ in parsed[j].factors)
        inputs = eq13_inputs(t, signals, ref, wagner=wagner, kuessner=kuessner) if needs_inputs else {}
        cols[:, quadrature] = feature_matrix([terms[j] for j in quadrature], {**states, **inputs})
    theta = integral_features(terms, t, cols, exact)
    y = np.column_stack([np.asarray(signals[k], dtype=float) for k in INTEGRAL_TARGETS])
    return theta, y


def _states(signals: Mapping[str, ArrayLike]) -> dict[str, NDArray[np.float64]]:
    """The registered states present in ``signals``, as float arrays."""
    return {s.name: np.asarray(signals[s.name], dtype=float) for s in state_signals() if s.name in signals}


def targets_of(formulation: str) -> tuple[str, ...]:
    """The regression targets of a formulation: :data:`TARGETS` (derivative) or ``dCL, dCM`` (integral)."""
    return INTEGRAL_TARGETS if formulation == "integral" else TARGETS


def features_of_cases(
    cases: Mapping[str, Mapping[str, ArrayLike]],
    ref: Reference,
    terms: Sequence[str],
    *,
    formulation: str = "derivative",
    wagner: IndicialFunction = WAGNER_JONES,
    kuessner: IndicialFunction = KUESSNER_SEARS_SPARKS,
) -> dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]]:
    """:func:`case_features` of every case: ``{case_id: (Theta, Y)}`` from ``{case_id: signals}`` (each
    with its time ``t`` in s; the filters start at ``t[0]``)."""
    out = {}
    for cid, sig in cases.items():
        t = np.asarray(sig["t"], dtype=float)
        out[cid] = case_features(t - t[0], sig, ref, terms, wagner=wagner, kuessner=kuessner,
                                 formulation=formulation)
    return out
