"""The one-standard-error rule (``ident.sindy.parsimony``) against the module docstring's definition typed in by loops
(issue 33), on random grid tables: hypothesis varies the points, folds, evaluation cases, errors (some not
finite), criteria, sparsities, floors and the weight W.

    D_pc = ln(e_pc + f) - ln(e_p*c + f)   over the (fold, eval case) pairs (folds in order, each fold's own cases)
    SE_p = W sd(D_p) / sqrt(m)            (sample standard deviation, m pairs)
    admitted: criterion(p) - criterion(p*) <= SE_p;  p* = the first ranked point, always admitted
    order: the admitted sparsest first (ties: the lower criterion, i.e. the ranked order), then the rest in order
"""

from __future__ import annotations

import math
import statistics

import numpy as np
import pandas as pd
import pytest
from hypothesis import Phase, given, settings
from hypothesis import strategies as st

from svgpipe.ident.sindy.parsimony import (
    PARSIMONY_RULES,
    feedback_counts,
    log_weights,
    one_se_order,
    paired_log_errors,
)

NO_SHRINK = (Phase.explicit, Phase.reuse, Phase.generate)  # a failure reported at once: mutmut runs these per mutant

KEYS = ["normalize", "threshold_CL", "threshold_CM", "alpha_CL", "alpha_CM"]
A0 = {"alpha_CL": 0.0, "alpha_CM": 0.0}
FAST = settings(max_examples=25, deadline=None, phases=NO_SHRINK)


def _grid(data, n_points: int, n_folds: int, n_cases: list[int]):
    """A grid table (one row per point and fold, each fold's eval cases its own columns) and the ranked points."""
    order = data.draw(st.permutations(range(n_points)), label="rank")  # which point has which criterion rank
    errors = {}  # the best-ranked point's errors are finite (a point with a diverged case ranks last in the grid)
    for p in range(n_points):
        for f in range(n_folds):
            for c in range(n_cases[f]):
                kind = data.draw(st.sampled_from(["ok"] * 8 + ["inf"]), label="kind") if p != order[0] else "ok"
                errors[p, f, c] = (10.0 ** data.draw(st.floats(-9, 0), label="log_e")) if kind == "ok" else np.inf
    rows = []
    for p in range(n_points):
        for f in range(n_folds):
            row = {"normalize": bool(p % 2), "threshold_CL": 0.1 * p, "threshold_CM": 0.2 * p, **A0,
                   "fold": f}
            for g in range(n_folds):
                for c in range(n_cases[g]):
                    row[f"eval_error:f{g}c{c}"] = errors[p, f, c] if g == f else np.nan
            rows.append(row)
    table = pd.DataFrame(rows).sample(frac=1.0, random_state=data.draw(st.integers(0, 99), label="shuffle"))
    crit = sorted(data.draw(st.lists(st.floats(-50, 50), min_size=n_points, max_size=n_points), label="crit"))
    d = data.draw(st.lists(st.integers(1, 8), min_size=n_points, max_size=n_points), label="d")
    ranked = pd.DataFrame([{"normalize": bool(p % 2), "threshold_CL": 0.1 * p, "threshold_CM": 0.2 * p,
                            **A0, "mean_aic_hat": crit[k], "mean_d": float(d[k])}
                           for k, p in enumerate(order)])
    return errors, table, ranked, list(order)


def _typed_in_logs(errors, order, n_folds, n_cases, floors):
    out = []
    for p in order:
        row = []
        for f in range(n_folds):
            fl = 0.0 if floors is None else floors[f]
            for c in range(n_cases[f]):
                e = errors[p, f, c]
                row.append(math.log(max(e + fl, 1e-300)) if math.isfinite(e) else math.inf)
        out.append(row)
    return out


@FAST
@given(data=st.data(), n_points=st.integers(2, 6), n_folds=st.integers(1, 3), with_floor=st.booleans(),
       weight=st.floats(0.5, 500.0), own_sparsity=st.booleans())
