"""The reference search of screened scoring (step 3 of :mod:`svgpipe.ident.sindy.screening`) against its
definition, on random folds (issue 33, blind mutant set 2 no. 12: simulating a model only if it could have the
smallest error in EVERY state -- ``all`` for ``any`` -- passed every test).

Typed in from the module docstring: "a fold's effective sample count per state comes from the model with the
smallest error in that state; every model that could have it is simulated until it no longer can", and
``_reference``'s: "each fold's effective samples per state, exactly as the full scoring finds them". So whatever
the errors, the screen and the lower bounds, the reference is that of the model with the smallest true error in
each state (ties: the lower index), as a full scoring of every model would find it.

The nonlinear simulation is replaced by known per-state errors (as in ``test_screening_properties``), so the
test checks the search's bookkeeping alone: a simulated model whose error is above the bounds it is given in
every state is stopped early (``ScoreTask``'s rule), with a lower bound between the bound and its true error."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import svgpipe.ident.sindy.screening as screening
from svgpipe.ident.sindy.scoring import ChunkScores, reference_samples


def _truth(rng: np.random.Generator, n: int, s: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """True per-state errors (n, s; inf: inadmissible), effective samples (n, s), screened errors (n, s)."""
    err = np.exp(rng.normal(0.0, 1.0, (n, s)))
    bad = rng.random(n) < 0.15
    err[bad] = np.inf
    samples = rng.integers(1, 400, (n, s)).astype(float)
    screen = err * np.exp(rng.normal(0.0, 0.7, (n, s)))  # an approximation, not a bound
    screen[bad] = np.nan
    return err, samples, screen


def _fold(rng: np.random.Generator, err: np.ndarray, screen: np.ndarray) -> screening._Fold:
    n, s = err.shape
    fd = screening._Fold(n, 1, s)
    fd.lin_stats[:, 0] = screen
    fd.eps_lb = np.where(np.isfinite(err), err * rng.random(err.shape), np.inf)  # the rest bounds: below the truth
    return fd


@settings(max_examples=80, deadline=None)
@given(n=st.integers(2, 25), s=st.integers(1, 2), n_folds=st.integers(1, 2), seed=st.integers(0, 2**31))
def test_the_reference_is_the_full_scorings_whatever_the_bounds(n, s, n_folds, seed):
    rng = np.random.default_rng(seed)
    truths = [_truth(rng, n, s) for _ in range(n_folds)]
    folds = [_fold(rng, err, screen) for err, _, screen in truths]

    def fake_run(grid, folds, which, eval_cases, simulator, map_fn, chunk, options, label, per_fold):
        for f, w in enumerate(which):
            if not len(w):
                continue
            err, samples, _ = truths[f]
            bounds = per_fold(f).get("eps_bounds")
            e = err[w]
            finite = np.isfinite(e).all(axis=1)  # an inadmissible model "diverges": complete, error inf
            stopped = finite & (np.all(e > bounds * (1.0 + 1e-9), axis=1) if bounds is not None else False)
            seen = np.where(stopped[:, None], np.minimum(e, (bounds if bounds is not None else e) * 1.01), e)
            stats = np.full((len(w), 3, s), np.nan)
            stats[:, 0] = seen
            best, best_model = np.full((2, s), np.inf), np.full(s, -1)
            ok = np.flatnonzero(~stopped & finite)
            for j in range(s):
                if len(ok):
                    k = ok[np.argmin(e[ok, j])]
                    best[:, j], best_model[j] = (e[k, j], samples[w[k], j]), w[k]
            folds[f].store(ChunkScores(f, 0, np.full(len(w), np.nan), np.zeros(len(w), dtype=bool),
                                       np.zeros((len(w), 1)), stats, best, ~stopped, np.asarray(w), best_model),
                           linear=False)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(screening, "_run", fake_run)
        reference = screening._reference(None, folds, [()] * n_folds, None, None, 1, {})
    for f, (err, samples, _) in enumerate(truths):
        e = np.where(np.isfinite(err), err, np.inf)
        k = np.argmin(e, axis=0)  # the smallest true error per state, ties to the lower index
        full = (e[k, np.arange(s)], samples[k, np.arange(s)], np.where(np.isfinite(e.min(axis=0)), k, -1))
        np.testing.assert_array_equal(reference[f], reference_samples(full))
