"""The one-standard-error rule over the grid's criterion (ident.sindy.parsimony): a term earns its place against
the spread of the evaluation error over the (fold, eval case) pairs, not only against the sample count."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from svgpipe.ident.sindy.parsimony import log_weights, one_se_order, paired_log_errors

KEYS = ["normalize", "threshold_CL", "threshold_CM", "alpha_CL", "alpha_CM"]
A0 = {"alpha_CL": 0.0, "alpha_CM": 0.0}


def _tables(errors: dict[int, np.ndarray], crit: dict[int, float], d: dict[int, float]
            ) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Grid and ranked tables of points p (threshold p) with per-fold eval errors ``errors[p]`` (folds, cases)."""
    rows = []
    n_folds, n_cases = next(iter(errors.values())).shape
    for p, e in errors.items():
        for f in range(n_folds):
            row = {"normalize": False, "threshold_CL": float(p), "threshold_CM": float(p), **A0, "fold": f}
            for g in range(n_folds):
                for c in range(n_cases):
                    row[f"eval_error:f{g}c{c}"] = e[f, c] if g == f else np.nan
            rows.append(row)
    table = pd.DataFrame(rows)
    ranked = pd.DataFrame([{"normalize": False, "threshold_CL": float(p), "threshold_CM": float(p), **A0,
                            "mean_aic_hat": crit[p], "mean_d": d[p]} for p in sorted(crit, key=crit.get)])
    return table, ranked


def test_a_term_that_helps_some_cases_and_hurts_others_does_not_earn_its_place() -> None:
    rng = np.random.default_rng(0)
    base = np.full((2, 3), 1e-3)
    noisy = base * np.exp(rng.normal(0.0, 0.3, base.shape))  # the richer model: better or worse case by case
    errors = {0: noisy, 1: base, 2: base * 50.0}
    w = 100.0
    logs = np.log(noisy.ravel()) - np.log(base.ravel())
    se = w * logs.std(ddof=1) / np.sqrt(6)
    crit = {0: 0.0, 1: 0.5 * se, 2: 400.0}  # point 1 is within one SE of point 0, point 2 far beyond
    table, ranked = _tables(errors, crit, {0: 6.0, 1: 4.0, 2: 2.0})
    order, note = one_se_order(ranked, table, w)
    assert order["threshold_CL"].tolist() == [1.0, 0.0, 2.0]  # the sparsest admitted first, then the rest
    assert note["picked_mean_d"] == 4.0 and note["min_mean_d"] == 6.0 and note["evaluation_pairs"] == 6
    assert note["picked_se"] == pytest.approx(se)


def test_a_term_that_lowers_every_case_alike_keeps_its_place() -> None:
    """A consistent improvement (sd of the paired log errors 0) has no spread to hide in: the criterion decides."""
    base = np.full((2, 3), 1e-3)
    errors = {0: base / 3.0, 1: base}
    table, ranked = _tables(errors, {0: 0.0, 1: 1e-6}, {0: 6.0, 1: 4.0})
    order, note = one_se_order(ranked, table, 100.0)
    assert order["threshold_CL"].tolist() == [0.0, 1.0] and note["picked_mean_d"] == 6.0


def test_one_evaluation_pair_has_no_spread() -> None:
    errors = {0: np.array([[1e-3]]), 1: np.array([[2e-3]])}
    table, ranked = _tables(errors, {0: 0.0, 1: 0.1}, {0: 6.0, 1: 2.0})
    order, note = one_se_order(ranked, table, 100.0)
    assert order["threshold_CL"].tolist() == [0.0, 1.0] and "no spread" in note["note"]


def test_the_floor_and_the_weights() -> None:
    """Errors below the ROM's resolution floor do not count as a difference; W is sum_s n_s or eq11's weight."""
    errors = {0: np.array([[1e-9, 3e-9]]), 1: np.array([[5e-9, 1e-9]])}
    table, ranked = _tables(errors, {0: 0.0, 1: 1.0}, {0: 6.0, 1: 4.0})
    spread = np.ptp(paired_log_errors(table, ranked)[1] - paired_log_errors(table, ranked)[0])
    floored = paired_log_errors(table, ranked, [1e-3])
    assert spread > 1.0 and np.ptp(floored[1] - floored[0]) < 1e-5
    assert log_weights("eq11", 2.0, [np.array([10.0, 20.0])]) == 2.0
    assert log_weights("bic-eff", 2.0, [np.array([10.0, 20.0]), np.array([30.0, 40.0])]) == 50.0


def test_one_se_feedback_only_makes_the_load_feedback_earn_its_place() -> None:
    """one-se-feedback: among the points within one SE, the fewest load-feedback terms (then the lowest criterion),
    so a sparser point without a motion term the truth has is not preferred to one with it."""
    from svgpipe.ident.sindy.parsimony import feedback_counts

    rng = np.random.default_rng(1)
    base = np.full((2, 3), 1e-3)
    noisy = base * np.exp(rng.normal(0.0, 0.3, base.shape))
    errors = {0: noisy, 1: base, 2: base * 1.01}
    table, ranked = _tables(errors, {0: 0.0, 1: 1.0, 2: 2.0}, {0: 5.0, 1: 4.0, 2: 2.0})
    supports = {0: ("dCL + h_ddot_b + zK_dot_ug_uinf", "dCM + zK_dot_ug_uinf"),
                1: ("h_ddot_b + zK_dot_ug_uinf", "zW_dot_hdot_b + zK_dot_ug_uinf"),
                2: ("zK_dot_ug_uinf", "zK_dot_ug_uinf")}
    table["support_CL"] = [supports[int(p)][0] for p in table["threshold_CL"]]
    table["support_CM"] = [supports[int(p)][1] for p in table["threshold_CL"]]
    terms = ["dCL", "dCM", "h_ddot_b", "zW_dot_hdot_b", "zK_dot_ug_uinf", "dCL*theta_dot"]
    counts = feedback_counts(table, ranked, terms)
    assert counts.tolist() == [2.0, 0.0, 0.0]
    order, note = one_se_order(ranked, table, 1e4, sparsity=counts, rule="one-se-feedback")
    assert order["threshold_CL"].iloc[0] == 1.0 and note["rule"] == "one-se-feedback"  # not the sparsest, point 2
    plain, _ = one_se_order(ranked, table, 1e4)
    assert plain["threshold_CL"].iloc[0] == 2.0  # one-se takes the sparsest admitted point


