"""The MPC's prediction model against control/prediction.py's docstrings, typed in here (issue 33; mutmut on
control/prediction.py): what it refuses, with its exact message; the recursion equal to the condensed products; the
free response; the batched product; the motion gain per unit SVG load."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from svgpipe.control.prediction import WingPrediction
from svgpipe.synth.truth import resolve_truth

TRUTH = resolve_truth("paper-eq14")


@pytest.mark.parametrize("mode", ["free", "clamped"])
def test_the_wing_prediction_takes_a_free_or_clamped_model(mode):
    wing = WingPrediction(dataclasses.replace(TRUTH.gust_model, mode=mode), 0.01, 5)
    assert wing.O.shape == (5 * 4, wing.n_x)


def test_a_prescribed_model_is_refused_by_name():
    """A prescribed-motion model has no structure to predict the wing's motion with."""
    with pytest.raises(ValueError, match=r"^the prediction model needs a gust model in mode 'free' or 'clamped'$"):
        WingPrediction(dataclasses.replace(TRUTH.gust_model, mode="prescribed"), 0.01, 5)


def _biased_wing(N: int = 6, h: float = 0.01):
    """The Eq.-14 truth with a bias term "1" added (a constant load), so that g_b is not zero."""
    gm = TRUTH.gust_model
    m = gm.model
    biased = dataclasses.replace(m, terms=(*m.terms, "1"),
                                 coefficients=np.hstack([m.coefficients, [[0.02], [-0.01]]]))
    return WingPrediction(dataclasses.replace(gm, model=biased), h, N)


def test_the_recursion_is_the_condensed_products():
    """``response`` (the recursion) = O 0 + G_g g + G_y y + g_b (the condensed products) for k histories at once;
    k from whichever of g and y is given, 1 when neither."""
    wing = _biased_wing()
    N = wing.N
    assert np.max(np.abs(wing.gb)) > 1e-6  # the bias acts
    rng = np.random.default_rng(11)
    g, y = rng.normal(size=(N + 1, 2, 3)), rng.normal(size=(N + 1, 2, 3))
    condensed_g = np.stack([wing.Gg @ g[:, :, c].ravel() for c in range(3)], axis=1)
    condensed_y = np.stack([wing.Gy @ y[:, :, c].ravel() for c in range(3)], axis=1)
    tol = {"rtol": 1e-9, "atol": 1e-12}
    np.testing.assert_allclose(wing.response(g, y, True), condensed_g + condensed_y + wing.gb[:, None], **tol)
    np.testing.assert_allclose(wing.response(g, None, False), condensed_g, **tol)
    np.testing.assert_allclose(wing.response(None, y, False), condensed_y, **tol)
    only_bias = wing.response(None, None, True)
    assert only_bias.shape == (4 * N, 1)
    np.testing.assert_allclose(only_bias[:, 0], wing.gb, **tol)
    assert np.all(wing.response(None, None, False) == 0.0)


def test_the_free_response_is_the_state_the_gust_and_the_bias():
    """``free(x0, g)`` = O x0 + G_g g + g_b; O x0 the recursion x_(j+1) = Phi x_j from x0 seen through C_z."""
    wing = _biased_wing()
    rng = np.random.default_rng(5)
    x0, g = rng.normal(size=wing.n_x), rng.normal(size=(wing.N + 1, 2))
    x, rows = x0, []
    for _ in range(wing.N):
        x = wing.Phi @ x
        rows.append(wing.Cz @ x)
    np.testing.assert_allclose(wing.O @ x0, np.concatenate(rows), rtol=1e-9, atol=1e-12)
    want = np.concatenate(rows) + wing.response(g[:, :, None], None, True)[:, 0]
    np.testing.assert_allclose(wing.free(x0, g), want, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize(("r", "m", "c"), [(3, 1, 4), (1, 3, 4), (1, 1, 1), (2, 5, 3), (4, 1, 1)])
def test_the_batched_product_is_matmul(r, m, c):
    from svgpipe.control.prediction import _bmm

    rng = np.random.default_rng(r * 100 + m * 10 + c)
    a, b = rng.normal(size=(6, r, m)), rng.normal(size=(6, m, c))
    np.testing.assert_allclose(_bmm(a, b), a @ b, rtol=1e-13, atol=1e-15)


def test_the_motion_gain_is_the_wing_motion_per_unit_svg_load():
    """motion_gain's docstring: column 2 i + channel = [h, theta] at every grid point j = 0..N (rows 2 j + c) for a
    unit SVG load [dC_L, dC_M] at grid point i alone (inputs linear between grid points); row block 0 zero."""
    from svgpipe.control.prediction import motion_gain

    wing = _biased_wing(N=5)
    N = wing.N
    unit = np.zeros((N + 1, 2, 2 * (N + 1)))
    for i in range(N + 1):
        for ch in range(2):
            unit[i, ch, 2 * i + ch] = 1.0
    z = wing.response(None, unit, False).reshape(N, 4, 2 * (N + 1))[:, 2:4]  # (j - 1, [h, theta], column)
    want = np.concatenate([np.zeros((2, 2 * (N + 1))), z.reshape(2 * N, 2 * (N + 1))])
    np.testing.assert_allclose(motion_gain(wing), want, rtol=1e-9, atol=1e-13)
