"""The parameter counts and AICs of the static-nonlinearity checks (ident/lpv/static_nl.py), against the model
classes of the module docstring typed in (issue 33, blind mutant set 2 no. 18: a Hammerstein count without its
degree - 1 input-nonlinearity coefficients passed every test, which checked the fitted coefficients and errors
only).

Typed in from the docstrings: the LTI part has n characteristic-polynomial coefficients and n_y (n + 1) output
coefficients (R, D); a Hammerstein model adds its free c_2 .. c_degree (c_1 = 1 is fixed); a Wiener model adds
n_y (degree - 1) g's; aic = 2 ln(mean nrmse^2) + 2 n_params. And what the table is for: on the output of an
LTI system plus white noise, no static nonlinearity pays for its extra parameters (the LTI fit has the lowest
AIC), whatever the degree or basis."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from svgpipe.ident.lpv.static_nl import candidate_starts, fit_hammerstein, fit_lti_oe, fit_wiener
from svgpipe.ident.lti.fit import simulate_lti

DT = 4e-3


@cache
def _cases(n_y: int, noise: float = 2e-3) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Outputs of a one-state LTI system (pole -12 1/s) for three ramp-and-hold inputs, plus white noise."""
    rng = np.random.default_rng(33)
    A, B = np.array([[-12.0]]), np.array([[12.0]])
    C, D = np.array([[-0.2], [0.05]])[:n_y], np.array([[0.0], [0.01]])[:n_y]
    cases = []
    for amp, rise in ((0.2, 0.05), (0.5, 0.2), (0.8, 0.1)):
        t = np.arange(0.0, 0.8, DT)
        u = amp * np.clip((t - 0.02) / rise, 0.0, 1.0)
        y = simulate_lti(A, B, C, D, t, u)
        cases.append((t, u, y + noise * np.abs(y).max(axis=0) * rng.standard_normal(y.shape)))
    return cases


def _aic(fit) -> float:
    return float(2.0 * np.log(np.mean(np.asarray(fit.nrmse) ** 2)) + 2.0 * fit.n_params)


@pytest.mark.parametrize("n_y", [1, 2])
def test_the_parameter_counts_are_the_model_classes_free_parameters_and_the_lti_wins_on_lti_data(n_y):
    cases = _cases(n_y)
    n = 1
    starts = candidate_starts(cases, n, None)
    lti = fit_lti_oe(cases, n, starts=starts)
    base = n + n_y * (n + 1)
    assert lti.n_params == base and lti.aic == pytest.approx(_aic(lti), abs=1e-12)
    for degree in (2, 3):
        fits = [fit_hammerstein(cases, n, basis=b, degree=degree, starts=starts, max_nfev=40) for b in ("poly", "trig")]
        for ham in fits:
            assert len(ham.coefficients) == degree and ham.coefficients[0] == 1.0
            assert ham.n_params == base + (degree - 1), ham.kind  # c_2 .. c_degree are fitted parameters
        wie = fit_wiener(cases, n, degree=degree, starts=starts, max_nfev=40)
        assert np.shape(wie.coefficients) == (n_y, degree - 1)
        assert wie.n_params == base + n_y * (degree - 1)
        for fit in (*fits, wie):
            assert fit.aic == pytest.approx(_aic(fit), abs=1e-12), fit.kind
            # LTI data: an extra parameter lowers the error by ~1/N of it, far less than the 2 it costs
            assert fit.aic > lti.aic + 1.0, (fit.kind, fit.aic, lti.aic)