@pytest.mark.parametrize("rule", ["one-se", "one-se-feedback"])
def test_sindy_grid_with_the_rule_keeps_a_clean_truth_and_says_how_it_chose(rule: str) -> None:
    """On a clean clamped-wing truth (lift and moment from z_K' alone, simulated by the coupled ROM) the truth's terms
    lower every case's error alike: both rules keep the exact support, and the model records the rule."""
    from svgpipe.ident.sindy.selection import sindy_grid
    from svgpipe.ident.sindy.simulator import CoupledRomSimulator
    from svgpipe.physics.structure import PAPER_STRUCTURE
    from tests.ident.sindy.test_admissibility import REF, TERMS, _dataset

    xi = np.zeros((2, len(TERMS)))
    xi[:, TERMS.index("zK_dot_ug_uinf")] = 6.21, 1.64
    features, evals, folds = _dataset(xi, "clamped")
    sim = CoupledRomSimulator(tuple(TERMS), PAPER_STRUCTURE, REF, {"mode": "clamped", "admissibility_dt": 4e-3})
    grid = (np.logspace(-4, 1, 6), np.logspace(-8, 0, 3))
    out = sindy_grid(features, folds, evals, TERMS, *grid, sim, parsimony=rule)
    np.testing.assert_array_equal(out.min_aic.support, xi != 0)
    note = out.min_aic.metadata["parsimony"]
    assert note["rule"] == rule and note["picked_mean_d"] <= note["min_mean_d"]
    assert "one standard error" in out.min_aic.metadata["selection"]
    with pytest.raises(ValueError, match="parsimony"):
        sindy_grid(features, folds, evals, TERMS, *grid, sim, parsimony="two-se")


def test_only_points_sparser_than_the_minimum_are_admitted_and_counted() -> None:
    """A denser point within one SE of the minimum can never be picked (the minimum beats it on both keys), so it is
    not admitted (nor counted); a sparser one within one SE is; and sparser_than_minimum names the sparser points
    (fewer feedback terms for one-se-feedback) that no fold refused."""
    from svgpipe.ident.sindy.parsimony import sparser_than_minimum

    rng = np.random.default_rng(2)
    base = np.full((2, 3), 1e-3)
    errors = {0: base, 1: base * np.exp(rng.normal(0.0, 0.3, base.shape)),
              2: base * np.exp(rng.normal(0.0, 0.3, base.shape)), 3: base * 1e3}
    table, ranked = _tables(errors, {0: 0.0, 1: 1.0, 2: 1.0, 3: 5e4}, {0: 4.0, 1: 6.0, 2: 3.0, 3: 1.0})
    order, note = one_se_order(ranked, table, 1e4)
    assert order["threshold_CL"].tolist()[:2] == [2.0, 0.0] and note["admitted_points"] == 2  # point 1 is denser
    supports = {0: "dCL + zK_dot_ug_uinf", 1: "dCL + dCM + zK_dot_ug_uinf", 2: "zK_dot_ug_uinf", 3: "zK_dot_ug_uinf"}
    table["support_CL"] = [supports[int(p)] for p in table["threshold_CL"]]
    table["support_CM"] = "zK_dot_ug_uinf"
    summary = ranked.sort_values("threshold_CL").reset_index(drop=True)
    summary["reason"] = ["", "", "", "rhp-pole"]
    terms = ["dCL", "dCM", "zK_dot_ug_uinf"]
    fb = sparser_than_minimum(summary, table, ranked.iloc[:1], terms, "one-se-feedback")
    assert fb.tolist() == [False, False, True, False]  # 3 has no feedback either, but a fold refused it
    assert sparser_than_minimum(summary, table, ranked.iloc[:1], terms, "one-se").tolist() == [False, False, True,
                                                                                               False]


def test_a_feedback_term_in_both_equations_counts_twice() -> None:
    """dC_L in the dC_L' and in the dC_M' equation is two coefficients: two feedback terms, as dC_L + dC_M in one."""
    from svgpipe.ident.sindy.parsimony import feedback_counts

    table, ranked = _tables({0: np.full((2, 3), 1e-3), 1: np.full((2, 3), 1e-3)}, {0: 0.0, 1: 1.0}, {0: 3.0, 1: 3.0})
    supports = {0: ("dCL + zK_dot_ug_uinf", "dCL + zK_dot_ug_uinf"),
                1: ("dCL + dCM + zK_dot_ug_uinf", "zK_dot_ug_uinf")}
    table["support_CL"] = [supports[int(p)][0] for p in table["threshold_CL"]]
    table["support_CM"] = [supports[int(p)][1] for p in table["threshold_CL"]]
    counts = feedback_counts(table, ranked, ["dCL", "dCM", "zK_dot_ug_uinf"])
    assert counts.tolist() == [2.0, 2.0]
