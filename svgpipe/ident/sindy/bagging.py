"""Uncertainty of the selected gust-load model: bagged refits over cases (issue 26, section 4).

E-SINDy (Fasel et al. 2022) with the case as the unit of resampling: each bag draws as many cases as there are,
with replacement (a case bootstrap: the samples of one case are strongly correlated, the cases are what is
independent). Nothing of the grid is rerun: a bag's least-squares data is the stack of the grid's per-case
triangular factors (:func:`svgpipe.ident.sindy.grid.case_lsq`), a case drawn twice entering twice, scaled per sample as
the grid scales a fold (``per_sample``), so a bag costs one QR of (cases x (n_terms + 2)) rows. On each bag:

- STLSQ with the selected hyperparameters (thresholds, alphas, normalization): the **inclusion probability** of a
  term is the fraction of bags that select it (stability selection, Meinshausen & Buehlmann 2010, at the
  selected threshold);
- least squares on the selected support: the **interval** of a coefficient is the selected value +- z sigma_b,
  sigma_b the standard deviation of the bags' refits (the normal bootstrap interval; z from Student's t with the
  small-sample correction of :func:`uncertainty_block`, 2.20 for 95 % and 16 cases). The
  thresholded bags' coefficients are not used for it: a bag that drops a term puts a zero into the spread (on
  the demo the h''/b coefficient of dC_L' would get sigma = 29 % from the 9 % of bags without it).

Drawing across all cases (not within each k) keeps the case-to-case spread that model-form error causes (the
derivative error of a filter grows with k): measured on paper-eq14 with noise 5e-4 and the integral form, the
errors of the coefficients are within 1.3 sigma_b; drawn within each k, up to 2.3 sigma_b. The support refits
are kept as the bags (``uncertainty.bags``): prediction bands simulate each
(:meth:`svgpipe.models.loaded.LoadedGustModel.simulate` with ``bands=True``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.stats import norm
from scipy.stats import t as student_t

from svgpipe.ident.sindy.grid import equation_alphas
from svgpipe.ident.sindy.stlsq import LsqData, stlsq_gram

N_BAGS = 100
"""Bags per model: the standard deviation of a coefficient to ~7 % (1/sqrt(2 (N - 1)))."""


def bagged_coefficients(data: Mapping[str, LsqData], n_rows: Mapping[str, int], case_ids: Sequence[str],
                        hyperparameters: Mapping[str, Any], support: NDArray[np.bool_], *, n_bags: int = N_BAGS,
                        seed: int = 0, per_sample: bool = True) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(thresholded, refits)``, each (n_bags, 2, n_terms): per bag the STLSQ coefficients with the selected
    hyperparameters (zero where a term is not selected) and the least-squares refit on ``support`` (2, n_terms).

    ``data[c]``: case c's least-squares factor, ``n_rows[c]`` its sample count; ``hyperparameters``: the selected
    model's (threshold_CL, threshold_CM, alpha_CL, alpha_CM or one shared alpha, normalize_columns, max_iter)."""
    ids = list(case_ids)
    sup = np.asarray(support, dtype=bool)
    rng = np.random.default_rng([int(seed), 26])
    h = hyperparameters
    stl, ref = [], []
    for _ in range(n_bags):
        draw = [ids[i] for i in np.sort(rng.integers(0, len(ids), len(ids)))]
        lsq = LsqData.combine([data[c] for c in draw])
        if per_sample:
            lsq = LsqData(lsq.factor / np.sqrt(sum(n_rows[c] for c in draw)), lsq.n_terms)
        g, b = lsq.gram
        res = stlsq_gram(g, b, [h["threshold_CL"], h["threshold_CM"]], list(equation_alphas(h)),
                         normalize_columns=bool(h["normalize_columns"]), max_iter=int(h.get("max_iter", 20)), lsq=lsq)
        stl.append(res.coefficients * res.support)
        refit = np.zeros(sup.shape)
        for i, row in enumerate(sup):
            if row.any():
                refit[i, row] = np.linalg.lstsq(lsq.r[:, row], lsq.z[:, i], rcond=None)[0]
        ref.append(refit)
    return np.stack(stl), np.stack(ref)


def uncertainty_block(coefficients: NDArray, thresholded: NDArray, refits: NDArray, *, level: float = 0.95,
                      n_cases: int | None = None, method: str = "") -> dict:
    """The model file's ``uncertainty`` block (see :mod:`svgpipe.models.gust_file`): per state and term the
    inclusion probability (``thresholded``), standard deviation and ``level`` interval (``refits``, module
    docstring), and the refits as the bags.

    With ``n_cases`` (the cases resampled) the interval is the small-sample one: the bootstrap standard
    deviation of a mean of n cases is sqrt((n-1)/n) of the standard error, and the quantile is Student's t with
    n - 1 degrees of freedom (16 cases: 2.13 sqrt(16/15) = 2.20 sigma_b instead of 1.96 sigma_b; measured
    coverage of the 95 % interval on iid-noise data with 16 cases 87 % with 1.96, see tests/ident/test_bagging)."""
    coef = np.asarray(coefficients, dtype=float)
    refits = np.asarray(refits, dtype=float)
    z = float(norm.ppf(0.5 + level / 2.0))
    if n_cases is not None and n_cases > 1:
        z = float(student_t.ppf(0.5 + level / 2.0, n_cases - 1)) * float(np.sqrt(n_cases / (n_cases - 1)))
    std = refits.std(axis=0, ddof=1) if len(refits) > 1 else np.zeros_like(coef)
    return {"method": method or (f"case bootstrap, {len(refits)} bags: STLSQ inclusion, support-refit normal "
                                 "interval"),
            "level": level, "n_bags": int(len(refits)), "z": z,
            "inclusion": (np.asarray(thresholded) != 0).mean(axis=0).tolist(), "std": std.tolist(),
            "lower": (coef - z * std).tolist(), "upper": (coef + z * std).tolist(), "bags": refits.tolist()}
