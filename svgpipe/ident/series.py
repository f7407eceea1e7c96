"""Small helpers on sampled signals shared by the identification modules: time steps and column arrays."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


def uniform_dt(t: ArrayLike, rtol: float = 1e-6) -> float | None:
    """The time step (s) if ``t`` (s) is uniform within ``rtol`` of the step (plus 1e-12 s), else None."""
    d = np.diff(np.asarray(t, dtype=float))
    if len(d) == 0:
        return None
    dt = float(np.mean(d))
    return dt if np.all(np.abs(d - dt) <= rtol * abs(dt) + 1e-12) else None


def as_columns(a: ArrayLike) -> NDArray[np.float64]:
    """``a`` as a float array of columns: a 1-D signal becomes one column (n, 1); 2-D arrays are kept."""
    arr = np.asarray(a, dtype=float)
    return arr[:, None] if arr.ndim == 1 else arr
