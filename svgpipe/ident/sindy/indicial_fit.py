"""``library.indicial: fit``: the Wagner and Kuessner functions fitted to the data around the sparse regression.

The library's filters z_W, z_K use indicial functions ``phi(s) = 1 - sum_i A_i exp(-beta_i s)`` (s reduced
time, :mod:`svgpipe.physics.indicial`), by default R.T. Jones' Wagner and Sears-Sparks' Kuessner
approximations. Here their amplitudes and rates are nonlinear parameters, constrained to the physical end
values (phi(inf) = 1 by the form; phi(0+) = 0.5 for Wagner, psi(0) = 0 for Kuessner, exactly as the theory
and both classical approximations have them; monotone: A_i > 0)::

    A_i = (1 - phi(0)) softmax(a)_i,   beta_i = exp(b_i)        (2 n - 1 free parameters for n terms)

Variable projection (Golub and Pereyra): for given indicial parameters the coefficients Xi on the selected
support are linear, so they are projected out by weighted least squares, and the outer problem over (a, b)
minimises the residual of the INTEGRAL form of the regression on that support
(:mod:`svgpipe.ident.sindy.indicial_varpro`: each case's and state's error normalized by its energy, so
sum r^2 is the mean per-state relative error, like ``aic_errors: per-state``), whatever the library's
formulation: derivative-free, and for a stable model the integral-form error is the simulation error
without a simulation. ``scipy.optimize.least_squares`` (trust region reflective) runs the outer problem with
the EXACT Jacobian (the filters are linear in their inputs: forward sensitivities cost one extra filter pass
per rate); only the functions whose filtered terms are in the support are fitted.

Identifiable steady gain: phi(inf) = psi(inf) = 1 by the form, so a filtered term's coefficient IS its steady
gain; and the rates stay within what the data resolve (:func:`resolved_rates`): no time constant longer
than the longest fitting case (a slower mode never settles in the data, so its amplitude would trade off
against the coefficient: the steady gain would be an extrapolation), none shorter than the time step.

Start: a 2-term fit starts from the classical approximation, a longer one from the best n-term least-squares
approximation of the EXACT function (Wagner from Theodorsen's C(k), Kuessner from Sears' function;
:func:`exact_approximation`): no start depends on the data's generator. Rounds: a screening fit (12 evaluations)
around :func:`filtered_support` gives the grid the functions to select a support with; the fit around that support
starts again from the exact approximation (a start carrying the filtered support's shape fell into a degenerate
minimum on issue 26's second free truth); later rounds start warm from the last converged fit. Hold: the filters
of the fit, and the grid's features with the fitted functions, hold the inputs as their cubic spline
(:mod:`svgpipe.ident.sindy.indicial_varpro`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from svgpipe.physics.indicial import (
    KUESSNER_SEARS_SPARKS,
    WAGNER_JONES,
    IndicialFunction,
    kuessner_exact,
    wagner_exact,
)

__all__ = [
    "END_VALUES",
    "IndicialFitResult",
    "exact_approximation",
    "filtered_support",
    "fit_indicial",
    "from_parameters",
    "parameter_jacobian",
    "refine_indicial",
    "resolved_rates",
    "reselect_with_fitted_indicial",
    "to_parameters",
    "uses_filter",
]

END_VALUES = {"wagner": 0.5, "kuessner": 0.0}
"""phi(0+) of each function (the constraint); phi(inf) = 1 for both."""

CLASSICAL = {"wagner": WAGNER_JONES, "kuessner": KUESSNER_SEARS_SPARKS}


def uses_filter(terms: Sequence[str], support: NDArray[np.bool_], kind: str) -> bool:
    """Whether a term filtered by ``kind`` (``"wagner"``: ``zW_*``, ``"kuessner"``: ``zK_*``) is in the
    support (2, n_terms) (a factor of a product term counts)."""
    prefix = "zW_" if kind == "wagner" else "zK_"
    used = np.asarray(support, dtype=bool).any(axis=0)
    return any(u and prefix in t for t, u in zip(terms, used, strict=True))


def n_parameters(n_terms: int, phi0: float | None) -> int:
    """Free parameters of an ``n_terms`` function: n - 1 amplitude logits, n log rates, and the logit of
    phi(0+) when it is free (``phi0 is None``)."""
    return 2 * n_terms - 1 + (phi0 is None)


def to_parameters(fn: IndicialFunction, phi0: float | None) -> NDArray[np.float64]:
    """The parameters of ``fn`` (:func:`n_parameters`); ValueError if ``fn`` does not have phi(0+) =
    ``phi0`` (when fixed) or has a non-positive amplitude or phi(0+) outside (0, 1) (when free)."""
    amps = np.asarray(fn.amplitudes, dtype=float)
    if np.any(amps <= 0) or (phi0 is not None and abs(fn.phi0 - phi0) > 1e-9):
        raise ValueError(f"{fn.name}: needs positive amplitudes and phi(0) = {phi0}, has {fn.phi0:.6g}")
    out = [np.log(amps / amps[0])[1:], np.log(np.asarray(fn.rates, dtype=float))]
    if phi0 is None:
        f0 = min(max(fn.phi0, 0.02), 0.98)  # off the flat ends of the logistic, so that it can move
        out.append(np.array([np.log(f0 / (1.0 - f0))]))
    return np.concatenate(out)


def from_parameters(p: NDArray[np.float64], n_terms: int, phi0: float | None, name: str) -> IndicialFunction:
    """The indicial function of parameters ``p`` (:func:`n_parameters`): A_i = (1 - phi0) softmax(a)_i,
    beta_i = exp(b_i), phi0 fixed or the logistic of the last parameter."""
    p = np.asarray(p, dtype=float)
    logits = np.concatenate([[0.0], p[: n_terms - 1]])
    w = np.exp(logits - logits.max())
    f0 = float(1.0 / (1.0 + np.exp(-p[2 * n_terms - 1]))) if phi0 is None else phi0
    amps = (1.0 - f0) * w / w.sum()
    rates = np.exp(p[n_terms - 1:2 * n_terms - 1])
    return IndicialFunction(name, tuple(amps), tuple(rates), hold="cubic")


@lru_cache(maxsize=16)
def exact_approximation(kind: str, n_terms: int, s_max: float = 60.0) -> IndicialFunction:
    """The best ``n_terms`` approximation (least squares on a log-spaced grid of 0.05 <= s <= s_max, the
    end values of :data:`END_VALUES`) of the exact Wagner or Kuessner function; for ``n_terms = 2`` the
    classical approximation is returned as it is."""
    if n_terms == 2:
        return CLASSICAL[kind]
    from scipy.optimize import least_squares  # lazy: scipy.optimize costs CLI start-up

    s = np.geomspace(0.05, s_max, 120)
    target = (wagner_exact if kind == "wagner" else kuessner_exact)(s)
    phi0 = END_VALUES[kind]
    rates0 = np.geomspace(0.05, 2.5, n_terms)
    p0 = np.concatenate([np.zeros(n_terms - 1), np.log(rates0)])
    res = least_squares(lambda p: from_parameters(p, n_terms, phi0, kind)(s) - target, p0, method="trf")
    return from_parameters(res.x, n_terms, phi0, f"{kind}_exact_{n_terms}term")


@dataclass(frozen=True)
class IndicialFitResult:
    """The fitted functions (the classical ones where not fitted), the inner coefficients at the optimum,
    the per-state mean relative simulation error at the start and at the end, and the optimizer's record."""

    wagner: IndicialFunction
    kuessner: IndicialFunction
    coefficients: NDArray[np.float64]
    error_start: float
    error_end: float
    fitted: tuple[str, ...]
    record: dict[str, Any] = field(default_factory=dict)


