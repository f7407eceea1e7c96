"""Hand-built stage inputs and the closed forms the stage tests check them against.

Used by ``tests/stages/test_{library,sindy_grid,residuals,lti,lpv}.py`` (imported as ``stage_inputs``;
tests/conftest.py puts tests/support on sys.path).

The indicial functions are typed in from the literature, NOT read from ``svgpipe.physics.indicial``, so
that a changed constant there is caught:

- Wagner's function, R.T. Jones' two-term approximation (R.T. Jones, "The unsteady lift of a wing of
  finite aspect ratio", NACA Report 681, 1940):
  ``phi(s) = 1 - 0.165 exp(-0.0455 s) - 0.335 exp(-0.3 s)``;
- Kuessner's function, Sears and Sparks' approximation (W.R. Sears and B.O. Sparks, "On the reaction of an
  elastic wing to vertical gusts", J. Aeronaut. Sci. 8(2), 1941): ``psi(s) = 1 - 0.5 exp(-0.13 s) -
  0.5 exp(-s)``, time zero when the gust front reaches the leading edge;

with reduced time ``s = u_inf t / b`` (b the semichord). Both are what the paper's Eq. 13 library uses.

Closed forms (for signals that start at rest at t = 0, ``I(t) = int_0^t phi(s(tau)) dtau``):

- a step ``y = Y`` from t = 0:  ``z(t) = Y phi(s)``,  ``z'(t) = Y (u_inf/b) sum_i A_i beta_i exp(-beta_i s)``
  (the impulse ``phi(0) Y delta(t)`` of the jump is excluded, as the library documents);
- a ramp ``y = R t``:  ``z(t) = R I(t)``,  ``z'(t) = R phi(s)``.

The paper's reference values (Tables 1-2): chord c = 3.54 m (b = 1.77 m), u_inf = 70 m/s.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray

CHORD = 3.54
B = CHORD / 2.0
U_INF = 70.0

WAGNER_JONES_TERMS: tuple[tuple[float, float], ...] = ((0.165, 0.0455), (0.335, 0.3))
"""(A_i, beta_i) of Jones' Wagner approximation; phi(0) = 0.5."""
SEARS_SPARKS_TERMS: tuple[tuple[float, float], ...] = ((0.5, 0.13), (0.5, 1.0))
"""(A_i, beta_i) of Sears-Sparks' Kuessner approximation; psi(0) = 0."""

DERIVATIVE_COLUMNS: tuple[str, ...] = (
    "case_id", "t", "dCL", "dCM", "dCL_dot", "dCM_dot", "h", "h_dot", "h_ddot", "theta", "theta_dot",
    "theta_ddot", "u_g", "u_g_dot", "theta_svg", "theta_svg_dot",
)
"""The columns of ``differentiate/derivatives.parquet`` (README, svgpipe/io/DATASET.md)."""

BASE_INPUT_NAMES: tuple[str, ...] = (
    "theta_dot", "h_ddot_b", "theta_ddot", "zW_dot_theta", "zW_dot_hdot_b", "zW_dot_theta_dot",
    "ug_dot_uinf", "zK_dot_ug_uinf",
)
"""The eight Eq. 13 inputs in the library's documented order (svgpipe/physics/terms.py docstring)."""

# The paper's identified gust models, typed in from the paper (Eq. 14: minimum AIC; Eq. 16: overfit, its
# second term read as h''/b). Coefficients in 1/s per unit of the term.
EQ14: dict[str, dict[str, float]] = {
    "CL": {"h_ddot_b": -0.0992, "zK_dot_ug_uinf": 6.21},
    "CM": {"zW_dot_hdot_b": -0.0485, "zK_dot_ug_uinf": 1.64},
}
EQ16: dict[str, dict[str, float]] = {
    "CL": dict(zip(BASE_INPUT_NAMES, (57.8, -0.241, 6.22, -14.6, 0.332, -12.2, 0.733, 3.827), strict=True)),
    "CM": dict(zip(BASE_INPUT_NAMES, (2.87, 0.00664, 0.162, 5.16, -0.0490, -0.329, 0.190, 1.08), strict=True)),
}


def reduced_time(t: ArrayLike, b: float = B, u_inf: float = U_INF) -> NDArray[np.float64]:
    """s = u_inf t / b."""
    return u_inf * np.asarray(t, dtype=float) / b


def indicial(terms: Sequence[tuple[float, float]], t: ArrayLike, b: float = B, u_inf: float = U_INF
             ) -> NDArray[np.float64]:
    """phi(s(t)) = 1 - sum_i A_i exp(-beta_i s), t >= 0 in s."""
    s = reduced_time(t, b, u_inf)
    return 1.0 - sum(a * np.exp(-beta * s) for a, beta in terms)


def indicial_rate(terms: Sequence[tuple[float, float]], t: ArrayLike, b: float = B, u_inf: float = U_INF
                  ) -> NDArray[np.float64]:
    """d/dt phi(s(t)) = (u_inf/b) sum_i A_i beta_i exp(-beta_i s), 1/s (t > 0)."""
    s = reduced_time(t, b, u_inf)
    return (u_inf / b) * sum(a * beta * np.exp(-beta * s) for a, beta in terms)


