"""One plot style for every report figure: colours per data source, fonts, PNG encoding.

Figures are made with :class:`matplotlib.figure.Figure` directly (Agg canvas, no pyplot state), so
rendering is thread-safe and never opens a window. PNGs carry no software/version metadata, so the
same data give byte-identical files.
"""

from __future__ import annotations

import io
from collections.abc import Iterator
from contextlib import contextmanager

import matplotlib as mpl
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

#: colour / line style per source of a curve
SOURCES: dict[str, dict[str, object]] = {
    "measured": {"color": "#111111", "lw": 1.6, "ls": "-", "label": "CFD (measured)"},
    "min_aic": {"color": "#1f6fb4", "lw": 1.4, "ls": "--", "label": "ROM, min AIC model"},
    "overfit": {"color": "#e07b00", "lw": 1.3, "ls": ":", "label": "ROM, overfit model"},
    "lti": {"color": "#1f6fb4", "lw": 1.4, "ls": "--", "label": "LTI fit"},
    "rom_lpv": {"color": "#1f6fb4", "lw": 1.4, "ls": "--", "label": "ROM gust model + LPV"},
    "rom_lti": {"color": "#c0392b", "lw": 1.2, "ls": ":", "label": "ROM gust model + LTI (output error)"},
    "rom_lti_era": {"color": "#7f8c8d", "lw": 1.1, "ls": "-.", "label": "ROM gust model + LTI (ERA)"},
}
#: a second shade per gust sign (+u_g dark, -u_g light) for the same source
SIGN_ALPHA = {1: 1.0, -1: 0.55}

RC = {
    "font.size": 9,
    "axes.titlesize": 9,
    "axes.labelsize": 9,
    "legend.fontsize": 8,
    "xtick.labelsize": 8,
    "ytick.labelsize": 8,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "grid.linewidth": 0.6,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "figure.dpi": 100,
    "savefig.dpi": 110,
    "mathtext.fontset": "dejavusans",
    # titles at the top edge (plus axes.titlepad) instead of placed by measuring every axis' tick labels at each
    # draw, which was a third of a history figure's rendering time; no report axis has tick labels on top
    "axes.titley": 1.0,
}

#: axis labels with units
LABELS = {
    "t": "t [s]",
    "dCL": r"$\Delta C_L$ [-]",
    "dCM": r"$\Delta C_M$ [-]",
    "dCL_dot": r"$\Delta \dot{C}_L$ [1/s]",
    "dCM_dot": r"$\Delta \dot{C}_M$ [1/s]",
    "theta_svg": r"$\theta_{SVG}$ [deg]",
}


@contextmanager
def style() -> Iterator[None]:
    """The report's rcParams for the figures made inside the block."""
    with mpl.rc_context(RC):
        yield


def new_figure(width: float, height: float) -> Figure:
    """A figure (inches) on an Agg canvas, constrained layout."""
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def grid_figure(width: float, n_rows: int, row_height: float, *, legend_rows: int = 1) -> Figure:
    """A figure (inches) for a grid of ``n_rows`` rows of history panels, laid out with fixed margins instead
    of constrained layout: the grid figures of the report are many small panels alike, for which constrained
    layout's extra measuring draw cost half of their rendering time. Margins in inches: a legend band on top
    (``legend_rows`` lines), the panel titles, tick labels and axis labels."""
    top = 0.30 + 0.18 * legend_rows
    height = n_rows * row_height + top + 0.45
    fig = Figure(figsize=(width, height), layout=None)
    FigureCanvasAgg(fig)
    fig.subplots_adjust(left=0.75 / width, right=1.0 - 0.15 / width, top=1.0 - top / height,
                        bottom=0.45 / height, hspace=0.62 / (row_height - 0.62), wspace=0.85 / (width / 2 - 0.85))
    return fig


def fixed_figure(width: float, height: float, *, left: float, right: float, top: float, bottom: float,
                 hspace: float = 0.0, wspace: float = 0.0, rows: int = 1, cols: int = 1) -> Figure:
    """A figure (inches) with fixed margins and gaps between ``rows`` x ``cols`` panels (inches), for the figures
    whose constrained layout cost more than half of their rendering time (its measuring draw)."""
    fig = Figure(figsize=(width, height), layout=None)
    FigureCanvasAgg(fig)
    panel_w = (width - left - right - (cols - 1) * wspace) / cols
    panel_h = (height - top - bottom - (rows - 1) * hspace) / rows
    fig.subplots_adjust(left=left / width, right=1.0 - right / width, top=1.0 - top / height, bottom=bottom / height,
                        hspace=hspace / panel_h, wspace=wspace / panel_w)
    return fig


def grid_legend(fig: Figure, handles: list, ncols: int, title: str | None = None) -> None:
    """The legend of a :func:`grid_figure`, centred in its top band."""
    fig.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, 1.0), ncols=ncols, title=title,
               frameon=False)


def png_bytes(fig: Figure, dpi: int | None = None, *, tight: bool = False) -> bytes:
    """The figure as PNG bytes (no metadata: deterministic); ``tight`` crops to the drawn content."""
    buf = io.BytesIO()
    # zlib level 1: a third of the default level's encoding time (~0.3 s of the report), files ~25 % larger
    fig.savefig(buf, format="png", dpi=dpi or RC["savefig.dpi"], metadata={"Software": None},
                bbox_inches="tight" if tight else None, pad_inches=0.1, pil_kwargs={"compress_level": 1})
    return buf.getvalue()


def placeholder(message: str, width: float = 6.0, height: float = 1.2) -> Figure:
    """A small figure saying why there is nothing to plot (e.g. no SVG cases in this run)."""
    fig = new_figure(width, height)
    ax = fig.add_subplot()
    ax.set_axis_off()
    ax.text(0.5, 0.5, message, ha="center", va="center", fontsize=10, color="#555555", wrap=True)
    return fig
