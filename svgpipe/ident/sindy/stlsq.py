"""Sequentially thresholded least squares (STLSQ) from Gram matrices, batched over a hyperparameter grid.

The algorithm is exactly pysindy 2.1.0's ``STLSQ(threshold, alpha, max_iter, normalize_columns,
unbias=True)`` (``pysindy/optimizers/stlsq.py`` and ``base.py``), rewritten on the Gram matrix
``G = Theta^T Theta`` and ``b = Theta^T Y`` so that one Gram per fold serves a whole grid:

1. ``normalize_columns``: the columns are divided by their 2-norms ``n_j = sqrt(G_jj)``; thresholds
   then apply to the coefficients of the normalized columns, and coefficients are divided by ``n_j``
   at the end (pysindy's ``_normalize_features``).
2. Iterate up to ``max_iter`` times, each target (equation) on its own: ridge regression
   ``(Theta_S^T Theta_S + alpha I) c = Theta_S^T y`` on the current support ``S`` (sklearn's
   ``ridge_regression`` uses this very normal-equation form, Cholesky), then the new support is
   ``|c| >= threshold``; stop when the non-zero pattern no longer changes. An equation whose support
   empties stays at zero.
3. The support is ``|c| > 1e-14``; the unbiased refit is plain least squares on that support.

pysindy's loop runs both equations together and stops when *all* supports are fixed; because an
equation whose support is unchanged is at a fixed point (the same ridge problem again), each equation's
result depends only on its own threshold, and a per-equation threshold is exactly a separate pysindy fit
per equation. This is what :func:`stlsq_batch` exploits: every (grid point, equation) is an independent
item.

Numerics (own code: no library batches STLSQ over a grid; >1000x faster than one pysindy fit per grid
point on the demo-size grid, see ``bench/bench_stlsq.py``): all items of one iteration are solved in
one batched ``numpy.linalg.solve`` of equilibrated systems
``D^-1 (G_SS + alpha I) D^-1 (D c) = D^-1 b_S`` with ``D = diag(sqrt(G_jj))`` (algebraically identical,
conditioned like the column-scaled library, not like the raw one). A column outside the support is
replaced by an identity row/column with zero right-hand side, which leaves the LU elimination of the
sub-system unchanged, so all supports of one size-``p`` problem share one call.
The ridge iterations use the Gram like sklearn's Cholesky ridge solver; only the support decisions
depend on them. The unbiased refit, which gives the final coefficients, is done from the QR factor of
the data (:class:`LsqData`) when one is given: accuracy ~``eps * cond(Theta_S D^-1)``, as pysindy's own
``LinearRegression`` on normalized columns; from the Gram alone it is ~``eps * cond^2`` (measured 1.5e-7
relative on the demo's Eq. 13 library, whose equilibrated condition number is ~2e4). With raw
(unnormalized) columns pysindy refits by ``lstsq`` on the unscaled columns, accurate only to
~``eps * cond(Theta_S)``; where that is large (scales over many decades and near-collinear terms) our
refit is the more accurate one and coefficient parity with pysindy is limited by pysindy.

Units: coefficients are in the units of ``Y`` per unit of the corresponding column of ``Theta``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

#: pysindy's support cut after the iterations (``np.abs(coef_) > 1e-14`` in ``BaseOptimizer.fit``).
SUPPORT_EPS = 1e-14


@dataclass(frozen=True)
class StlsqResult:
    """STLSQ result for one hyperparameter point.

    ``coefficients`` (n_targets, n_terms) in original column units; ``support`` the bool mask of
    non-zero coefficients; ``n_iter`` the STLSQ iterations per target; ``converged`` False where the
    support still changed at ``max_iter`` (pysindy warns ``ConvergenceWarning`` then).
    """

    coefficients: NDArray[np.float64]
    support: NDArray[np.bool_]
    n_iter: NDArray[np.int64]
    converged: NDArray[np.bool_]


@dataclass(frozen=True)
class StlsqBatch:
    """STLSQ results for many points: arrays shaped (n_points, n_targets[, n_terms])."""

    coefficients: NDArray[np.float64]
    support: NDArray[np.bool_]
    n_iter: NDArray[np.int64]
    converged: NDArray[np.bool_]

    def __getitem__(self, k: int) -> StlsqResult:
        return StlsqResult(self.coefficients[k], self.support[k], self.n_iter[k], self.converged[k])


@dataclass(frozen=True)
class LsqData:
    """Sufficient statistics of the least-squares problems ``Theta c ~ Y``: the triangular factor of
    ``[Theta | Y]`` (``qr([Theta | Y]) = Q [[R, z], [0, r]]``), n_terms + n_targets square.

    ``R^T R = Theta^T Theta`` and ``R^T z = Theta^T Y``, so every least-squares fit on a column subset
    ``S`` is ``lstsq(R[:, S], z)``, as accurate as on Theta itself (no squared condition number, unlike
    the Gram). Cases combine by stacking their factors (:meth:`combine`), exactly like stacking the data.
    """

    factor: NDArray[np.float64]
    n_terms: int

    @classmethod
    def from_arrays(cls, theta: ArrayLike, y: ArrayLike) -> LsqData:
        th = np.asarray(theta, dtype=float)
        yy = np.asarray(y, dtype=float)
        if yy.ndim == 1:
            yy = yy[:, None]
        if th.ndim != 2 or yy.shape[0] != th.shape[0]:
            raise ValueError(f"Theta {th.shape} and Y {yy.shape} must have the same number of rows")
        return cls(_triangular(np.column_stack([th, yy])), th.shape[1])

    @classmethod
    def combine(cls, items: list[LsqData]) -> LsqData:
        """The factor of the stacked data of ``items`` (in the given order)."""
        if not items:
            raise ValueError("nothing to combine")
        return cls(_triangular(np.vstack([it.factor for it in items])), items[0].n_terms)

    @property
    def r(self) -> NDArray[np.float64]:
        return self.factor[: self.n_terms, : self.n_terms]

    @property
    def z(self) -> NDArray[np.float64]:
        return self.factor[: self.n_terms, self.n_terms:]

    @property
    def gram(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(Theta^T Theta, Theta^T Y)``."""
        return self.r.T @ self.r, self.r.T @ self.z


