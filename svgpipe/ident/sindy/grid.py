"""The cross-validated STLSQ grid scored by AIC-hat (Eq. 11), and the model selection.

Flow: :func:`case_lsq` (QR factor of [Theta | Y] per case) -> :func:`fold_lsq` (combined over a fold's
training cases: one Gram and one factor per fold, computed once) ->
:func:`stlsq_grid` (STLSQ at every grid point and fold, distinct supports deduplicated; this module) ->
:func:`~svgpipe.ident.sindy.scores.score_supports` (each distinct model of each fold simulated ONCE on the
fold's evaluation cases, in chunks mapped through an executor) ->
:func:`~svgpipe.ident.sindy.selection.grid_table` / :func:`~svgpipe.ident.sindy.selection.summary_table` ->
:func:`~svgpipe.ident.sindy.selection.select_min_aic` (lowest mean AIC-hat over folds, refit on all cases) and
:func:`~svgpipe.ident.sindy.selection.overfit_model`. :func:`svgpipe.ident.sindy.selection.sindy_grid` runs the chain.

How per-equation thresholds enter the grid (the design choice)
---------------------------------------------------------------
A grid point is ``(normalize, alpha_CL, alpha_CM, threshold_CL, threshold_CM)``. With ``per_equation=False``
the two thresholds are equal and so are the alphas (exactly ``pysindy.STLSQ(threshold, alpha, normalize_columns)``);
with ``per_equation=True`` (the default) the grid is the full product ``thresholds x thresholds`` for every
``(normalize, alpha)``, so it *contains* the shared-threshold grid as its diagonal and AIC-hat chooses
among both. This product is cheap: pysindy's STLSQ treats each equation independently (an equation whose
support is fixed is at a fixed point; see :mod:`svgpipe.ident.sindy.stlsq`), so equation i's support depends
only on ``(normalize, alpha, threshold_i)`` and STLSQ runs only ``len(thresholds) x len(alphas)`` times per
``normalize`` and fold, exactly as for the shared grid. Only the number of distinct models (pairs of
per-equation supports) grows, and with the unbiased refit a model is a function of its support alone, so
each distinct pair is simulated once; the product adds tens of models, not thousands. The AIC-hat must be
computed per pair (the coupled ROM couples the equations through the structure), which is why the
equations are not selected separately.

One alpha per equation (``per_equation_alpha``, the stage's default)
-------------------------------------------------------------------
The same argument holds for alpha: equation i's support depends on ``(normalize, alpha_i, threshold_i)`` alone, so
STLSQ still runs ``len(thresholds) x len(alphas)`` times per ``normalize`` and fold. The plain product of the two
equations' settings would be ``(len(thresholds) len(alphas))^2`` points per normalize (780,000 on the default
grid), nearly all of them copies: two settings of an equation are *equivalent* when they give that equation the
same support in every fold and in the refit on all cases (and converge alike); with the unbiased refit
equivalent settings give the same models in every fold, the same scores and the same selected model. So the grid
is the shared-alpha grid above plus, per normalize, one point per pair of the two equations' setting classes
whose representatives have different alphas (a pair with equal alphas is a shared-alpha point already). A class's
representative is the setting the tie-break prefers (:func:`setting_classes`: the largest threshold, then the
largest alpha), so a selection over this grid is the selection over the full product (the same model; a tie is
resolved towards the same hyperparameters or an equivalent point). The distinct models grow to at most the
product of each equation's distinct supports per fold (on the demo 829 / 761 -> 2609 / 2234, README
"Parsimony under model-form error").

Units: thresholds apply to the coefficients in the units of the library columns (``normalize=False``) or
of the 2-norm-normalized columns (``normalize=True``, pysindy's convention); alpha is the ridge weight
in the same units as ``Theta^T Theta`` (or the normalized Gram).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray

from svgpipe.ident.sindy.stlsq import LsqData, stlsq_batch

EQUATIONS = ("CL", "CM")
"""Equation labels in the order of the model's targets (dC_L/dt, dC_M/dt)."""
POINT_KEYS = ("normalize", "alpha_CL", "alpha_CM", "threshold_CL", "threshold_CM")
"""The columns that name a grid point."""