def test_the_order_is_the_one_se_rule_typed_in(data, n_points, n_folds, with_floor, weight, own_sparsity):
    n_cases = [data.draw(st.integers(1, 3), label="cases") for _ in range(n_folds)]
    errors, table, ranked, order = _grid(data, n_points, n_folds, n_cases)
    floors = [10.0 ** data.draw(st.floats(-8, -3), label="floor") for _ in range(n_folds)] if with_floor else None
    logs = _typed_in_logs(errors, order, n_folds, n_cases, floors)
    got_logs = paired_log_errors(table, ranked, floors)
    np.testing.assert_allclose(got_logs, logs, rtol=1e-12)

    sparsity = [float(data.draw(st.integers(0, 4), label="fb")) for _ in range(n_points)] if own_sparsity else None
    got, note = one_se_order(ranked, table, weight, floors, None if sparsity is None else np.array(sparsity))
    m = len(logs[0])
    crit = ranked["mean_aic_hat"].tolist()
    if m < 2:
        assert got.index.tolist() == ranked.index.tolist() and "no spread" in note["note"]
        return
    sparse = ranked["mean_d"].tolist() if sparsity is None else sparsity
    admitted, se = [0], [0.0] * n_points
    for k in range(1, n_points):
        diff = [a - b for a, b in zip(logs[k], logs[0], strict=True)]
        if all(math.isfinite(v) for v in diff):
            se[k] = weight * statistics.stdev(diff) / math.sqrt(m)
            # only a point sparser than the minimum can be picked, so only those are admitted (and counted)
            if crit[k] - crit[0] <= se[k] and sparse[k] < sparse[0]:
                admitted.append(k)
    want = sorted(admitted, key=lambda k: (sparse[k], k)) + [k for k in range(n_points) if k not in admitted]
    assert got.index.tolist() == [ranked.index[k] for k in want]
    pick = want[0]
    assert note["evaluation_pairs"] == m and note["log_weight"] == weight
    assert note["admitted_points"] == len(admitted)
    assert note["min_criterion"] == crit[0] and note["min_mean_d"] == ranked["mean_d"].iloc[0]
    assert note["picked_criterion"] == crit[pick] and note["picked_mean_d"] == ranked["mean_d"].iloc[pick]
    assert note["picked_se"] == pytest.approx(se[pick], rel=1e-9, abs=0.0)
    assert note["rule"] == "one-se"


def test_the_boundary_of_one_se_is_admitted():
    """criterion(p) - criterion(p*) == SE_p exactly: admitted (<=)."""
    table = pd.DataFrame([{"normalize": False, "threshold_CL": float(p), "threshold_CM": 0.0, **A0,
                           "fold": 0, "eval_error:a": ea, "eval_error:b": eb}
                          for p, (ea, eb) in enumerate([(1.0, 1.0), (math.e, 1.0)])])
    se = 4.0 * statistics.stdev([1.0, 0.0]) / math.sqrt(2)  # W = 4, D = (1, 0)
    ranked = pd.DataFrame([{"normalize": False, "threshold_CL": float(p), "threshold_CM": 0.0, **A0,
                            "mean_aic_hat": c, "mean_d": d} for p, c, d in ((0, 0.0, 5.0), (1, se, 3.0))])
    got, note = one_se_order(ranked, table, 4.0)
    assert got["threshold_CL"].tolist() == [1.0, 0.0] and note["picked_se"] == se
    ranked.loc[1, "mean_aic_hat"] = np.nextafter(se, np.inf)
    got, note = one_se_order(ranked, table, 4.0)
    assert got["threshold_CL"].tolist() == [0.0, 1.0] and note["picked_se"] == 0.0


