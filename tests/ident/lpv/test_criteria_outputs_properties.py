"""The LPV search's errors and residuals from outputs simulated once (``model_outputs`` ->
``errors_of_outputs`` / ``residuals_of_outputs``, issue 33): the same figures as ``case_errors`` /
``residual_series`` of the model, and every case must have its own output (a missing one is an error, not a
shorter list)."""

from __future__ import annotations

import numpy as np
import pytest

from svgpipe.ident.lpv.criteria import (
    case_errors,
    errors_of_outputs,
    model_outputs,
    residual_series,
    residuals_of_outputs,
)
from svgpipe.physics.lpv import LpvModel


def _cases(seed: int, n_cases: int):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n_cases):
        n = int(rng.integers(20, 40))
        t = np.arange(n) * 1e-3
        out.append((t, rng.uniform(0, 1, n), rng.normal(size=n), rng.normal(size=(n, 2))))
    return out


MODEL = LpvModel([[-30.0]], [[5.0]], [[30.0]], [[0.0]], [[1.0], [0.5]], [[0.2], [0.0]], [[0.1], [0.0]],
                 [[0.0], [0.3]])


@pytest.mark.parametrize("offset", [None, np.array([0.1, -0.2])])
def test_outputs_simulated_once_give_the_model_s_errors_and_residuals(offset):
    cases = _cases(0, 3)
    outs = model_outputs(MODEL, cases)
    assert len(outs) == 3 and all(o.shape == (len(c[0]), 2) for o, c in zip(outs, cases, strict=True))
    np.testing.assert_allclose(errors_of_outputs(outs, cases, offset), case_errors(MODEL, cases, offset), rtol=1e-12)
    for a, b in zip(residuals_of_outputs(outs, cases, offset), residual_series(MODEL, cases, offset), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-15)


def test_every_case_needs_its_output():
    cases = _cases(1, 3)
    outs = model_outputs(MODEL, cases)
    with pytest.raises(ValueError):
        errors_of_outputs(outs[:2], cases)
    with pytest.raises(ValueError):
        residuals_of_outputs(outs[:2], cases)