# ----------------------------------------------------------------------------- least-squares data
def case_lsq(features: Mapping[str, tuple[ArrayLike, ArrayLike]]) -> dict[str, LsqData]:
    """``{case_id: LsqData}`` (QR factor of ``[Theta | Y]``) from
    ``{case_id: (Theta (n_t, p), Y (n_t, 2))}``."""
    return {cid: LsqData.from_arrays(th, y) for cid, (th, y) in features.items()}


def fold_lsq(data: Mapping[str, LsqData], case_ids: Iterable[str]) -> LsqData:
    """The least-squares data of the concatenated cases ``case_ids`` (in the given order); its ``.gram``
    is the fold's Gram ``(Theta^T Theta, Theta^T Y)``."""
    ids = list(case_ids)
    if not ids:
        raise ValueError("a fold needs at least one training case")
    return LsqData.combine([data[c] for c in ids])


# ---------------------------------------------------------------------------------------- the grid
@dataclass(frozen=True)
class GridModel:
    """One distinct model of a fold: support and unbiased coefficients (2, n_terms); d non-zeros."""

    support: NDArray[np.bool_]
    coefficients: NDArray[np.float64]

    @property
    def d(self) -> int:
        return int(self.support.sum())


@dataclass(frozen=True)
class GridResult:
    """STLSQ over the grid and the folds.

    ``points``: DataFrame (normalize, alpha_CL, alpha_CM, threshold_CL, threshold_CM), one row per grid point;
    ``model_index[f, k]``: index into ``models[f]`` of grid point k's model in fold f;
    ``converged[f, k]``: both equations' supports settled within max_iter.
    """

    terms: tuple[str, ...]
    points: pd.DataFrame
    model_index: NDArray[np.int64]
    models: tuple[tuple[GridModel, ...], ...]
    converged: NDArray[np.bool_]

    @property
    def n_folds(self) -> int:
        return len(self.models)

    @property
    def n_models(self) -> int:
        """Number of distinct models over all folds (= number of ROM simulations needed per eval case)."""
        return sum(len(m) for m in self.models)


def grid_points(
    thresholds: ArrayLike,
    alphas: ArrayLike,
    *,
    normalize: Sequence[bool] = (False, True),
    per_equation: bool = True,
) -> pd.DataFrame:
    """The shared-alpha grid points in a deterministic order: normalize, threshold_CL, threshold_CM, alpha
    (fastest); ``alpha_CL == alpha_CM``. ``_k_CL``, ``_k_CM``: each equation's (threshold, alpha) setting index,
    threshold-major (``i_threshold * len(alphas) + i_alpha``)."""
    thr = np.asarray(thresholds, dtype=float).ravel()
    al = np.asarray(alphas, dtype=float).ravel()
    if thr.size == 0 or al.size == 0 or len(normalize) == 0:
        raise ValueError("the grid needs at least one threshold, one alpha and one normalize value")
    rows = []
    for norm in normalize:
        for i1, t1 in enumerate(thr):
            for i2, t2 in enumerate(thr) if per_equation else [(i1, t1)]:
                for ia, a in enumerate(al):
                    rows.append((bool(norm), float(a), float(a), float(t1), float(t2),
                                 i1 * al.size + ia, i2 * al.size + ia))
    return pd.DataFrame(rows, columns=[*POINT_KEYS, "_k_CL", "_k_CM"])


