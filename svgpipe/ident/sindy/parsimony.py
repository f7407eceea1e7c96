"""Parsimony under model-form error: the one-standard-error rule over the grid's criterion (issue 26, section 1).

The criterion (``sindy-grid.criterion``) penalises a term against the sample count; on data the library does not
contain exactly (a differentiation bias, a Wagner function outside the library, noise the eval cases see
differently) a term can lower the criterion by less than what the criterion itself is uncertain by. The rule of
Breiman et al. (1984) / Hastie, Tibshirani and Friedman (ESL, sec. 7.10) then picks the **sparsest grid point
whose criterion is within one standard error of the minimum**.

The standard error is that of the criterion's DIFFERENCE to the best point p*, paired over the evaluation cases
of every fold (the same cases score both models, so what they share cancels)::

    D_pc = ln(e_pc + f) - ln(e_p*c + f)          c over the (fold, eval case) pairs, m of them
    SE_p = W sd(D_p) / sqrt(m)
    admitted: mean criterion(p) - mean criterion(p*) <= SE_p

e_pc the case's relative simulation error (``eval_error:<case>`` of the grid table), f the fold's ROM resolution
floor (:func:`svgpipe.ident.sindy.criteria.resolution_floor`, mean over states; 0 for eq11), W the criterion's
weight of ln(error): the sum over states of the fold's reference effective samples n_s for the effective-sample
criteria (a uniform factor r on every error moves the score by sum_s n_s ln r), ``log_weight`` (2) for eq11.
A term that lowers every case's error alike (a bias it genuinely removes) has sd(D) ~ 0 and keeps its place as
under the criterion alone; one that helps some cases and hurts others (noise, aliasing) does not. With fewer
than 2 pairs (one fold, one eval case) there is no spread and the rule is the criterion's minimum.

Among the admitted points the fewest mean non-zero terms wins, then the lowest criterion (then the tie-breaks of
:func:`svgpipe.ident.sindy.selection.ranked_points`). Since the minimum has the lowest criterion, only a point
SPARSER than the minimum can be picked, so the admitted points are the minimum and the sparser points within one SE
(``admitted_points`` counts them). With screened scoring every point sparser than the minimum is simulated
nonlinearly before the rule is applied (:func:`sparser_than_minimum`; whatever its lower bound: with two
evaluation pairs a point far worse on one case is within one SE when it is better on the other), so the screened
and the full scoring admit the same points and pick the same one.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from svgpipe.ident.sindy.grid import POINT_KEYS

PARSIMONY_RULES = ("min", "one-se", "one-se-feedback")
"""``sindy-grid.parsimony``: min (the criterion's minimum, the rule before issue 26), one-se (the sparsest point
within one SE), one-se-feedback (among the points within one SE, the fewest load-feedback terms, then the lowest
criterion: only a load-feedback term must earn its place against the spread)."""
KEYS = list(POINT_KEYS)


def log_weights(criterion: str, log_weight: float, reference: Sequence[NDArray] | None) -> float:
    """W of the module docstring: the mean over folds of sum_s n_s (effective-sample criteria), or ``log_weight``."""
    if criterion == "eq11" or reference is None:
        return float(log_weight)
    return float(np.mean([np.sum(r) for r in reference]))


def paired_log_errors(table: pd.DataFrame, ranked: pd.DataFrame, floors: Sequence[float] | None = None
                      ) -> NDArray[np.float64]:
    """(n_ranked, m) ``ln(e + f)`` of each ranked point over every (fold, eval case) pair in a fixed order;
    +inf where not finite. ``floors[f]`` the resolution floor of fold f (0 without)."""
    cols = [c for c in table.columns if c.startswith("eval_error:")]
    folds = sorted(table["fold"].unique())
    blocks = []
    for f in folds:
        rows = table[table["fold"] == f].set_index(KEYS)
        use = [c for c in cols if rows[c].notna().any()]
        err = rows.reindex(pd.MultiIndex.from_frame(ranked[KEYS]))[use].to_numpy(dtype=float)
        fl = 0.0 if floors is None else float(floors[f])
        with np.errstate(divide="ignore", invalid="ignore"):
            blocks.append(np.where(np.isfinite(err), np.log(np.maximum(err + fl, 1e-300)), np.inf))
    return np.concatenate(blocks, axis=1)


def feedback_counts(table: pd.DataFrame, ranked: pd.DataFrame, terms: Sequence[str]) -> NDArray[np.float64]:
    """Per ranked point the mean over folds of its load-feedback terms (dC_L, dC_M and terms built on them), counted
    per equation: a term in both the dC_L' and the dC_M' equation is two coefficients, so it counts twice."""
    feedback = {t for t in terms if "dCL" in t or "dCM" in t}
    sup = (table["support_CL"] + " + " + table["support_CM"]).str.split(" + ", regex=False)
    n = sup.map(lambda s: sum(t in feedback for t in s)).astype(float)
    mean = n.groupby([table[k] for k in KEYS], sort=False).mean()
    return mean.reindex(pd.MultiIndex.from_frame(ranked[KEYS])).to_numpy(dtype=float)


def one_se_order(ranked: pd.DataFrame, table: pd.DataFrame, weight: float,
                 floors: Sequence[float] | None = None, sparsity: NDArray | None = None,
                 rule: str = "one-se") -> tuple[pd.DataFrame, dict]:
    """``ranked`` (usable points, best criterion first) reordered by the one-standard-error rule: the admitted
    points sparsest first (``sparsity``, default the mean non-zero terms; ties: the lower criterion), then the rest
    in criterion order; and a note (the minimum, the pick, the SE)."""
    if len(ranked) < 2:
        return ranked, {"rule": rule, "note": "a single usable grid point"}
    logs = paired_log_errors(table, ranked, floors)
    m = logs.shape[1]
    crit = ranked["mean_aic_hat"].to_numpy(dtype=float)
    if m < 2 or not np.isfinite(crit[0]):
        return ranked, {"rule": rule, "note": f"{m} evaluation case(s): no spread, the criterion's minimum"}
    diff = logs - logs[0]
    with np.errstate(invalid="ignore"):
        se = weight * np.std(diff, axis=1, ddof=1) / np.sqrt(m)
    delta = crit - crit[0]
    sparse = ranked["mean_d"].to_numpy(dtype=float) if sparsity is None else np.asarray(sparsity, dtype=float)
    # only a point sparser than the minimum can be picked (among equally sparse ones the lower criterion wins, and
    # the minimum has the lowest): the admitted set is the minimum and the sparser points within one SE
    ok = np.isfinite(se) & (delta <= se) & (sparse < sparse[0])
    ok[0] = True
    idx = np.flatnonzero(ok)
    admitted = idx[np.lexsort((idx, sparse[idx]))]
    order = np.concatenate([admitted, np.flatnonzero(~ok)])
    pick = int(order[0])
    note = {"rule": rule, "evaluation_pairs": int(m), "log_weight": weight,
            "min_criterion": float(crit[0]), "min_mean_d": float(ranked["mean_d"].iloc[0]),
            "picked_criterion": float(crit[pick]), "picked_mean_d": float(ranked["mean_d"].iloc[pick]),
            "picked_se": float(se[pick]) if pick else 0.0, "admitted_points": int(ok.sum())}
    return ranked.iloc[order], note


def sparser_than_minimum(summary: pd.DataFrame, table: pd.DataFrame, best: pd.DataFrame, terms: Sequence[str],
                         rule: str) -> NDArray[np.bool_]:
    """Per row of ``summary`` (every grid point): sparser than the lowest-criterion point ``best`` (a one-row
    frame of :func:`svgpipe.ident.sindy.selection.ranked_points`) under ``rule``'s
    sparsity (mean non-zero terms for one-se, load-feedback terms for one-se-feedback) and not refused in a
    fold (``reason`` rhp-pole / fast-pole: never simulated, +inf in any scoring): the points the one-SE rules
    could pick instead of the minimum."""
    if rule == "one-se-feedback":
        sparse, ref = feedback_counts(table, summary, terms), feedback_counts(table, best, terms)[0]
    else:
        sparse, ref = summary["mean_d"].to_numpy(dtype=float), float(best["mean_d"].iloc[0])
    refused = summary["reason"].isin(["rhp-pole", "fast-pole"]).to_numpy() if "reason" in summary else False
    return (sparse < ref) & ~refused