def parameter_jacobian(p: NDArray[np.float64], n_terms: int, phi0: float | None
                       ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(dA/dp (n, m), dbeta/dp (n, m))`` of :func:`from_parameters` at ``p`` (m = :func:`n_parameters`)."""
    p = np.asarray(p, dtype=float)
    m = n_parameters(n_terms, phi0)
    logits = np.concatenate([[0.0], p[: n_terms - 1]])
    w = np.exp(logits - logits.max())
    w = w / w.sum()
    f0 = float(1.0 / (1.0 + np.exp(-p[2 * n_terms - 1]))) if phi0 is None else phi0
    amps = (1.0 - f0) * w
    d_amp = np.zeros((n_terms, m))
    for j in range(1, n_terms):  # A_i = (1 - f0) softmax_i: dA_i/da_j = A_i (delta_ij - w_j)
        d_amp[:, j - 1] = amps * ((np.arange(n_terms) == j) - w[j])
    if phi0 is None:
        d_amp[:, m - 1] = -w * f0 * (1.0 - f0)
    d_rate = np.zeros((n_terms, m))
    d_rate[np.arange(n_terms), n_terms - 1 + np.arange(n_terms)] = np.exp(p[n_terms - 1:2 * n_terms - 1])
    return d_amp, d_rate


def resolved_rates(durations_s: Sequence[float], dt: float, time_scale: float) -> tuple[float, float]:
    """``(beta_min, beta_max)`` (per unit reduced time) the data resolve: the slowest mode's time constant no
    longer than the longest case (``1 / s_max``, s_max its reduced duration), the fastest no shorter than
    the time step (``1 / (time_scale dt)``, s per step); within the optimizer's 1e-4 .. 1e2."""
    s_max = max(float(d) for d in durations_s) * time_scale
    return max(1e-4, 1.0 / s_max), min(1e2, 1.0 / (time_scale * dt))


def fit_indicial(
    residual_model: Callable[[IndicialFunction, IndicialFunction], tuple],
    *,
    fit: Sequence[str],
    n_terms: Mapping[str, int],
    ends: Mapping[str, float | None] = END_VALUES,
    start: Mapping[str, IndicialFunction] | None = None,
    max_nfev: int = 60,
    rates: tuple[float, float] = (1e-4, 1e2),
    progress: Callable[[int, int], None] | None = None,
) -> IndicialFitResult:
    """Outer least squares over the indicial parameters of the functions named in ``fit``.

    ``residual_model(wagner, kuessner)`` -> ``(r, xi)`` or ``(r, xi, jac)``: the residual vector of the
    model whose coefficients xi (2, n_terms) are the inner least-squares fit with those functions, and
    optionally ``jac = {kind: dr/d(amplitudes, rates)}`` (n_residuals, 2 n) of each fitted function (then the
    outer problem uses the exact Jacobian, else finite differences). ``n_terms[kind]``: exponential terms
    per fitted function; ``ends[kind]``: phi(0+) held at that value (default the physical
    :data:`END_VALUES`) or fitted (None); ``start``: initial functions (default :func:`exact_approximation`,
    its rates clipped into ``rates``); ``rates``: (min, max) of every fitted rate (:func:`resolved_rates`);
    ``progress(done, to_do)``: called after every residual evaluation. Returns the fitted functions and errors.
    """
    from scipy.optimize import least_squares  # lazy: scipy.optimize costs CLI start-up

    kinds = [k for k in ("wagner", "kuessner") if k in fit]
    fns = {k: (start or {}).get(k) or (exact_approximation(k, n_terms[k]) if k in kinds else CLASSICAL[k])
           for k in ("wagner", "kuessner")}
    if not kinds:
        r, xi = residual_model(fns["wagner"], fns["kuessner"])[:2]
        err = float(r @ r)
        return IndicialFitResult(fns["wagner"], fns["kuessner"], xi, err, err, (), {"nfev": 1})
    sizes = [n_parameters(n_terms[k], ends[k]) for k in kinds]
    p0 = np.concatenate([to_parameters(fns[k], ends[k]) for k in kinds])

    def unpack(p: NDArray[np.float64]) -> dict[str, IndicialFunction]:
        out = dict(fns)
        pos = 0
        for k, m in zip(kinds, sizes, strict=True):
            out[k] = from_parameters(p[pos:pos + m], n_terms[k], ends[k], f"{k}_fitted")
            pos += m
        return out

    cache: dict[bytes, tuple] = {}
    calls = [0]

    def evaluate(p: NDArray[np.float64]) -> tuple:
        key = np.asarray(p, dtype=float).tobytes()
        if key not in cache:
            cache.clear()
            f = unpack(p)
            cache[key] = tuple(residual_model(f["wagner"], f["kuessner"]))
            calls[0] += 1
            if progress is not None:
                progress(calls[0], max_nfev)
        return cache[key]

    def fun(p: NDArray[np.float64]) -> NDArray[np.float64]:
        return evaluate(p)[0]

    def jac(p: NDArray[np.float64]) -> NDArray[np.float64]:
        raw = evaluate(p)[2]
        parts, pos = [], 0
        for k, m in zip(kinds, sizes, strict=True):
            d_amp, d_rate = parameter_jacobian(p[pos:pos + m], n_terms[k], ends[k])
            n = n_terms[k]
            parts.append(raw[k][:, :n] @ d_amp + raw[k][:, n:] @ d_rate)
            pos += m
        return np.concatenate(parts, axis=1)

    first = evaluate(p0)
    analytic = len(first) > 2

    # logits on a unit scale, rates on a log scale within ``rates``
    def box(k: str, side: float) -> NDArray[np.float64]:
        parts = [np.full(n_terms[k] - 1, 20.0 * side), np.full(n_terms[k], np.log(rates[1] if side > 0 else rates[0]))]
        return np.concatenate(parts + ([np.array([20.0 * side])] if ends[k] is None else []))

    lo = np.concatenate([box(k, -1.0) for k in kinds])
    hi = np.concatenate([box(k, 1.0) for k in kinds])
    x0 = np.clip(p0, lo + 1e-9, hi - 1e-9)
    r0 = first[0] if np.array_equal(x0, p0) else fun(x0)
    from threadpoolctl import threadpool_limits  # tall thin QR/SVD: threaded BLAS only oversubscribes the cores

    with threadpool_limits(limits=1, user_api="blas"):
        res = least_squares(fun, x0, jac=jac if analytic else "2-point", bounds=(lo, hi), method="trf",
                            diff_step=None if analytic else 1e-4, x_scale=1.0, max_nfev=max_nfev, ftol=1e-10,
                            xtol=1e-10, gtol=1e-12)
    best = unpack(res.x)
    r1, xi = evaluate(res.x)[:2]
    record = {"nfev": int(res.nfev), "njev": int(res.njev or 0), "evaluations": calls[0], "status": int(res.status),
              "message": str(res.message), "jacobian": "exact" if analytic else "finite differences",
              "rate_bounds": [float(rates[0]), float(rates[1])],
              "start": {k: {"amplitudes": list(fns[k].amplitudes), "rates": list(fns[k].rates)} for k in kinds}}
    return IndicialFitResult(best["wagner"], best["kuessner"], xi, float(r0 @ r0), float(r1 @ r1),
                             tuple(kinds), record)


def refine_indicial(
    support: NDArray[np.bool_],
    terms: Sequence[str],
    signals: Mapping[str, Mapping[str, NDArray[np.float64]]],
    ref: Any,
    *,
    n_terms: Mapping[str, int],
    ends: Mapping[str, float | None] = END_VALUES,
    rates: tuple[float, float] | None = None,
    start: Mapping[str, IndicialFunction] | None = None,
    max_nfev: int = 60,
    progress: Callable[[int, int], None] | None = None,
) -> IndicialFitResult:
    """Variable projection around a fixed support (module docstring).

    ``signals``: ``{case_id: {signal: (n_t,) array}}`` of the fitting cases (the derivatives table's
    columns, ``t`` in s; dC_L, dC_M, h_dot, theta, theta_dot, u_g, u_g_dot, and the second derivatives
    when a product with a filtered factor is in the support); ``support`` (2, n_terms) over ``terms``.
    Fits the functions whose filtered terms are in ``support``; ``rates`` default :func:`resolved_rates` of
    the cases. The inner fit is the weighted least squares on ``support`` of the integral form.
    """
    from svgpipe.ident.sindy.indicial_varpro import EquationError

    sup = np.asarray(support, dtype=bool)
    if rates is None:
        ts = [np.asarray(sig["t"], dtype=float) for sig in signals.values()]
        rates = resolved_rates([t[-1] - t[0] for t in ts], float(min(np.median(np.diff(t)) for t in ts)),
                               ref.time_scale)
    error = EquationError(signals, ref, terms, sup)
    fit = [k for k in ("wagner", "kuessner") if uses_filter(terms, sup, k)]

    def residual_model(w: IndicialFunction, k: IndicialFunction) -> tuple[NDArray, NDArray, dict]:
        return error({"wagner": w, "kuessner": k}, fit)

    return fit_indicial(residual_model, fit=fit, n_terms=n_terms, ends=ends, start=start, max_nfev=max_nfev,
                        rates=rates, progress=progress)


@dataclass(frozen=True)
class Reselection:
    """:func:`reselect_with_fitted_indicial`'s outcome: the grid outcome with the fitted functions, the fit,
    and a JSON-able note for the manifest."""

    outcome: Any
    fit: IndicialFitResult
    note: dict[str, Any]


SCREENING_NFEV, MAX_NFEV = 12, 100
"""Residual evaluations of the first (screening) fit around :func:`filtered_support` and of every later fit."""

FUNCTION_TOLERANCE = 5e-3
"""Largest change of a fitted function (max over the data's reduced time; 1 % of the range 0.5 .. 1 of a Wagner
function) below which a round settles: the grid would select the last support again (issue 26's free truths:
changes of 0.001 - 0.0012 after a support lost its extra terms, same selection)."""


def function_change(a: IndicialFitResult, b: IndicialFitResult, s_max: float) -> float:
    """max over 0 <= s <= s_max of |phi_a(s) - phi_b(s)| for the Wagner and the Kuessner functions of two fits."""
    s = np.linspace(0.0, s_max, 512)
    return float(max(np.abs(a.wagner(s) - b.wagner(s)).max(), np.abs(a.kuessner(s) - b.kuessner(s)).max()))


def selected_score(outcome: Any) -> float:
    """The criterion value (mean over folds) of a grid outcome's selected point."""
    from svgpipe.ident.sindy.selection import artifact_tables

    _, summary = artifact_tables(outcome)
    return float(summary.loc[summary["selected"], "mean_aic_hat"].iloc[0])


def filtered_support(terms: Sequence[str]) -> NDArray[np.bool_]:
    """The support (2, n_terms) of every linear filtered term (``zW_*``, ``zK_*``) in both equations: the first
    support the functions are fitted around, the aerodynamics that carry them and nothing the classical
    functions' model-form error would add (a grid on the classical functions selects terms that make up for
    their shape, and around such a support the functions are not identifiable)."""
    row = np.array([t.startswith(("zW_", "zK_")) and "*" not in t and "^" not in t for t in terms], dtype=bool)
    return np.vstack([row, row])


def reselect_with_fitted_indicial(
    outcome: Any,
    library: Mapping[str, Any],
    signals: Mapping[str, Mapping[str, NDArray[np.float64]]],
    fit_cases: Sequence[Any],
    terms: Sequence[str],
    ref: Any,
    structure: Any,
    rom: Mapping[str, Any],
    run_grid: Callable[[Mapping[str, tuple[NDArray, NDArray]], Any], Any],
    progress: Callable[..., Iterator[Any]] | None = None,
) -> Reselection:
    """The sindy-grid step of ``library.indicial: fit``: fit the functions (:func:`refine_indicial` on every
    training case: ``signals`` per case id, ``fit_cases`` their EvalCase in the same order) around the min-AIC
    support of ``outcome`` or, when None, around :func:`filtered_support` (a screening fit), then
    ``run_grid(features, simulator)`` on the fitted functions (``rom``: the coupled ROM's keywords); while the
    grid's support is new, fit around it and rerun the grid (unless the functions moved by less than
    :data:`FUNCTION_TOLERANCE`), at most 3 fits; returns the round whose selected model scores best
    (:func:`selected_score`; the screening round only when alone), the note records every round.
    ``library``: ``library.json``; ``progress``: ``ctx.progress`` (evaluations done / to do, time left)."""
    from svgpipe.ident.sindy.indicial_varpro import cubic
    from svgpipe.ident.sindy.library import features_of_cases
    from svgpipe.ident.sindy.simulator import CoupledRomSimulator

    spec = library.get("indicial", {})
    formulation = str(library.get("formulation", "derivative"))
    ids = list(signals)
    max_rounds = 3

    def make_sim(w: IndicialFunction, k: IndicialFunction) -> Any:
        return CoupledRomSimulator(tuple(terms), structure, ref, dict(rom) | {"wagner": w, "kuessner": k})

    def features(w: IndicialFunction, k: IndicialFunction) -> dict[str, tuple[NDArray, NDArray]]:
        return features_of_cases({c: signals[c] for c in ids}, ref, terms, formulation=formulation,
                                 wagner=cubic(w), kuessner=cubic(k))  # the fit's hold (indicial_varpro)

    s_max = max(c.t[-1] - c.t[0] for c in fit_cases) * ref.time_scale
    rates = resolved_rates([c.t[-1] - c.t[0] for c in fit_cases],
                           float(min(np.median(np.diff(c.t)) for c in fit_cases)), ref.time_scale)
    n_terms = {"wagner": int(spec.get("wagner_terms", 3)), "kuessner": int(spec.get("kuessner_terms", 3))}
    ends = {"wagner": spec.get("wagner_phi0", END_VALUES["wagner"]),
            "kuessner": spec.get("kuessner_psi0", END_VALUES["kuessner"])}
    outcome_given = outcome
    first = filtered_support(terms) if outcome is None else np.asarray(outcome.min_aic.support, dtype=bool)
    support, seen, start = first, [first], None
    rounds: list[dict[str, Any]] = []
    fit, settled = None, False
    graded: list[tuple[float, Any, IndicialFitResult]] = []  # (selected score, grid outcome, fit) per round
    for r in range(max_rounds):
        # the first fit, around the filtered support, only screens: its functions pick the support the next
        # fit is made around, from the exact functions' approximation (module docstring)
        max_nfev = SCREENING_NFEV if r == 0 and outcome_given is None else MAX_NFEV
        ticks = iter(progress(range(max_nfev), total=max_nfev, label=f"indicial fit {r + 1} (residual evaluations)")) \
            if progress is not None else None
        this = refine_indicial(support, terms, {c: signals[c] for c in ids}, ref, n_terms=n_terms, ends=ends,
                               rates=rates, start=start, max_nfev=max_nfev,
                               progress=(lambda done, to_do, it=ticks: next(it, None)) if ticks is not None else None)
        for _ in ticks or ():  # the fit converged before max_nfev: close the bar
            pass
        if not this.fitted and fit is not None:
            settled = True  # the last grid's support uses no filtered term: its outcome and functions stand
            break
        fit = this
        rounds.append({"fitted": list(fit.fitted), "nfev": fit.record.get("nfev"),
                       "error_start": fit.error_start, "error_end": fit.error_end,
                       "support_terms": int(np.asarray(support).sum())})
        if not fit.fitted:  # nothing to fit: the grid with the classical functions (no grid ran yet)
            outcome, settled = run_grid(features(fit.wagner, fit.kuessner), make_sim(fit.wagner, fit.kuessner)), True
            break
        if graded:  # functions that moved by less than FUNCTION_TOLERANCE would give the last grid's outcome again
            rounds[-1]["function_change"] = change = function_change(graded[-1][2], fit, s_max)
            if change < FUNCTION_TOLERANCE:
                fit, settled = graded[-1][2], True
                break
        outcome = run_grid(features(fit.wagner, fit.kuessner), make_sim(fit.wagner, fit.kuessner))
        support = outcome.min_aic.support
        graded.append((selected_score(outcome), outcome, fit))
        rounds[-1]["score"] = graded[-1][0]
        if any(np.array_equal(support, s) for s in seen):
            settled = True  # the support the functions were fitted around (or an earlier one) again
            break
        seen.append(support)
        if max_nfev == MAX_NFEV:  # a converged fit's functions start the next (a screening fit's would not: they
            start = {"wagner": fit.wagner, "kuessner": fit.kuessner}  # carry the filtered support's shape)
    if fit is None:  # max_rounds < 1
        raise ValueError("reselect_with_fitted_indicial needs at least one round")
    chosen = len(graded) - 1
    if graded:  # the functions are part of the model: the round whose selected model scores best (same data,
        # folds, criterion and number of function parameters in every round), the screening round only when alone
        skip = 1 if outcome_given is None and len(graded) > 1 else 0
        chosen = skip + int(np.argmin([g[0] for g in graded[skip:]]))
        _, outcome, fit = graded[chosen]
    note = {"fitted": list(fit.fitted), "mean_relative_error_start": rounds[0]["error_start"],
            "mean_relative_error_end": fit.error_end, "error": "integral-form equation error, per state",
            "nfev": sum(int(x["nfev"] or 0) for x in rounds), "jacobian": fit.record.get("jacobian"),
            "rate_bounds": list(rates), "rounds": rounds, "chosen_round": chosen + 1,
            "settled": settled, "hold": "cubic",
            "wagner": {"amplitudes": list(fit.wagner.amplitudes), "rates": list(fit.wagner.rates)},
            "kuessner": {"amplitudes": list(fit.kuessner.amplitudes), "rates": list(fit.kuessner.rates)}}
    return Reselection(outcome, fit, note)