def setting_classes(signatures: Sequence[tuple], thresholds: NDArray, alphas: NDArray) -> list[int]:
    """One representative setting per class of equal ``signatures`` (one signature per (threshold, alpha) setting
    k, threshold-major): the one :func:`svgpipe.ident.sindy.selection.ranked_points` breaks a tie towards (the
    largest threshold, then the largest alpha). Returned in the order of the classes' first settings."""
    best: dict[tuple, int] = {}
    n_al = alphas.size
    for k, sig in enumerate(signatures):
        key = (thresholds[k // n_al], alphas[k % n_al])
        j = best.get(sig)
        if j is None or key > (thresholds[j // n_al], alphas[j % n_al]):
            best[sig] = k
    return list(best.values())


def stlsq_grid(
    folds: Sequence[LsqData | tuple[ArrayLike, ArrayLike]],
    terms: Sequence[str],
    thresholds: ArrayLike,
    alphas: ArrayLike,
    *,
    normalize: Sequence[bool] = (False, True),
    per_equation: bool = True,
    per_equation_alpha: bool = False,
    refit: LsqData | tuple[ArrayLike, ArrayLike] | None = None,
    max_iter: int = 20,
) -> GridResult:
    """STLSQ (unbiased refit) at every grid point for every fold, from each fold's training Gram.

    ``folds``: per fold the :class:`LsqData` of its training cases (:func:`fold_lsq`; the refit then has
    least-squares accuracy) or just its Gram ``(G, b)``, ``b`` (n_terms, 2). Distinct supports are
    deduplicated per fold; their coefficients are the refit on that fold's training data.

    ``per_equation_alpha`` (needs ``per_equation``): also the points with one alpha per equation, one per pair of
    setting classes (module docstring); ``refit``: the data of the refit on all cases, whose support is part of
    a setting's class (without it the classes are those of the folds alone).
    """
    terms = tuple(terms)
    thr = np.asarray(thresholds, dtype=float).ravel()
    al = np.asarray(alphas, dtype=float).ravel()
    if per_equation_alpha and not per_equation:
        raise ValueError("per_equation_alpha needs per_equation (one alpha per equation with one threshold for both)")
    pts = grid_points(thr, al, normalize=normalize, per_equation=per_equation)
    n_thr, n_al, p = thr.size, al.size, len(terms)
    n_set = n_thr * n_al
    # STLSQ items per normalize: all (threshold, alpha) settings, threshold-major
    tt = np.repeat(thr, n_al)
    aa = np.tile(al, n_thr)
    norms = list(dict.fromkeys(bool(n) for n in normalize))
    n_eq = len(EQUATIONS)
    sids: list[dict[bool, NDArray]] = []  # per fold, per normalize: (n_eq, n_set) equation-support ids
    convs: list[dict[bool, NDArray]] = []  # per fold, per normalize: (n_eq, n_set)
    eq_store: list[tuple[list[NDArray], list[NDArray]]] = []  # per fold: per equation (supports, coefficients)
    for f, data in enumerate(folds):
        lsq = data if isinstance(data, LsqData) else None
        g, b = data.gram if isinstance(data, LsqData) else data
        if np.shape(g) != (p, p) or np.shape(b) != (p, n_eq):
            raise ValueError(f"fold {f}: Gram shapes {np.shape(g)}, {np.shape(b)} do not match {p} terms x 2")
        eq_ids: list[dict[bytes, int]] = [{} for _ in EQUATIONS]
        sup_f: list[list[NDArray]] = [[] for _ in EQUATIONS]
        coef_f: list[list[NDArray]] = [[] for _ in EQUATIONS]
        sids.append({})
        convs.append({})
        for norm in norms:
            res = stlsq_batch(g, b, tt, aa, normalize_columns=norm, max_iter=max_iter, lsq=lsq)
            sid = np.empty((n_eq, n_set), dtype=np.int64)
            for e in range(n_eq):
                for k in range(n_set):
                    key = res.support[k, e].tobytes()
                    if key not in eq_ids[e]:
                        eq_ids[e][key] = len(sup_f[e])
                        sup_f[e].append(res.support[k, e].copy())
                        coef_f[e].append(res.coefficients[k, e].copy())
                    sid[e, k] = eq_ids[e][key]
            sids[f][norm] = sid
            convs[f][norm] = res.converged.T.copy()
        eq_store.append((sup_f, coef_f))
    extra = _per_equation_alpha_points(sids, convs, refit, thr, al, norms, max_iter) if per_equation_alpha else None
    if extra is not None and len(extra):
        pts = pd.concat([pts, extra], ignore_index=True)
    model_index = np.empty((len(folds), len(pts)), dtype=np.int64)
    converged = np.empty((len(folds), len(pts)), dtype=bool)
    norm_col = pts["normalize"].to_numpy()
    k_cl, k_cm = pts["_k_CL"].to_numpy(dtype=np.int64), pts["_k_CM"].to_numpy(dtype=np.int64)
    all_models: list[tuple[GridModel, ...]] = []
    for f in range(len(folds)):
        sup_f, coef_f = eq_store[f]
        pair_ids: dict[tuple[int, int], int] = {}
        models: list[GridModel] = []
        for norm in norms:
            sel = np.flatnonzero(norm_col == norm)
            sid, conv = sids[f][norm], convs[f][norm]
            s_cl, s_cm = sid[0, k_cl[sel]], sid[1, k_cm[sel]]
            converged[f, sel] = conv[0, k_cl[sel]] & conv[1, k_cm[sel]]
            for k, pair in zip(sel, zip(s_cl.tolist(), s_cm.tolist(), strict=True), strict=True):
                if pair not in pair_ids:
                    pair_ids[pair] = len(models)
                    models.append(GridModel(
                        support=np.stack([sup_f[0][pair[0]], sup_f[1][pair[1]]]),
                        coefficients=np.stack([coef_f[0][pair[0]], coef_f[1][pair[1]]]),
                    ))
                model_index[f, k] = pair_ids[pair]
        all_models.append(tuple(models))
    return GridResult(terms=terms, points=pts[list(POINT_KEYS)].copy(),
                      model_index=model_index, models=tuple(all_models), converged=converged)


def _per_equation_alpha_points(sids: list[dict[bool, NDArray]], convs: list[dict[bool, NDArray]],
                               refit: LsqData | tuple[ArrayLike, ArrayLike] | None, thr: NDArray, al: NDArray,
                               norms: list[bool], max_iter: int) -> pd.DataFrame:
    """The grid points with ``alpha_CL != alpha_CM``: per normalize, every pair of the two equations' setting
    classes (a setting's class: its support in every fold, its convergence, and its support in the refit on all
    cases) whose representatives (:func:`setting_classes`) have different alphas; a pair with equal alphas is a
    point of the shared-alpha grid already."""
    n_al, n_set = al.size, thr.size * al.size
    rows = []
    for norm in norms:
        if refit is None:
            rkey = np.zeros((len(EQUATIONS), n_set, 0), dtype=bool)
        else:
            lsq = refit if isinstance(refit, LsqData) else None
            g, b = refit.gram if isinstance(refit, LsqData) else refit
            rkey = stlsq_batch(g, b, np.repeat(thr, n_al), np.tile(al, thr.size), normalize_columns=norm,
                               max_iter=max_iter, lsq=lsq).support.transpose(1, 0, 2)
        reps = []
        for e in range(len(EQUATIONS)):
            sig = [(tuple(int(s[norm][e, k]) for s in sids), tuple(bool(c[norm][e, k]) for c in convs),
                    rkey[e, k].tobytes()) for k in range(n_set)]
            reps.append(setting_classes(sig, thr, al))
        for k1 in reps[0]:
            for k2 in reps[1]:
                if al[k1 % n_al] != al[k2 % n_al]:
                    rows.append((norm, float(al[k1 % n_al]), float(al[k2 % n_al]), float(thr[k1 // n_al]),
                                 float(thr[k2 // n_al]), k1, k2))
    return pd.DataFrame(rows, columns=[*POINT_KEYS, "_k_CL", "_k_CM"])


def equation_alphas(hyperparameters: Mapping[str, object]) -> tuple[float, float]:
    """(alpha_CL, alpha_CM) of a grid point's or a model file's hyperparameters; a file written before the
    per-equation alpha has one shared ``alpha``."""
    h = hyperparameters
    if "alpha_CL" in h:
        return float(h["alpha_CL"]), float(h["alpha_CM"])  # type: ignore[arg-type]
    return float(h["alpha"]), float(h["alpha"])  # type: ignore[arg-type]


__all__ = ["EQUATIONS", "POINT_KEYS", "GridModel", "GridResult", "case_lsq", "equation_alphas", "fold_lsq",
           "grid_points", "setting_classes", "stlsq_grid"]
