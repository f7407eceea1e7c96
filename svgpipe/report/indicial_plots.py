"""The indicial functions of a gust model against the classical approximations and the exact functions.

:func:`indicial_figure` draws, for Wagner's phi(s) and Kuessner's psi(s) (s = u_inf t / b, reduced time),
the model's functions (e.g. fitted with ``library.indicial: fit``, read from the model file's ``indicial``
block), R.T. Jones' and Sears-Sparks' approximations, and the exact functions (from Theodorsen's and
Sears' functions, :func:`svgpipe.physics.indicial.wagner_exact` / ``kuessner_exact``); a lower row shows
each curve's difference to the exact function. A pure function of its arguments: no artifact reading.
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import cache

import numpy as np
from matplotlib.figure import Figure

from svgpipe.physics.indicial import (
    KUESSNER_SEARS_SPARKS,
    WAGNER_JONES,
    IndicialFunction,
    kuessner_exact,
    wagner_exact,
)
from svgpipe.report.style import fixed_figure

__all__ = ["indicial_figure"]

CLASSICAL = {"wagner": (WAGNER_JONES, "R.T. Jones"), "kuessner": (KUESSNER_SEARS_SPARKS, "Sears-Sparks")}
TITLES = {"wagner": r"Wagner $\phi(s)$", "kuessner": r"Kuessner $\psi(s)$"}


@cache
def _exact(s_max: float, n_points: int) -> dict[str, np.ndarray]:
    """The exact Wagner and Kuessner functions on the figure's grid (quadratures: computed once per process)."""
    s = np.linspace(0.0, s_max, n_points)
    wagner, kuessner = wagner_exact(s), kuessner_exact(s)
    wagner[0], kuessner[0] = 0.5, 0.0  # phi(0+) = 1/2, psi(0) = 0
    return {"wagner": wagner, "kuessner": kuessner}


def indicial_figure(
    functions: Mapping[str, IndicialFunction],
    *,
    extra: Mapping[str, Mapping[str, IndicialFunction]] | None = None,
    s_max: float = 20.0,
    n_points: int = 161,
    label: str = "model",
) -> Figure:
    """Figure of the ``functions`` (keys ``"wagner"``, ``"kuessner"``; one column each) against the classical
    approximations and the exact functions over 0 <= s <= ``s_max``, with the differences to the exact
    function below. ``extra``: more curves per function (``{"kuessner": {"truth": fn}}``, e.g. a synthetic
    dataset's truth). ``label`` names the model's curves in the legend."""
    kinds = [k for k in ("wagner", "kuessner") if k in functions]
    if not kinds:
        raise ValueError("no indicial function to plot (give 'wagner' and/or 'kuessner')")
    s = np.linspace(0.0, s_max, n_points)
    exact_of = _exact(float(s_max), int(n_points))
    # fixed margins (inches) rather than constrained layout: a third of the figure's rendering time
    fig = fixed_figure(4.2 * len(kinds), 4.6, left=0.78, right=0.12, top=0.28, bottom=0.5, hspace=0.12,
                       wspace=0.8, rows=2, cols=len(kinds))
    axes = fig.subplots(2, len(kinds), squeeze=False, sharex=True, height_ratios=[2.2, 1.0])
    for j, kind in enumerate(kinds):
        exact = exact_of[kind].copy()
        classical, cname = CLASSICAL[kind]
        curves = [("exact", exact, {"color": "#111111", "lw": 1.6, "ls": "-"}),
                  (cname, classical(s), {"color": "#7f8c8d", "lw": 1.2, "ls": "--"})]
        for name, fn in (extra or {}).get(kind, {}).items():
            curves.append((name, fn(s), {"color": "#e07b00", "lw": 1.2, "ls": ":"}))
        curves.append((label, functions[kind](s), {"color": "#1f6fb4", "lw": 1.4, "ls": "-."}))
        top, bottom = axes[0, j], axes[1, j]
        for name, y, style in curves:
            top.plot(s, y, label=name, **style)
            if name != "exact":
                bottom.plot(s, y - exact, label=name, **style)
        fn = functions[kind]
        lines = [f"{label} = 1"] + [f"  - {a:.3g} exp(-{r:.3g} s)" for a, r in
                                     zip(fn.amplitudes, fn.rates, strict=True)]
        top.set_title(TITLES[kind])
        top.text(0.22, 0.62, "\n".join(lines), transform=top.transAxes, ha="left", va="top", fontsize=7,
                 color="#1f6fb4", family="monospace")
        top.set_ylabel(TITLES[kind].split(" ")[1])
        top.set_ylim(0.0, 1.05)
        top.legend(loc="lower right")
        bottom.axhline(0.0, color="#111111", lw=0.8)
        bottom.set_ylabel("minus exact")
        bottom.set_xlabel("s = u_inf t / b [-]")
    return fig