def test_a_single_point_and_an_infinite_minimum_keep_the_ranked_order():
    table = pd.DataFrame([{"normalize": False, "threshold_CL": float(p), "threshold_CM": 0.0, **A0,
                           "fold": 0, "eval_error:a": 1e-3 * (p + 1), "eval_error:b": 2e-3} for p in range(2)])
    ranked = pd.DataFrame([{"normalize": False, "threshold_CL": float(p), "threshold_CM": 0.0, **A0,
                            "mean_aic_hat": c, "mean_d": d} for p, c, d in ((0, np.inf, 5.0), (1, np.inf, 3.0))])
    got, note = one_se_order(ranked, table, 4.0, rule="one-se-feedback")
    assert got["threshold_CL"].tolist() == [0.0, 1.0] and note["rule"] == "one-se-feedback"
    assert note["note"] == "2 evaluation case(s): no spread, the criterion's minimum"
    ranked.loc[0, "mean_aic_hat"] = 0.0  # a finite minimum and a diverged second point: the rule applies
    got, note = one_se_order(ranked, table, 4.0)
    assert got["threshold_CL"].tolist() == [0.0, 1.0] and note["evaluation_pairs"] == 2
    assert note["admitted_points"] == 1
    got, note = one_se_order(ranked.iloc[:1], table, 4.0)
    assert got["threshold_CL"].tolist() == [0.0] and note == {"rule": "one-se", "note": "a single usable grid point"}


@FAST
@given(refs=st.lists(st.lists(st.floats(1, 1e4), min_size=1, max_size=2), min_size=1, max_size=4),
       w=st.floats(0.5, 10))
def test_the_weight_is_the_mean_over_folds_of_the_summed_samples(refs, w):
    ref = [np.array(r) for r in refs]
    assert log_weights("bic-eff", w, ref) == pytest.approx(sum(sum(r) for r in refs) / len(refs), rel=1e-12)
    assert log_weights("eq11", w, ref) == w and log_weights("aic-eff", w, None) == w


@FAST
@given(data=st.data(), n_points=st.integers(1, 4), n_folds=st.integers(1, 3))
def test_feedback_counts_are_the_mean_over_folds_of_the_feedback_terms(data, n_points, n_folds):
    """Counted per equation: a feedback term in both equations (dC_L in the dC_L' and the dC_M' equation) is two
    coefficients and counts twice."""
    terms = ["dCL", "dCM", "h_ddot_b", "zK_dot_ug_uinf", "dCL*theta_dot", "dCM^2"]
    rows, want = [], []
    for p in range(n_points):
        counts = []
        for f in range(n_folds):
            cl = data.draw(st.lists(st.sampled_from(["dCL", "dCM", "h_ddot_b", "zK_dot_ug_uinf", "dCL*theta_dot"]),
                                    min_size=1, max_size=5, unique=True), label="cl")
            cm = data.draw(st.lists(st.sampled_from(["dCL", "dCM", "h_ddot_b", "zK_dot_ug_uinf", "dCM^2"]),
                                    min_size=1, max_size=5, unique=True), label="cm")
            counts.append(sum(t in ("dCL", "dCM", "dCL*theta_dot", "dCM^2") for t in cl)
                          + sum(t in ("dCL", "dCM", "dCL*theta_dot", "dCM^2") for t in cm))
            rows.append({"normalize": False, "threshold_CL": float(p), "threshold_CM": 0.0, **A0, "fold": f,
                         "support_CL": " + ".join(cl), "support_CM": " + ".join(cm)})
        want.append(sum(counts) / n_folds)
    table = pd.DataFrame(rows)
    ranked = pd.DataFrame([{"normalize": False, "threshold_CL": float(p), "threshold_CM": 0.0, **A0}
                           for p in reversed(range(n_points))])
    np.testing.assert_allclose(feedback_counts(table, ranked, terms), want[::-1], rtol=1e-12)


def test_the_rules_are_the_documented_names():
    assert PARSIMONY_RULES == ("min", "one-se", "one-se-feedback")  # sindy-grid.parsimony (README, config)