def indicial_integral(terms: Sequence[tuple[float, float]], t: ArrayLike, b: float = B, u_inf: float = U_INF
                      ) -> NDArray[np.float64]:
    """I(t) = int_0^t phi(s(tau)) dtau = t - sum_i A_i b / (beta_i u_inf) (1 - exp(-beta_i s)), in s."""
    tt = np.asarray(t, dtype=float)
    s = reduced_time(tt, b, u_inf)
    return tt - sum(a * b / (beta * u_inf) * (1.0 - np.exp(-beta * s)) for a, beta in terms)


def ramp_wing_loads(model: Mapping[str, Mapping[str, float]], tau: ArrayLike, *, r_theta: float, r_h: float,
                    r_g: float, b: float = B, u_inf: float = U_INF) -> NDArray[np.float64]:
    """[dC_L, dC_M] (n_t, 2) of a state-free gust model (``{"CL": {term: coef}, "CM": {...}}``) integrated from
    zero at tau = 0 for the ramp motion and gust theta = r_theta tau, h' = r_h tau, u_g = u_inf r_g tau.

    The model is d/dt dC = sum_j xi_j U_j, so dC(tau) = sum_j xi_j int_0^tau U_j; with
    theta' = r_theta (a step at 0), theta'' = 0, h''/b = r_h / b, u_g'/u_inf = r_g the integrals are:
    theta_dot -> r_theta tau; h_ddot_b -> r_h tau / b; theta_ddot -> 0; zW_dot_theta -> r_theta I_W;
    zW_dot_hdot_b -> (r_h / b) I_W; zW_dot_theta_dot -> r_theta (phi_W - phi_W(0)) (the filter states of the
    step, without the feed-through jump, which the ROM integrates as int theta'' = 0); ug_dot_uinf -> r_g tau;
    zK_dot_ug_uinf -> r_g I_K.
    """
    tau = np.asarray(tau, dtype=float)
    iw = indicial_integral(WAGNER_JONES_TERMS, tau, b, u_inf)
    ik = indicial_integral(SEARS_SPARKS_TERMS, tau, b, u_inf)
    phi_w0 = 1.0 - sum(a for a, _ in WAGNER_JONES_TERMS)
    integral = {
        "theta_dot": r_theta * tau,
        "h_ddot_b": r_h * tau / b,
        "theta_ddot": np.zeros_like(tau),
        "zW_dot_theta": r_theta * iw,
        "zW_dot_hdot_b": r_h / b * iw,
        "zW_dot_theta_dot": r_theta * (indicial(WAGNER_JONES_TERMS, tau, b, u_inf) - phi_w0),
        "ug_dot_uinf": r_g * tau,
        "zK_dot_ug_uinf": r_g * ik,
    }
    return np.column_stack([sum(c * integral[name] for name, c in model[eq].items()) for eq in ("CL", "CM")])


def derivatives_table(cases: Mapping[str, Mapping[str, ArrayLike]]) -> pd.DataFrame:
    """A ``derivatives.parquet`` table: ``{case_id: {"t": t, signal: values or scalar, ...}}``; every column
    of :data:`DERIVATIVE_COLUMNS` that a case does not give is 0."""
    frames = []
    for cid, signals in cases.items():
        t = np.asarray(signals["t"], dtype=float)
        data: dict[str, Any] = {"case_id": cid, "t": t}
        for col in DERIVATIVE_COLUMNS[2:]:
            value = signals.get(col, 0.0)
            data[col] = np.broadcast_to(np.asarray(value, dtype=float), t.shape).copy()
        unknown = set(signals) - set(DERIVATIVE_COLUMNS)
        if unknown:
            raise KeyError(f"not derivative columns: {sorted(unknown)}")
        frames.append(pd.DataFrame(data))
    return pd.concat(frames, ignore_index=True)


def cases_table(rows: Sequence[Mapping[str, Any]]) -> pd.DataFrame:
    """A ``cases.parquet`` table (case_id, kind, and the CV strata columns sign and k where given)."""
    return pd.DataFrame([dict(r) for r in rows])


def coefficient_rows(model: Mapping[str, Mapping[str, float]], terms: Sequence[str]) -> NDArray[np.float64]:
    """The (2, n_terms) coefficient array of ``model`` over ``terms`` (0 where the model has no term)."""
    return np.array([[model[eq].get(t, 0.0) for t in terms] for eq in ("CL", "CM")])


def nrmse(y: ArrayLike, yhat: ArrayLike) -> float:
    """sqrt(sum (y - yhat)^2 / sum y^2), written out here (the pipeline's per-case error, README)."""
    ya, yh = np.asarray(y, dtype=float), np.asarray(yhat, dtype=float)
    return float(np.sqrt(np.sum((ya - yh) ** 2) / np.sum(ya**2)))
