"""The inner problem of ``library.indicial: fit``: the equation error of the integral form and its exact Jacobian.

For indicial functions (Wagner W, Kuessner K) and a fixed support S_e per equation e (dC_L, dC_M), the
integral form of the regression (:mod:`svgpipe.ident.sindy.integral_form`) is

    dC_e(t) ~ I[Theta_S_e](t; W, K) xi_e

(``I`` the running integral from the case's start; the Eq. 13 inputs filtered by W or K enter as their exact
integrals z_W(y), z_K(y)). Variable projection (Golub and Pereyra 1973): xi_e is the weighted least-squares
solution for the given functions, and the residual ``r(p) = w (dC_e - I[Theta_S_e] xi_e(p))`` is a function of
the functions' parameters p alone. Each case's and state's rows are weighted by ``1 / (||dC_e|| sqrt(2 n))``
(n cases), so ``r @ r`` is the mean per-state relative error of the integral-form fit, the quantity the
simulation error measures for a stable model, at no simulation's cost.

Jacobian: the filters are linear in their inputs, so the filtered columns' derivatives with respect to the
amplitudes and rates are exact (one extra filter pass per rate,
:func:`svgpipe.physics.indicial.indicial_filter_sensitivities`); a product term's by the product rule, then the
same running integral. With ``A = w I[Theta_S]`` and ``dA_k`` its derivative,
``dr/dp_k = -(I - A A^+) dA_k xi - (A^+)^T dA_k^T r`` (the full Golub-Pereyra form).

Hold: the filters run with the cubic hold (the sampled input held as its cubic spline,
:mod:`svgpipe.physics.indicial_hold`), and so do the grid's features with the fitted functions. With the linear
hold the filtered columns carry an O((omega dt)^2) error of the input's content at omega (0.5 % of a free wing's
pitch mode at 2 ms), correlated with the columns: on issue 26's free-wing truth it alone set the error floor
(5.5e-8 of mean relative squared error at the truth's own functions, 4.6e-10 with the cubic hold), and the fitted
Wagner shape and the pitch lift slope traded against it (+5.8 %; +0.4 % with the cubic hold).

Only the columns of the support are built, and the columns that do not depend on the functions (states,
unfiltered inputs) once.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from svgpipe.ident.sindy.integral_form import INTEGRAL_TARGETS, integrated_inputs, running_integral
from svgpipe.physics.indicial import IndicialFunction, indicial_filter_sensitivities
from svgpipe.physics.indicial_hold import spline_slopes
from svgpipe.physics.reference import Reference
from svgpipe.physics.terms import STATES, parse_term

__all__ = ["FILTERED", "EquationError", "cubic", "filter_kind"]

FILTERED: dict[str, tuple[str, str, str, float]] = {
    "zW_dot_theta": ("wagner", "theta", "theta_dot", 0.0),
    "zW_dot_hdot_b": ("wagner", "h_dot", "h_ddot", 1.0),
    "zW_dot_theta_dot": ("wagner", "theta_dot", "theta_ddot", 0.0),
    "zK_dot_ug_uinf": ("kuessner", "u_g", "u_g_dot", 2.0),
}
"""Filtered Eq. 13 input -> (function, input signal y, its derivative, scale code: 0 none, 1 by 1/b, 2 by
1/u_inf)."""

UNFILTERED = {"theta_dot": ("theta_dot", 0.0), "h_ddot_b": ("h_ddot", 1.0), "theta_ddot": ("theta_ddot", 0.0),
              "ug_dot_uinf": ("u_g_dot", 2.0)}
"""Unfiltered Eq. 13 input -> (its signal, scale code as in :data:`FILTERED`), derivative form."""


def cubic(fn: IndicialFunction) -> IndicialFunction:
    """``fn`` with the cubic hold (:mod:`svgpipe.physics.indicial_hold`): the fit's filters hold the sampled inputs
    as their cubic splines, so that the linear hold's O((omega dt)^2) error, correlated with the filtered columns,
    is not absorbed into the fitted shape and the coefficients (module docstring)."""
    return fn if fn.hold == "cubic" else replace(fn, hold="cubic")


def filter_kind(signal: str) -> str | None:
    """``"wagner"``, ``"kuessner"`` or None: the function a library signal is filtered by."""
    return FILTERED[signal][0] if signal in FILTERED else None


def _scale(code: float, ref: Reference) -> float:
    return {0.0: 1.0, 1.0: 1.0 / ref.b, 2.0: 1.0 / ref.u_inf}[code]


@dataclass
class _Case:
    t: NDArray[np.float64]
    y: NDArray[np.float64]  # (n_t, 2) integral targets
    fixed: dict[str, NDArray[np.float64]]  # derivative-form values of the states and unfiltered inputs
    exact: dict[str, NDArray[np.float64]]  # integral-form values of the unfiltered linear inputs
    inputs: dict[str, tuple[NDArray, NDArray]]  # filtered: scaled (y, y_dot)
    slopes: dict[str, NDArray] = field(default_factory=dict)  # per function: the cubic hold's slopes of its inputs


class EquationError:
    """The weighted integral-form equation error of the support ``support`` (2, n_terms) over ``terms`` on the
    cases ``signals`` (``{case_id: {signal: (n_t,) array}}``, the derivatives table's columns, ``t`` in s),
    its projected coefficients and its Jacobian with respect to the functions' amplitudes and rates."""

    def __init__(self, signals: Mapping[str, Mapping[str, NDArray]], ref: Reference, terms: Sequence[str],
                 support: NDArray[np.bool_]) -> None:
        self.ref = ref
        self.terms = list(terms)
        self.support = np.asarray(support, dtype=bool)
        used = self.support.any(axis=0)
        self.columns = [j for j in range(len(self.terms)) if used[j]]
        self.parsed = {j: parse_term(self.terms[j]) for j in self.columns}
        names = {name for j in self.columns for name, _ in self.parsed[j].factors}
        self.filtered = sorted(n for n in names if n in FILTERED)
        self.cases: list[_Case] = []
        for sig in signals.values():
            t = np.asarray(sig["t"], dtype=float)
            t = t - t[0]
            exact = {}
            if any(self.parsed[j].is_linear and self.parsed[j].factors[0][0] not in {*FILTERED, *STATES}
                   for j in self.columns):
                exact = integrated_inputs(t, sig, ref)
            fixed = {s: np.asarray(sig[s], dtype=float) for s in STATES if s in sig}
            for name, (col, code) in UNFILTERED.items():
                if name in names and col in sig:
                    fixed[name] = np.asarray(sig[col], dtype=float) * _scale(code, ref)
            inputs = {}
            for name in self.filtered:
                _, y, yd, code = FILTERED[name]
                c = _scale(code, ref)
                yd_arr = np.asarray(sig[yd], dtype=float) if yd in sig else np.gradient(np.asarray(sig[y]), t)
                inputs[name] = (np.asarray(sig[y], dtype=float) * c, yd_arr * c)
            self.cases.append(_Case(t, np.column_stack([np.asarray(sig[k], dtype=float) for k in INTEGRAL_TARGETS]),
                                    fixed, {k: exact[k] for k in exact if k in names}, inputs))
        n = len(self.cases)
        energy = np.array([np.sqrt(np.sum(c.y ** 2, axis=0)) for c in self.cases])  # (n_cases, 2)
        self.weights = np.where(energy > 0, 1.0 / np.where(energy > 0, energy, 1.0), 0.0) / np.sqrt(2.0 * n)
        self.n_residuals = int(sum(c.t.size for c in self.cases)) * 2
        self._stacks: dict[str, tuple | None] = {}

    def _stacked(self, kind: str) -> tuple | None:
        """``(t, y, y_dot, slopes, names)`` of every case's inputs filtered by ``kind`` side by side (case-major
        columns), zero-padded to the longest case, or None when the cases' grids are not uniform with one step.
        Filters are causal: a case's samples do not see its padding, and one filter pass serves every case."""
        if kind not in self._stacks:
            names = [n for n in self.filtered if FILTERED[n][0] == kind]
            steps = [np.diff(c.t) for c in self.cases]
            h = float(steps[0].mean()) if steps and steps[0].size else 0.0
            if not names or h <= 0 or not all(d.size and np.all(np.abs(d - h) <= 1e-9 * h) for d in steps):
                self._stacks[kind] = None
            else:
                n_max = max(c.t.size for c in self.cases)
                parts: list[list[NDArray]] = [[], [], []]
                for c in self.cases:
                    y = np.column_stack([c.inputs[n][0] for n in names])
                    for part, v in zip(parts, (y, np.column_stack([c.inputs[n][1] for n in names]),
                                               spline_slopes(c.t, y)), strict=True):
                        part.append(np.pad(v, ((0, n_max - c.t.size), (0, 0))))
                self._stacks[kind] = (h * np.arange(n_max), *(np.hstack(v) for v in parts), names)
        return self._stacks[kind]

    def _filtered(self, fns: Mapping[str, IndicialFunction]) -> list[dict[str, tuple]]:
        """Per case ``{input: (z - z[0], z_dot, dz - dz[0], dz_dot)}`` of every filtered input (cubic hold), one
        filter pass per function over all cases (:meth:`_stacked`) or, on other grids, one per case."""
        out: list[dict[str, tuple]] = [{} for _ in self.cases]
        for kind in ("wagner", "kuessner"):
            names = [n for n in self.filtered if FILTERED[n][0] == kind]
            if not names:
                continue
            stack = self._stacked(kind)
            if stack is not None:
                t, y, yd, sl, _ = stack
                res = indicial_filter_sensitivities(cubic(fns[kind]), t, y, self.ref, y_dot=yd, slopes=sl)
            for i, case in enumerate(self.cases):
                if stack is None:
                    y = np.column_stack([case.inputs[n][0] for n in names])
                    yd = np.column_stack([case.inputs[n][1] for n in names])
                    if kind not in case.slopes:  # the inputs do not change: their spline slopes once
                        case.slopes[kind] = spline_slopes(case.t, y)
                    zz, zd, dz, dzd = indicial_filter_sensitivities(cubic(fns[kind]), case.t, y, self.ref, y_dot=yd,
                                                                    slopes=case.slopes[kind])
                    base = 0
                else:
                    zz, zd, dz, dzd = res
                    base = i * len(names)
                n_t = case.t.size
                for c, name in enumerate(names):
                    k = base + c
                    out[i][name] = (zz[:n_t, k] - zz[0, k], zd[:n_t, k], dz[:, :n_t, k] - dz[:, :1, k], dzd[:, :n_t, k])
        return out

    def _columns(self, fns: Mapping[str, IndicialFunction], kinds: Sequence[str]
                 ) -> tuple[list[NDArray], dict[str, list[NDArray]]]:
        """Per case the integral-form columns (n_t, n_columns) and per fitted kind their derivatives
        (2 n_states, n_t, n_columns) with respect to that function's (amplitudes, rates)."""
        cols, sens = [], {k: [] for k in kinds}
        filtered = self._filtered(fns)
        for case, z in zip(self.cases, filtered, strict=True):
            n_t = case.t.size
            out = np.zeros((n_t, len(self.columns)))
            d_out = {k: np.zeros((2 * fns[k].n_states, n_t, len(self.columns))) for k in kinds}
            for m, j in enumerate(self.columns):
                term = self.parsed[j]
                if term.is_linear:
                    name = term.factors[0][0]
                    if name in z:
                        out[:, m] = z[name][0]
                        kind = FILTERED[name][0]
                        if kind in d_out:
                            d_out[kind][:, :, m] = z[name][2]
                    elif name in case.exact:
                        out[:, m] = case.exact[name]
                    else:  # a state: its running integral (computed once)
                        out[:, m] = case.exact.setdefault(name, running_integral(case.fixed[name], case.t))
                    continue
                # a product (or the bias): derivative-form value, product rule, then the running integral
                values = {n: (z[n][1] if n in z else case.fixed[n]) for n, _ in term.factors}
                col = np.ones(n_t)
                for n, p in term.factors:
                    col = col * values[n] ** p
                out[:, m] = running_integral(col, case.t)
                for n, _ in term.factors:
                    kind = filter_kind(n)
                    if kind not in d_out:
                        continue
                    rest = np.ones(n_t)
                    for n2, p2 in term.factors:
                        rest = rest * (values[n2] ** (p2 - 1) * p2 if n2 == n else values[n2] ** p2)
                    d_out[kind][:, :, m] += running_integral((z[n][3] * rest).T, case.t).T
            cols.append(out)
            for k in kinds:
                sens[k].append(d_out[k])
        return cols, sens

    def __call__(self, fns: Mapping[str, IndicialFunction], kinds: Sequence[str]
                 ) -> tuple[NDArray[np.float64], NDArray[np.float64], dict[str, NDArray[np.float64]]]:
        """``(r, xi (2, n_terms), {kind: dr/d(amplitudes, rates) (n_residuals, 2 n_states)})`` for the
        functions ``fns`` (``{"wagner": ..., "kuessner": ...}``), derivatives for the ``kinds`` fitted."""
        from scipy.linalg import qr  # lazy: scipy.linalg costs CLI start-up

        cols, sens = self._columns(fns, kinds)
        xi = np.zeros((2, len(self.terms)))
        r_parts, j_parts = [], {k: [] for k in kinds}
        for e in range(2):
            on = [m for m, j in enumerate(self.columns) if self.support[e, j]]
            w = self.weights[:, e]
            b = np.concatenate([c.y[:, e] * wc for c, wc in zip(self.cases, w, strict=True)])
            if not on:
                r_parts.append(b)
                for k in kinds:
                    j_parts[k].append(np.zeros((b.size, 2 * fns[k].n_states)))
                continue
            a = np.concatenate([c[:, on] * wc for c, wc in zip(cols, w, strict=True)])
            q, rr = qr(a, mode="economic")  # (numpy's qr of a tall matrix is 100x slower on a loaded machine)
            sol = np.linalg.lstsq(rr, q.T @ b, rcond=None)[0]
            res = b - a @ sol
            xi[e, [self.columns[m] for m in on]] = sol
            r_parts.append(res)
            for k in kinds:
                da = np.concatenate([s[:, :, on] * wc for s, wc in zip(sens[k], w, strict=True)], axis=1)
                dax = da @ sol  # (n_par, N)
                kauf = dax - (dax @ q) @ q.T  # (I - Q Q^T) dA xi
                gp = np.linalg.lstsq(rr.T, (da.transpose(0, 2, 1) @ res).T, rcond=None)[0]  # R^-T dA^T r
                second = (q @ gp).T  # (A^+)^T dA^T r
                j_parts[k].append(-(kauf + second).T)
        r = np.concatenate(r_parts)
        return r, xi, {k: np.concatenate(j_parts[k]) for k in kinds}
