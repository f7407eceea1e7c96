"""The sindy-grid step of ``library.indicial: fit`` as it was before issue 32 (commit 456c6e4), kept as the
baseline of ``bench/bench_indicial.py``: the outer problem on the coupled-ROM simulation error with a
finite-difference Jacobian. Not part of the package.

Its original docstring follows.

``library.indicial: fit``: the Wagner and Kuessner functions fitted to the data around the sparse regression.

The library's filters z_W, z_K use indicial functions ``phi(s) = 1 - sum_i A_i exp(-beta_i s)`` (s reduced
time, :mod:`svgpipe.physics.indicial`), by default R.T. Jones' Wagner and Sears-Sparks' Kuessner
approximations. Here their amplitudes and rates are nonlinear parameters, constrained to the physical end
values (phi(inf) = 1 by the form; phi(0+) = 0.5 for Wagner, psi(0) = 0 for Kuessner, exactly as the theory
and both classical approximations have them; monotone: A_i > 0)::

    A_i = (1 - phi(0)) softmax(a)_i,   beta_i = exp(b_i)        (2 n - 1 free parameters for n terms)

Variable projection (Golub and Pereyra): for given indicial parameters the coefficients Xi on the selected
support are linear, so they are projected out by least squares on the regression of the library's
formulation (the inner problem, the unbiased STLSQ refit on a fixed support), and the outer problem over
(a, b) minimises the SIMULATION error of the resulting model, the quantity the model-selection criterion
scores: the coupled ROM simulated from zero initial condition on every fitting case, each state's error
normalized by its energy (so sum r^2 = the mean per-state relative error, like ``aic_errors: per-state``).
``scipy.optimize.least_squares`` (trust region reflective, finite-difference Jacobian) does the outer
problem; only the functions whose filtered terms are in the support are fitted.

Start: a 2-term fit starts from the classical approximation; a 3-term (or longer) fit from the best
n-term least-squares approximation of the EXACT function (Wagner from Theodorsen's C(k), Kuessner from
Sears' function; :func:`exact_approximation`), so no start depends on the data's generator.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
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
    "fit_indicial",
    "from_parameters",
    "refine_indicial",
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
    return IndicialFunction(name, tuple(amps), tuple(rates))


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


def fit_indicial(
    residual_model: Callable[[IndicialFunction, IndicialFunction], tuple[NDArray[np.float64], NDArray[np.float64]]],
    *,
    fit: Sequence[str],
    n_terms: Mapping[str, int],
    ends: Mapping[str, float | None] = END_VALUES,
    start: Mapping[str, IndicialFunction] | None = None,
    max_nfev: int = 60,
) -> IndicialFitResult:
    """Outer least squares over the indicial parameters of the functions named in ``fit``.

    ``residual_model(wagner, kuessner)`` -> ``(r, xi)``: the normalized simulation residual vector of the
    model whose coefficients xi (2, n_terms) are the inner least-squares fit with those functions (the
    caller builds the library, projects xi out and simulates; a diverged simulation returns a large finite
    residual). ``n_terms[kind]``: exponential terms per fitted function; ``ends[kind]``: phi(0+) held at
    that value (default the physical :data:`END_VALUES`) or fitted (None); ``start``: initial functions
    (default :func:`exact_approximation`). Returns the fitted functions and errors.
    """
    from scipy.optimize import least_squares  # lazy: scipy.optimize costs CLI start-up

    kinds = [k for k in ("wagner", "kuessner") if k in fit]
    fns = {k: (start or {}).get(k) or (exact_approximation(k, n_terms[k]) if k in kinds else CLASSICAL[k])
           for k in ("wagner", "kuessner")}
    if not kinds:
        r, xi = residual_model(fns["wagner"], fns["kuessner"])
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

    def fun(p: NDArray[np.float64]) -> NDArray[np.float64]:
        f = unpack(p)
        return residual_model(f["wagner"], f["kuessner"])[0]

    r0 = fun(p0)
    # rates live on a log scale, logits on a unit scale; bounds keep rates within 1e-4..1e2 per semichord
    def box(k: str, side: float) -> NDArray[np.float64]:
        parts = [np.full(n_terms[k] - 1, 20.0 * side), np.full(n_terms[k], np.log(1e2 if side > 0 else 1e-4))]
        return np.concatenate(parts + ([np.array([20.0 * side])] if ends[k] is None else []))

    lo = np.concatenate([box(k, -1.0) for k in kinds])
    hi = np.concatenate([box(k, 1.0) for k in kinds])
    res = least_squares(fun, np.clip(p0, lo + 1e-9, hi - 1e-9), bounds=(lo, hi), method="trf",
                        diff_step=1e-4, x_scale=1.0, max_nfev=max_nfev, ftol=1e-10, xtol=1e-10, gtol=1e-12)
    best = unpack(res.x)
    r1, xi = residual_model(best["wagner"], best["kuessner"])
    record = {"nfev": int(res.nfev), "status": int(res.status), "message": str(res.message),
              "start": {k: {"amplitudes": list(fns[k].amplitudes), "rates": list(fns[k].rates)} for k in kinds}}
    return IndicialFitResult(best["wagner"], best["kuessner"], xi, float(r0 @ r0), float(r1 @ r1),
                             tuple(kinds), record)


def refine_indicial(
    support: NDArray[np.bool_],
    terms: Sequence[str],
    features_of: Callable[[IndicialFunction, IndicialFunction], Mapping[str, tuple[NDArray, NDArray]]],
    simulate: Callable[[NDArray[np.float64], IndicialFunction, IndicialFunction], tuple[list[NDArray], NDArray]],
    measured: Sequence[NDArray[np.float64]],
    *,
    n_terms: Mapping[str, int],
    ends: Mapping[str, float | None] = END_VALUES,
    max_nfev: int = 60,
) -> IndicialFitResult:
    """Variable projection around a fixed support (module docstring).

    ``features_of(wagner, kuessner)`` -> ``{case_id: (Theta, Y)}`` of the fitting cases (the library's
    formulation, columns over ``terms``); ``simulate(coefficients (2, n_terms), wagner, kuessner)`` ->
    ``(xhat list (n_t_i, 2) per case, diverged (n_cases,))`` with the same cases in the order of
    ``measured`` (the measured [dC_L, dC_M] (n_t_i, 2)). Fits the functions whose filtered terms are in
    ``support``; the inner fit is the unbiased least squares on ``support``.
    """
    from svgpipe.ident.sindy.stlsq import LsqData, refit_support

    sup = np.asarray(support, dtype=bool)
    scale = [np.sqrt(np.sum(np.asarray(x, dtype=float) ** 2, axis=0)) for x in measured]
    n_res = sum(np.asarray(x).size for x in measured)
    norm = np.sqrt(len(measured) * 2.0)

    def residual_model(w: IndicialFunction, k: IndicialFunction) -> tuple[NDArray, NDArray]:
        feats = features_of(w, k)
        lsq = LsqData.combine([LsqData.from_arrays(th, y) for th, y in feats.values()])
        xi = refit_support(*lsq.gram, sup, lsq=lsq)
        xhat, diverged = simulate(xi, w, k)
        if np.any(diverged) or not all(np.isfinite(xh).all() for xh in xhat):
            return np.full(n_res, 1e3 / np.sqrt(n_res)), xi
        parts = [((np.asarray(x, dtype=float) - xh) / np.where(sc > 0, sc, 1.0)).ravel() / norm
                 for x, xh, sc in zip(measured, xhat, scale, strict=True)]
        return np.concatenate(parts), xi

    fit = [k for k in ("wagner", "kuessner") if uses_filter(terms, sup, k)]
    return fit_indicial(residual_model, fit=fit, n_terms=n_terms, ends=ends, max_nfev=max_nfev)


@dataclass(frozen=True)
class Reselection:
    """:func:`reselect_with_fitted_indicial`'s outcome: the grid outcome with the fitted functions, the fit,
    and a JSON-able note for the manifest."""

    outcome: Any
    fit: IndicialFitResult
    note: dict[str, Any]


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
) -> Reselection:
    """The sindy-grid step of ``library.indicial: fit``: fit the indicial functions around the min-AIC
    support of ``outcome`` (:func:`refine_indicial` on every training case: ``signals`` per case id, with
    ``fit_cases`` their :class:`~svgpipe.ident.sindy.simulator.EvalCase` in the same order), then
    ``run_grid(features, simulator)`` again with the library and the coupled ROM (``rom`` keyword
    arguments) on the fitted functions. ``library`` is the library stage's ``library.json``."""
    from svgpipe.ident.sindy.library import features_of_cases
    from svgpipe.ident.sindy.simulator import CoupledRomSimulator

    spec = library.get("indicial", {})
    formulation = str(library.get("formulation", "derivative"))
    ids = list(signals)

    def make_sim(w: IndicialFunction, k: IndicialFunction) -> Any:
        return CoupledRomSimulator(tuple(terms), structure, ref, dict(rom) | {"wagner": w, "kuessner": k})

    def simulate(xi: NDArray, w: IndicialFunction, k: IndicialFunction) -> tuple[list[NDArray], NDArray]:
        xhat, diverged = make_sim(w, k)(xi[None], list(fit_cases))
        return [x[0] for x in xhat], np.asarray(diverged)[0]

    def features(w: IndicialFunction, k: IndicialFunction) -> dict[str, tuple[NDArray, NDArray]]:
        return features_of_cases({c: signals[c] for c in ids}, ref, terms, formulation=formulation,
                                 wagner=w, kuessner=k)

    fit = refine_indicial(outcome.min_aic.support, terms, features, simulate, [c.x for c in fit_cases],
                          n_terms={"wagner": int(spec.get("wagner_terms", 2)),
                                   "kuessner": int(spec.get("kuessner_terms", 3))},
                          ends={"wagner": spec.get("wagner_phi0", END_VALUES["wagner"]),
                                "kuessner": spec.get("kuessner_psi0", END_VALUES["kuessner"])})
    note = {"fitted": list(fit.fitted), "mean_relative_error_start": fit.error_start,
            "mean_relative_error_end": fit.error_end, "nfev": fit.record.get("nfev"),
            "wagner": {"amplitudes": list(fit.wagner.amplitudes), "rates": list(fit.wagner.rates)},
            "kuessner": {"amplitudes": list(fit.kuessner.amplitudes), "rates": list(fit.kuessner.rates)}}
    if not fit.fitted:
        return Reselection(outcome, fit, note)
    return Reselection(run_grid(features(fit.wagner, fit.kuessner), make_sim(fit.wagner, fit.kuessner)), fit, note)
