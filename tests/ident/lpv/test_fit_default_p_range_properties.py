"""The fixed-form LPV fit's default scheduling range (ident/lpv/fit.py), whatever the schedules (issue 33, blind
mutant set 2 no. 17: a default range (min p, min p) passed every test -- frozen stability enforced and checked
at one point only, a wrong ``p_range_rad`` and ``frozen_stable`` in the ``scheduling: paper`` model file).

Typed in from ``fit_lpv_single_thread``'s docstring: "p_range: range (rad) over which frozen stability is
enforced and checked (default: the observed range of p over all cases)". So, for any schedules: the fit's
``p_range`` is (min p, max p) over all cases; the stability penalty's points span it (first and last point its
ends); ``max_frozen_real_part`` is the largest real part of the frozen eigenvalues over it, and ``stable`` says
whether every frozen A(p) over it is stable (both recomputed here from the returned model)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import svgpipe.ident.lpv.fit as lpv_fit
from svgpipe.physics.lpv import frozen_spectral_abscissa

DT = 2e-3


def _cases(lo: float, hi: float, order: int) -> list[tuple]:
    """Three schedules over [lo, hi] (their extremes in different cases) of x' = (-20 + 8 p) x + 20 u, y = x."""
    t = np.arange(0.0, 0.3, DT)
    shapes = [np.clip(t / 0.2, 0.0, 1.0), 0.5 + 0.5 * np.sin(25 * t), 1.0 - np.clip(t / 0.1, 0.0, 1.0)]
    shapes = shapes[order:] + shapes[:order]
    out = []
    for k, s in enumerate(shapes):
        s = (s - s.min()) / np.ptp(s)
        p = lo + (hi - lo) * (0.25 + 0.75 * s if k == 0 else 0.75 * s if k == 1 else 0.1 + 0.8 * s)
        u = np.clip((t - 0.01) / 0.02, 0.0, 1.0)
        x, y = 0.0, np.zeros(len(t))
        for i in range(len(t)):
            y[i] = x
            x += DT * ((-20.0 + 8.0 * p[i]) * x + 20.0 * u[i])
        out.append((t, p, u, y))
    return out


@settings(max_examples=6, deadline=None)
@given(lo=st.floats(-1.0, 0.5), width=st.floats(0.05, 1.5), order=st.integers(0, 2))
def test_the_default_p_range_is_the_observed_range_over_all_cases(lo, width, order):
    hi = lo + width
    cases = _cases(lo, hi, order)
    p_all = np.concatenate([c[1] for c in cases])
    seen: list[np.ndarray] = []
    real = lpv_fit.fit_support

    def spy(*args, **kw):
        seen.append(np.asarray(kw["p_points"]).copy())
        return real(*args, **kw)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(lpv_fit, "fit_support", spy)
        fit = lpv_fit.fit_lpv(cases, 1, n_starts=1, screen_nfev=2, max_nfev=4)
    assert fit.p_range == (float(p_all.min()), float(p_all.max()))
    assert fit.p_range[0] == pytest.approx(lo, abs=1e-12) and fit.p_range[1] == pytest.approx(hi, abs=1e-12)
    (points,) = seen
    assert points[0, 0] == p_all.min() and points[-1, 0] == p_all.max()
    assert np.all(np.diff(points[:, 0]) > 0)  # spread over the range, not one point
    grid = np.linspace(p_all.min(), p_all.max(), 201)
    alpha = frozen_spectral_abscissa(fit.model, grid)
    assert fit.max_frozen_real_part == pytest.approx(float(alpha.max()), rel=1e-12, abs=1e-12)
    assert fit.stable == bool(np.all(alpha < 0.0))
