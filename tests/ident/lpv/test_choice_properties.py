"""The coupled-ROM errors that score the exported LPV candidate, against their definitions (issue 33, blind mutant
20: the relative squared error normalised by the SIMULATED load's energy passed every test).

Typed in from :mod:`svgpipe.ident.lpv.choice` and README ("relative squared error on the whole training
schedules"): per training case and load, E = sum (y_sim - y_meas)^2 / sum y_meas^2 -- relative to the MEASURED
load, like :func:`svgpipe.ident.metrics.nrmse` and the LOSO error -- averaged over the cases and both loads; the
NRMSE is sqrt of the same ratio, averaged. The coupled ROM is replaced by known simulated totals, so the test
checks the arithmetic alone."""

from __future__ import annotations

import numpy as np
import pytest

import svgpipe.ident.lpv.choice as choice


def _judge(monkeypatch, measured: list[np.ndarray], simulated: list[np.ndarray]) -> choice._Judge:
    def fake_totals(models, records, forcings, fly, *, couple, **kw):
        by_case = {id(r): s for r, s in zip(train, simulated, strict=True)}
        return [[by_case[id(r)] for r in records] for _ in models], []

    monkeypatch.setattr(choice, "coupled_totals", fake_totals)
    train = [object() for _ in measured]
    return choice._Judge(train, measured, [None] * len(measured), fly=None, couple=False, settings=None, kw={})


def test_a_load_simulated_twice_too_large_has_relative_squared_error_one(monkeypatch):
    t = np.linspace(0.0, 1.0, 200)
    meas = [np.column_stack([np.sin(7 * t), 0.3 * np.cos(5 * t)]), np.column_stack([t**2, -t])]
    judge = _judge(monkeypatch, meas, [2.0 * m for m in meas])
    (e, sq), = judge.errors(["model"])
    assert sq == pytest.approx(1.0, rel=1e-12)  # sum (2m - m)^2 / sum m^2 (by the simulated: 1/4)
    assert e == pytest.approx(1.0, rel=1e-12)
    # and a model that simulates nothing has error one too (by the simulated energy: 1e300)
    judge = _judge(monkeypatch, meas, [np.zeros_like(m) for m in meas])
    assert judge.errors(["model"])[0][1] == pytest.approx(1.0, rel=1e-12)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_errors_are_the_formula_typed_in(monkeypatch, seed):
    rng = np.random.default_rng(seed)
    meas = [rng.standard_normal((150, 2)) * [1.0, 0.2] for _ in range(3)]
    sim = [m + rng.standard_normal(m.shape) * rng.uniform(0.05, 0.8) * [1.0, 0.2] for m in meas]
    judge = _judge(monkeypatch, meas, sim)
    (e, sq), = judge.errors(["model"])
    ratios = [np.sum((s[:, i] - m[:, i]) ** 2) / np.sum(m[:, i] ** 2) for m, s in zip(meas, sim, strict=True)
              for i in (0, 1)]
    assert sq == pytest.approx(np.mean(ratios), rel=1e-12)
    assert e == pytest.approx(np.mean(np.sqrt(ratios)), rel=1e-12)
    # the held-out (LOSO) error of the same simulations is the same ratio: one normalisation for both
    assert judge.loso([("model", j) for j in range(3)]) == pytest.approx(np.mean(ratios), rel=1e-12)
