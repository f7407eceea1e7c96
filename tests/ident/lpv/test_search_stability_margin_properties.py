"""The sparse LPV search keeps the frozen A(p) stable with the margin ``fit_lpv`` documents, 0.5 / record length
(1/s), the LONGEST record when the cases differ in length (issue 33, blind mutant set 2 no. 15: the shortest
record's -- a margin up to (longest / shortest) times too large, which pushes the slow poles of every searched
model away from the data -- passed every test).

Typed in from the docstrings of :mod:`svgpipe.ident.lpv.fit` ("keeps the frozen A(p) stable (with a margin of
0.5 / record length)"; ``fit_lpv``: "default 0.5 / (record length)", computed there as 0.5 / max ptp(t)): the
search fits with the same penalty as the single fit, whatever the number and lengths of the cases, and the
fitted problem carries it."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from svgpipe.ident.lpv.problem import LpvSupport
from svgpipe.ident.lpv.search import _Search
from svgpipe.ident.lpv.table import SelectionOptions


def _case(duration: float, dt: float, seed: int):
    """A first-order response of y' = -3 y + u to a smooth input over ``duration`` s (p: a ramp)."""
    t = np.arange(0.0, duration + dt / 2, dt)
    u = np.sin(2.0 * np.pi * (0.5 + seed % 3) * t / duration) ** 2
    y = np.zeros_like(t)
    for k in range(1, len(t)):
        y[k] = y[k - 1] + dt * (-3.0 * y[k - 1] + u[k - 1])
    return t, (t / duration).reshape(-1, 1), u, np.column_stack([y, 0.5 * y])


@settings(max_examples=40, deadline=None)
@given(durations=st.lists(st.floats(0.2, 20.0), min_size=1, max_size=5), start=st.floats(-5.0, 5.0))
def test_the_margin_is_half_over_the_longest_record(durations, start):
    cases = []
    for i, d in enumerate(durations):
        t, P, u, y = _case(d, d / 50, i)
        cases.append((t + start, P, u, y))  # where a record starts does not matter, its length does
    search = _Search(cases, ["p"], SelectionOptions())
    longest = max(float(c[0][-1] - c[0][0]) for c in cases)
    assert search.margin == 0.5 / longest


def test_the_searched_fit_carries_the_margin():
    cases = [_case(1.0, 0.01, 0), _case(4.0, 0.01, 1)]
    search = _Search(cases, ["p"], SelectionOptions())
    fit = search.fit(1, LpvSupport(("",)), max_nfev=5)
    assert fit.problem.margin == 0.5 / 4.0