def _triangular(a: NDArray) -> NDArray:
    """The R of a QR of ``a``, padded with zero rows to a square (more columns than rows)."""
    r = np.linalg.qr(a, mode="r")
    if r.shape[0] < a.shape[1]:
        r = np.vstack([r, np.zeros((a.shape[1] - r.shape[0], a.shape[1]))])
    return r


def gram(theta: ArrayLike, y: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(Theta^T Theta, Theta^T Y)`` for a library ``theta`` (n_samples, n_terms) and targets ``y``
    (n_samples, n_targets)."""
    th = np.asarray(theta, dtype=float)
    yy = np.asarray(y, dtype=float)
    if yy.ndim == 1:
        yy = yy[:, None]
    return th.T @ th, th.T @ yy


def _masked_solve(a: NDArray, r: NDArray, mask: NDArray) -> NDArray:
    """Solve ``a[k][S,S] x[S] = r[k][S]`` for each k with ``S = mask[k]``, zeros off the support.

    ``a`` (m, p, p), ``r`` (m, p), ``mask`` (m, p) bool. Off-support rows/columns become identity rows
    with zero right-hand side, so every item is one full-size system of a single batched LAPACK call.
    """
    m, p = mask.shape
    both = mask[:, :, None] & mask[:, None, :]
    eye = np.broadcast_to(np.eye(p, dtype=bool), both.shape)
    aa = np.where(both, a, np.where(eye, 1.0, 0.0))
    rr = np.where(mask, r, 0.0)
    try:
        x = np.linalg.solve(aa, rr[:, :, None])[:, :, 0]
    except np.linalg.LinAlgError:
        # an exactly singular system (alpha = 0 and dependent columns): minimum-norm solution per item,
        # like sklearn's fallback to an SVD solver.
        x = np.zeros((m, p))
        for k in range(m):
            s = mask[k]
            if s.any():
                x[k, s] = np.linalg.lstsq(a[k][np.ix_(s, s)], r[k, s], rcond=None)[0]
    return np.where(mask, x, 0.0)


def _equilibrate(g: NDArray, b: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    """Column norms ``n = sqrt(diag G)``, ``G / (n n^T)`` and ``b / n`` (zero-norm columns kept at 1)."""
    norms = np.sqrt(np.diag(g).copy())
    safe = np.where(norms > 0, norms, 1.0)
    return safe, g / np.outer(safe, safe), b / safe[:, None]


def _check(g: ArrayLike, b: ArrayLike) -> tuple[NDArray, NDArray]:
    gg = np.asarray(g, dtype=float)
    bb = np.asarray(b, dtype=float)
    if bb.ndim == 1:
        bb = bb[:, None]
    p = gg.shape[0]
    if gg.shape != (p, p) or bb.shape[0] != p:
        raise ValueError(f"Gram shapes do not match: G {gg.shape}, b {bb.shape}")
    return gg, bb


def refit_support(
    g: ArrayLike, b: ArrayLike, support: ArrayLike, *, lsq: LsqData | None = None
) -> NDArray[np.float64]:
    """Unbiased refit: least squares of each target on its support.

    ``support`` (n_targets, n_terms) bool; returns coefficients (n_targets, n_terms), zero off the
    support. With ``lsq`` (the QR factor of the same data) each fit is ``lstsq`` on the equilibrated
    factor columns: accuracy ~eps cond(Theta_S D^-1), like pysindy's ``LinearRegression`` on Theta.
    Without it, from the Gram ``(G, b)`` in equilibrated coordinates (accuracy ~eps cond^2).
    """
    gg, bb = _check(g, b)
    sup = np.asarray(support, dtype=bool).reshape(bb.shape[1], gg.shape[0])
    norms, gn, bn = _equilibrate(gg, bb)
    if lsq is None:
        w = _masked_solve(np.broadcast_to(gn, (sup.shape[0],) + gn.shape), bn.T, sup)
        return w / norms
    return _refit_qr(lsq, sup, np.arange(sup.shape[0]), norms)


def _refit_qr(lsq: LsqData, sup: NDArray, targets: NDArray, norms: NDArray) -> NDArray:
    """Least squares on the factor: row k fits target ``targets[k]`` on columns ``sup[k]``."""
    r, z = lsq.r, lsq.z
    out = np.zeros(sup.shape)
    for k in range(sup.shape[0]):
        s = sup[k]
        if s.any():
            out[k, s] = np.linalg.lstsq(r[:, s] / norms[s], z[:, targets[k]], rcond=None)[0] / norms[s]
    return out


def least_squares_gram(g: ArrayLike, b: ArrayLike, *, lsq: LsqData | None = None) -> NDArray[np.float64]:
    """Plain least squares on every term (the "overfit" model), coefficients (n_targets, n_terms)."""
    gg, bb = _check(g, b)
    return refit_support(gg, bb, np.ones((bb.shape[1], gg.shape[0]), dtype=bool), lsq=lsq)


def _per_target(values: ArrayLike, name: str, n_points: int, n_targets: int) -> NDArray[np.float64]:
    """(n_points, n_targets) from one value per point (shared by the targets) or one per point and target."""
    v = np.asarray(values, dtype=float)
    if v.ndim <= 1:
        v = np.broadcast_to(np.atleast_1d(v)[:, None], (n_points, n_targets))
    if v.shape != (n_points, n_targets):
        raise ValueError(f"{name} shape {v.shape} does not match (n_points, n_targets) = ({n_points}, {n_targets})")
    if (v < 0).any():
        raise ValueError("thresholds and alphas must be non-negative")
    return v


def stlsq_batch(
    g: ArrayLike,
    b: ArrayLike,
    thresholds: ArrayLike,
    alphas: ArrayLike,
    *,
    normalize_columns: bool = False,
    max_iter: int = 20,
    unbias: bool = True,
    lsq: LsqData | None = None,
) -> StlsqBatch:
    """STLSQ at many (threshold, alpha) points from one Gram matrix: each point equals ``pysindy.STLSQ(threshold,
    alpha, max_iter=max_iter, normalize_columns=normalize_columns, unbias=unbias)`` fitted on Theta, Y (per-target
    thresholds: a separate pysindy fit per target).

    Parameters
    ----------
    g, b : array_like, (p, p) and (p, n_targets)
        Theta^T Theta (the Gram matrix of the p library terms) and Theta^T Y.
    thresholds : array_like, (n_points,) or (n_points, n_targets)
        Shared by all targets, or one per target; >= 0, in the units of the coefficients.
    alphas : array_like, (n_points,) or (n_points, n_targets)
        Ridge parameters, >= 0, shared by all targets or one per target (a separate pysindy fit per target).
        ``normalize_columns``, ``max_iter``, ``unbias``: as in ``pysindy.STLSQ``.
    lsq : LsqData, optional
        The QR factor of the same data, for the unbiased refit at least-squares accuracy (recommended).

    Returns
    -------
    StlsqBatch
        ``coefficients`` (n_points, n_targets, p), ``support``, ``n_iter``, ``converged``; ``batch[k]`` is point k.

    Example
    -------
    >>> import numpy as np
    >>> theta = np.random.default_rng(0).normal(size=(200, 3))
    >>> y = theta @ np.array([[1.5], [0.0], [-2.0]])
    >>> batch = stlsq_batch(theta.T @ theta, theta.T @ y, thresholds=[0.1, 1.8], alphas=[0.0, 0.0])
    >>> batch.support[:, 0].tolist()
    [[True, False, True], [False, False, True]]
    >>> np.round(batch.coefficients[0, 0], 6).tolist()
    [1.5, 0.0, -2.0]
    """
    gg, bb = _check(g, b)
    p, n_targets = bb.shape
    n_points = np.atleast_1d(np.asarray(alphas, dtype=float)).shape[0]
    thr, alpha = _per_target(thresholds, "thresholds", n_points, n_targets), _per_target(alphas, "alphas", n_points,
                                                                                          n_targets)
    if max_iter <= 0:
        raise ValueError("max_iter must be positive")

    norms, gn, bn = _equilibrate(gg, bb)
    # ridge in equilibrated coordinates w = D c: (Gn + alpha * diag(ridge_scale)) w = bn;
    # the thresholded ("working") coefficient is w * work_scale.
    if normalize_columns:
        ridge_scale = np.ones(p)
        work_scale = np.ones(p)
    else:
        ridge_scale = 1.0 / norms**2
        work_scale = 1.0 / norms

    # items: (point, target) flattened point-major
    m = n_points * n_targets
    item_alpha = alpha.reshape(m)
    item_thr = thr.reshape(m)
    item_rhs = np.tile(bn.T, (n_points, 1))  # (m, p)
    mask = np.ones((m, p), dtype=bool)
    prev_nz = np.ones((m, p), dtype=bool)  # non-zero pattern of the initial least-squares guess
    coef = np.zeros((m, p))
    n_iter = np.zeros(m, dtype=np.int64)
    active = np.ones(m, dtype=bool)
    diag_idx = np.arange(p)

    for it in range(max_iter):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        a = np.broadcast_to(gn, (idx.size, p, p)).copy()
        a[:, diag_idx, diag_idx] += item_alpha[idx, None] * ridge_scale[None, :]
        w = _masked_solve(a, item_rhs[idx], mask[idx])
        c = w * work_scale
        big = np.abs(c) >= item_thr[idx, None]
        # pysindy skips an equation whose support is empty (it stays empty and zero)
        empty = ~mask[idx].any(axis=1)
        big[empty] = False
        c = np.where(big, c, 0.0)
        nz = c != 0
        coef[idx] = c
        mask[idx] = big
        n_iter[idx] = it + 1
        done = (nz == prev_nz[idx]).all(axis=1)
        prev_nz[idx] = nz
        active[idx[done]] = False
    converged = ~active

    support = np.abs(coef) > SUPPORT_EPS
    if unbias:
        uniq, inverse = np.unique(np.concatenate([support, np.arange(m)[:, None] % n_targets], axis=1),
                                  axis=0, return_inverse=True)
        sup_u = uniq[:, :p].astype(bool)
        tgt_u = uniq[:, p].astype(int)
        if lsq is None:
            w = _masked_solve(np.broadcast_to(gn, (len(uniq), p, p)), bn.T[tgt_u], sup_u) / norms
        else:
            w = _refit_qr(lsq, sup_u, tgt_u, norms)
        out = w[inverse.reshape(-1)]
    else:
        out = coef if not normalize_columns else coef / norms
    return StlsqBatch(
        coefficients=out.reshape(n_points, n_targets, p),
        support=support.reshape(n_points, n_targets, p),
        n_iter=n_iter.reshape(n_points, n_targets),
        converged=converged.reshape(n_points, n_targets),
    )


def stlsq_gram(
    g: ArrayLike,
    b: ArrayLike,
    threshold: float | ArrayLike,
    alpha: float | ArrayLike,
    *,
    normalize_columns: bool = False,
    max_iter: int = 20,
    unbias: bool = True,
    lsq: LsqData | None = None,
) -> StlsqResult:
    """STLSQ at one point: ``threshold`` and ``alpha`` each a scalar (shared, pysindy's) or one value per target."""
    gg, bb = _check(g, b)
    thr = np.broadcast_to(np.asarray(threshold, dtype=float), (bb.shape[1],))[None, :]
    al = np.broadcast_to(np.asarray(alpha, dtype=float), (bb.shape[1],))[None, :]
    res = stlsq_batch(gg, bb, thr, al, normalize_columns=normalize_columns, max_iter=max_iter,
                      unbias=unbias, lsq=lsq)
    return res[0]
