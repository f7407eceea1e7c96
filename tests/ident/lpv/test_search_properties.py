"""The LPV search's fit settings shared by every candidate (ident/lpv/search.py), against the docstrings typed in
(issue 33; mutmut on search.py): the stability penalty's scheduling points are the samples of every case (every
``len // 64``-th of them, every one for fewer than 128 samples) plus each signal's extremes, and the stability margin
is 0.5 / the longest case's duration; progress generators run to their result."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from svgpipe.ident.lpv.search import _Search, run_steps
from svgpipe.ident.lpv.table import SelectionOptions


def _cases(lengths: list[int], n_signals: int, seed: int) -> list[tuple]:
    rng = np.random.default_rng(seed)
    out = []
    for n in lengths:
        t = np.arange(n) * 1e-3
        P = rng.normal(size=(n, n_signals))
        u = rng.normal(size=n)
        out.append((t, P, u, np.zeros((n, 2))))
    return out


@settings(max_examples=40, deadline=None)
@given(lengths=st.lists(st.integers(2, 200), min_size=1, max_size=3), n_signals=st.integers(1, 3),
       seed=st.integers(0, 1000))
def test_the_stability_points_are_the_samples_and_the_extremes(lengths, n_signals, seed):
    cases = _cases(lengths, n_signals, seed)
    search = _Search(cases, [f"p{i}" for i in range(n_signals)], SelectionOptions())
    P = np.concatenate([c[1] for c in cases])
    step = max(1, len(P) // 64)
    extremes = [P[np.argmin(P[:, i])] for i in range(n_signals)] + [P[np.argmax(P[:, i])] for i in range(n_signals)]
    np.testing.assert_array_equal(search.p_points, np.vstack([P[::step], *extremes]))
    if len(P) < 128:
        assert len(search.p_points) == len(P) + 2 * n_signals  # every sample
    assert search.margin == 0.5 / max((n - 1) * 1e-3 for n in lengths)


def test_a_one_column_schedule_given_as_a_vector_is_one_signal():
    t = np.arange(50) * 1e-3
    p = np.sin(t * 40)
    search = _Search([(t, p, p, np.zeros((50, 2)))], ["p"], SelectionOptions())
    assert search.p_points.shape == (52, 1)


def test_run_steps_returns_the_generators_result():
    def gen():
        yield "one"
        yield "two"
        return 42

    assert run_steps(gen()) == 42
