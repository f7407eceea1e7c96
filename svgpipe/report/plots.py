"""The report's figures, each from artifact frames of the columns the stages write (see ``build.py``).

Every function returns a :class:`matplotlib.figure.Figure` (call inside :func:`style.style`), or a
placeholder figure saying why there is nothing to plot. Time in s, loads dimensionless, their
derivatives in 1/s, angles in deg, poles and zeros in 1/s.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

import matplotlib as mpl
import numpy as np
import pandas as pd
from matplotlib.colors import LogNorm, Normalize
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from svgpipe.models.names import GUST_MODELS
from svgpipe.report.style import (
    LABELS,
    SIGN_ALPHA,
    SOURCES,
    fixed_figure,
    grid_figure,
    grid_legend,
    new_figure,
    placeholder,
)

LPV_SOURCES: tuple[str, ...] = ("measured", "rom_lpv", "rom_lti", "rom_lti_era")
MODEL_TITLES = {"min_aic": "min-AIC gust model", "overfit": "overfit gust model"}


def _edges_log(values: np.ndarray) -> np.ndarray:
    """Cell edges for sorted positive values on a log axis (geometric midpoints)."""
    v = np.log10(values)
    if len(v) == 1:
        return 10.0 ** np.array([v[0] - 0.5, v[0] + 0.5])
    mid = 0.5 * (v[1:] + v[:-1])
    return 10.0 ** np.concatenate([[v[0] - (mid[0] - v[0])], mid, [v[-1] + (v[-1] - mid[-1])]])


def _heat(ax, frame: pd.DataFrame, x: str, y: str, norm: Normalize, title: str, *, star: bool = True):
    """Heatmap of ``delta_aic`` over x (log) and y (log), min over any other axes; a star on the panel's
    minimum (first of ties) when ``star``; returns the mesh."""
    table = frame.groupby([y, x])["delta_aic"].min().unstack(x)
    xs = table.columns.to_numpy(dtype=float)
    ys = table.index.to_numpy(dtype=float)
    z = table.to_numpy(dtype=float)
    shown = np.ma.masked_invalid(np.where(np.isfinite(z), z + 1.0, np.nan))
    cmap = mpl.colormaps["viridis_r"].with_extremes(bad="#c8c8c8")
    mesh = ax.pcolormesh(_edges_log(xs), _edges_log(ys), shown, norm=norm, cmap=cmap, shading="flat")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.minorticks_off()  # decade ticks suffice on a grid of decades; minor log ticks were 2/3 of the figure's time
    ax.grid(False)
    finite = np.isfinite(z)
    if finite.any() and star:
        iy, ix = np.unravel_index(np.argmin(np.where(finite, z, np.inf)), z.shape)
        ax.plot(xs[ix], ys[iy], marker="*", ms=13, mfc="white", mec="black", mew=0.8, ls="none")
        title = f"{title}, min $\\Delta$AIC = {z[iy, ix]:.3g}"
    ax.set_title(title)
    return mesh


def fig_delta_aic(scores: pd.DataFrame | None) -> Figure:
    """Paper Fig. 5: Delta AIC-hat over the STLSQ threshold (x, log) and the ridge alpha (y, log).

    One column per ``normalize`` value. Row 1: a shared threshold for both equations (rows with finite
    ``threshold``). With per-equation thresholds (``threshold_CL``/``threshold_CM`` differ somewhere) two more
    rows show the profile ``min over the other equation's threshold`` over that equation's own alpha
    (``alpha_CL``/``alpha_CM``; the shared panel: the points with one alpha for both). The selected point
    (``selected``) is drawn as a red square; a panel that does not contain it gets a star on its own minimum.
    """
    if scores is None or scores.empty or "delta_aic" not in scores:
        return placeholder("no grid scores in this run")
    s = scores.copy()
    s["delta_aic"] = s["delta_aic"].astype(float).where(np.isfinite(s["delta_aic"].astype(float)))
    if "normalize" not in s:
        s["normalize"] = False
    per_eq = {"threshold_CL", "threshold_CM"} <= set(s.columns) and bool(
        (s["threshold_CL"] != s["threshold_CM"]).any())
    panels: list[tuple[str, str, str, str]] = []  # (x column, y column, row filter, title)
    if "threshold" in s and s["threshold"].notna().any():
        panels.append(("threshold", "alpha", "shared", r"shared threshold $\theta_{STLSQ}$"))
    if per_eq:  # each equation's own alpha where the grid has one per equation (issue 26), else the shared one
        y_cl, y_cm = ("alpha_CL", "alpha_CM") if {"alpha_CL", "alpha_CM"} <= set(s.columns) else ("alpha", "alpha")
        panels.append(("threshold_CL", y_cl, "all",
                       r"$\theta_{STLSQ}$ of $\Delta\dot{C}_L$ (best $\theta$ of $\Delta\dot{C}_M$)"))
        panels.append(("threshold_CM", y_cm, "all",
                       r"$\theta_{STLSQ}$ of $\Delta\dot{C}_M$ (best $\theta$ of $\Delta\dot{C}_L$)"))
    if not panels:
        return placeholder("grid scores have no threshold column")
    norms = sorted(s["normalize"].unique(), key=lambda v: bool(v))
    finite = s["delta_aic"].dropna()
    vmax = float(finite.max()) + 1.0 if len(finite) else 10.0
    norm = LogNorm(vmin=1.0, vmax=max(vmax, 10.0))
    # fixed margins (inches): two-line panel titles on top, axis labels and the legend below, the colour bar right
    fig = fixed_figure(4.6 * len(norms) + 0.8, 3.4 * len(panels) + 0.3, left=0.75, right=0.25, top=0.5,
                       bottom=0.95, hspace=1.05, wspace=0.85, rows=len(panels), cols=len(norms))
    axes = fig.subplots(len(panels), len(norms), squeeze=False)
    mesh = None
    selected = s[s["selected"].astype(bool)] if "selected" in s else s.iloc[0:0]
    for j, nv in enumerate(norms):
        sub = s[s["normalize"] == nv]
        for i, (xcol, ycol, rows, title) in enumerate(panels):
            ax = axes[i, j]
            frame = sub[sub["threshold"].notna()] if rows == "shared" else sub
            sel = selected[selected["normalize"] == nv]
            if rows == "shared":
                sel = sel[sel["threshold"].notna() & sel[ycol].notna()]
            mesh = _heat(ax, frame, xcol, ycol, norm, f"{title}\nnormalize columns = {bool(nv)}",
                         star=len(sel) == 0)
            if len(sel):
                ax.plot(sel[xcol].astype(float), sel[ycol].astype(float), marker="s", ms=13, mew=2,
                        mfc="none", mec="#d62728", ls="none")
            ax.set_xlabel(r"STLSQ threshold $\theta_{STLSQ}$ [-]")
            ax.set_ylabel(r"ridge parameter $\alpha$ [-]")
    if mesh is not None:
        cb = fig.colorbar(mesh, ax=axes, shrink=0.8)
        cb.set_label(r"$\Delta\widehat{AIC} + 1$ (log scale)")
    handles = [Line2D([], [], marker="s", ms=11, mew=2, mfc="none", mec="#d62728", ls="none",
                      label="selected model (min AIC-hat)"),
               Line2D([], [], marker="*", ms=12, mfc="white", mec="black", mew=0.8, ls="none",
                      label="minimum of a panel without the selected model"),
               Patch(facecolor="#c8c8c8", label="diverged in the coupled ROM")]
    fig.legend(handles=handles, loc="lower center", bbox_to_anchor=(0.5, 0.0), ncols=3, frameon=False)
    return fig


def _gust_cases(cases: pd.DataFrame | None, predictions: pd.DataFrame) -> pd.DataFrame:
    """Gust cases in the predictions with their k, sign and H (from the case table when given)."""
    ids = sorted(predictions["case_id"].astype(str).unique())
    if cases is not None and len(cases):
        c = cases.copy()
        c["case_id"] = c["case_id"].astype(str)
        c = c[c["case_id"].isin(ids)]
        if "kind" in c:
            c = c[c["kind"].astype(str) == "gust"]
        return c.sort_values(["k", "sign", "case_id"], kind="stable")
    return pd.DataFrame({"case_id": ids, "k": np.nan, "sign": 1, "gust_H": np.nan})


def _k_groups(gc: pd.DataFrame) -> list[tuple[float, pd.DataFrame]]:
    if gc["k"].isna().all():
        return [(float("nan"), gc)]
    return [(float(k), g) for k, g in gc.groupby("k", sort=True)]


def fig_gust_histories(predictions: pd.DataFrame | None, cases: pd.DataFrame | None, *,
                       derivatives: bool = False) -> Figure:
    """Paper Fig. 6 (loads) or Fig. 7 (``derivatives=True``: their time derivatives) for every gust case.

    One row per reduced frequency k, columns dC_L and dC_M; in each panel the measured CFD data and both
    ROM models (coupled ROM from zero initial condition), solid/dark for +u_g and light for -u_g.
    """
    if predictions is None or predictions.empty:
        return placeholder("no gust predictions in this run")
    gc = _gust_cases(cases, predictions)
    if gc.empty:
        return placeholder("no gust cases in this run")
    signals = ("dCL_dot", "dCM_dot") if derivatives else ("dCL", "dCM")
    groups = _k_groups(gc)
    fig = grid_figure(10.0, len(groups), 1.9, legend_rows=1)
    axes = fig.subplots(len(groups), 2, squeeze=False, sharex=False)
    by_case = {cid: g for cid, g in predictions.groupby(predictions["case_id"].astype(str))}
    for i, (k, g) in enumerate(groups):
        for j, sig in enumerate(signals):
            ax = axes[i, j]
            for _, case in g.iterrows():
                rows = by_case.get(str(case["case_id"]))
                if rows is None:
                    continue
                sign = int(np.sign(case.get("sign", 1)) or 1)
                for source in ("measured", *GUST_MODELS):
                    r = rows[rows["model"] == source].sort_values("t")
                    if r.empty or sig not in r:
                        continue
                    st = SOURCES[source]
                    alpha = SIGN_ALPHA.get(sign, 1.0)
                    lw = float(st["lw"])
                    if source == "measured" and derivatives:  # differentiated CFD data is noisy: keep it thin
                        lw, alpha = 0.7, 0.6 * alpha
                    ax.plot(r["t"], r[sig], color=st["color"], lw=lw if source == "measured" else lw + 0.3,
                            ls=st["ls"], alpha=alpha, zorder=2 if source == "measured" else 3)
            H = g["gust_H"].iloc[0] if "gust_H" in g else np.nan
            head = f"k = {k:.3g}" if np.isfinite(k) else "gust cases"
            if np.isfinite(H):
                head += f" (H = {H:.3g} m)"
            ax.set_title(f"{head}: {LABELS[sig].split(' [')[0]}", loc="left")
            ax.set_ylabel(LABELS[sig])
            if i == len(groups) - 1:
                ax.set_xlabel(LABELS["t"])
    handles = [Line2D([], [], color=SOURCES[s]["color"], lw=SOURCES[s]["lw"], ls=SOURCES[s]["ls"],
                      label=SOURCES[s]["label"]) for s in ("measured", *GUST_MODELS)]
    handles += [Line2D([], [], color="#111111", alpha=SIGN_ALPHA[s], lw=1.6, label=lab)
                for s, lab in ((1, "+u_g (up gust): dark"), (-1, "-u_g (down gust): light"))]
    grid_legend(fig, handles, ncols=5)
    return fig


def _plain(text: str) -> str:
    """A name from the data shown as typed: ``$`` escaped, so matplotlib never parses it as mathtext."""
    return str(text).replace("$", r"\$")


def fig_lti_fit(lti_predictions: pd.DataFrame | None) -> Figure:
    """Paper Fig. 9: residual loads of every SVG case (CFD total minus the gust model's loads) and their LTI
    fit; one row per (case, gust model), columns dC_L and dC_M."""
    if lti_predictions is None or lti_predictions.empty:
        return placeholder("no SVG cases (LTI diagnosis) in this run")
    p = lti_predictions
    keys = [(cid, gm) for cid in sorted(p["case_id"].astype(str).unique()) for gm in GUST_MODELS
            if ((p["case_id"].astype(str) == cid) & (p["gust_model"] == gm)).any()]
    fig = grid_figure(10.0, len(keys), 1.9, legend_rows=1)
    axes = fig.subplots(len(keys), 2, squeeze=False)
    for i, (cid, gm) in enumerate(keys):
        rows = p[(p["case_id"].astype(str) == cid) & (p["gust_model"] == gm)]
        for j, sig in enumerate(("dCL", "dCM")):
            ax = axes[i, j]
            for source in ("measured", "lti"):
                r = rows[rows["source"] == source].sort_values("t")
                if len(r):
                    st = SOURCES[source]
                    ax.plot(r["t"], r[sig], color=st["color"], lw=st["lw"], ls=st["ls"])
            ax.set_title(f"{_plain(cid)}, {MODEL_TITLES.get(gm, gm)}: residual {LABELS[sig].split(' [')[0]}",
                         loc="left")
            ax.set_ylabel(LABELS[sig])
            if i == len(keys) - 1:
                ax.set_xlabel(LABELS["t"])
    handles = [Line2D([], [], color=SOURCES[s]["color"], lw=SOURCES[s]["lw"], ls=SOURCES[s]["ls"],
                      label="CFD residual" if s == "measured" else SOURCES[s]["label"]) for s in ("measured", "lti")]
    grid_legend(fig, handles, ncols=2)
    return fig


def fig_lpv(lpv_predictions: pd.DataFrame | None, gust_model: str) -> Figure:
    """Paper Fig. 10 (min-AIC) / Fig. 11 (overfit): total loads of every SVG case, CFD vs coupled ROM with the
    gust model + LPV model (and + LTI model for comparison); first column the SVG angle (deg)."""
    if lpv_predictions is None or lpv_predictions.empty:
        return placeholder("no SVG cases (LPV model) in this run")
    p = lpv_predictions[lpv_predictions["gust_model"] == gust_model]
    if p.empty:
        return placeholder(f"no LPV predictions for the {MODEL_TITLES.get(gust_model, gust_model)}")
    ids = sorted(p["case_id"].astype(str).unique())
    fig = grid_figure(11.0, len(ids), 2.0, legend_rows=2)
    axes = fig.subplots(len(ids), 3, squeeze=False, width_ratios=[0.7, 1, 1])
    for i, cid in enumerate(ids):
        rows = p[p["case_id"].astype(str) == cid]
        held = bool(rows["held_out"].any()) if "held_out" in rows else False
        meas = rows[rows["source"] == "measured"].sort_values("t")
        ax = axes[i, 0]
        ref_rows = meas if len(meas) else rows.sort_values("t")
        if "theta_svg" in ref_rows:
            ax.plot(ref_rows["t"], np.rad2deg(ref_rows["theta_svg"].astype(float)), color="#555555", lw=1.4)
        ax.set_ylabel(LABELS["theta_svg"])
        ax.set_title(f"{_plain(cid)}{' (held out)' if held else ''}", loc="left")
        for j, sig in enumerate(("dCL", "dCM")):
            ax = axes[i, j + 1]
            for source in LPV_SOURCES:
                r = rows[rows["source"] == source].sort_values("t")
                if len(r):
                    st = SOURCES[source]
                    ax.plot(r["t"], r[sig], color=st["color"], lw=st["lw"], ls=st["ls"])
            ax.set_ylabel(LABELS[sig])
            ax.set_title(f"total {LABELS[sig].split(' [')[0]}", loc="left")
        if i == len(ids) - 1:
            for ax in axes[i]:
                ax.set_xlabel(LABELS["t"])
    handles = [Line2D([], [], color=SOURCES[s]["color"], lw=SOURCES[s]["lw"], ls=SOURCES[s]["ls"],
                      label=SOURCES[s]["label"]) for s in LPV_SOURCES if (p["source"] == s).any()]
    title = f"{MODEL_TITLES.get(gust_model, gust_model)} + SVG model, coupled ROM from zero initial condition"
    grid_legend(fig, handles, ncols=len(handles), title=title)
    return fig


def fig_pole_zero(frozen: pd.DataFrame | None, gust_models: Sequence[str] = GUST_MODELS) -> Figure:
    """Frozen-p pole/zero map of the LPV model: poles (x) and the zeros of p -> dC_L (o) and p -> dC_M (square),
    coloured by the frozen p (rad, the model file's unit); one panel per gust model. Zeros right of the dashed line
    are non-minimum phase."""
    if frozen is None or frozen.empty:
        return placeholder("no frozen-p poles/zeros (no LPV model) in this run")
    models = [m for m in gust_models if (frozen["gust_model"] == m).any()] or sorted(frozen["gust_model"].unique())
    fig = new_figure(5.0 * len(models) + 1.0, 4.2)
    axes = fig.subplots(1, len(models), squeeze=False)[0]
    p_rad = frozen["p"].astype(float)
    lo, hi = float(p_rad.min()), float(p_rad.max())
    norm = Normalize(vmin=lo, vmax=hi if hi > lo else lo + 1.0)
    markers = {"pole": ("x", 55), "zero_dCL": ("o", 46), "zero_dCM": ("s", 14)}
    cmap = mpl.colormaps["plasma"]
    sc = None
    for ax, gm in zip(axes, models, strict=True):
        f = frozen[frozen["gust_model"] == gm]
        # window: 3x the largest pole magnitude; zeros beyond it (a zero passing through infinity as p
        # changes, where the response turns non-minimum phase) are drawn as triangles on the edge
        mag = np.hypot(f["re"].astype(float), f["im"].astype(float))
        poles = mag[f["kind"] == "pole"]
        R = max(3.0 * float(poles.max()) if len(poles) else float(mag.max()), 1e-9)
        n_out, far, im_max = 0, 0.0, 0.0
        for kind, (marker, size) in markers.items():
            r = f[f["kind"] == kind]
            if r.empty:
                continue
            re_, im_ = r["re"].to_numpy(dtype=float), r["im"].to_numpy(dtype=float)
            colors = r["p"].to_numpy(dtype=float)
            out = (np.abs(re_) > R) | (np.abs(im_) > R)
            inside = ~out
            im_max = max(im_max, float(np.abs(im_[inside]).max()) if inside.any() else 0.0)
            if kind == "zero_dCL":  # open circles: colour the edge
                ax.scatter(re_[inside], im_[inside], facecolors="none", edgecolors=cmap(norm(colors[inside])),
                           marker=marker, s=size, linewidths=1.2)
            else:
                sc = ax.scatter(re_[inside], im_[inside], c=colors[inside], cmap=cmap, norm=norm, marker=marker,
                                s=size, zorder=3 if kind == "pole" else 2, linewidths=1.6 if kind == "pole" else None)
            if out.any():
                n_out += int(out.sum())
                far = max(far, float(np.abs(re_[out]).max()))
                for side, m in ((1, ">"), (-1, "<")):
                    sel = out & (np.sign(re_) == side)
                    if sel.any():
                        ax.scatter(np.clip(re_[sel], -R, R), np.clip(im_[sel], -R, R), c=colors[sel], cmap=cmap,
                                   norm=norm, marker=m, s=36)
        ax.axvspan(0.0, 1.08 * R, color="#fdecea", zorder=0, lw=0)
        ax.axvline(0.0, color="#333333", ls="--", lw=0.8)
        ax.set_xlim(-1.08 * R, 1.08 * R)
        y_lim = max(1.15 * im_max, 0.15 * R)
        ax.set_ylim(-y_lim, y_lim)
        if n_out:
            ax.text(0.01, 0.01, f"{n_out} zeros beyond the window (triangles; |Re| up to {far:.3g} 1/s)",
                    transform=ax.transAxes, fontsize=7, color="#444444")
        ax.set_xlabel(r"Re($s$) [1/s]  (shaded: right half-plane)")
        ax.set_ylabel(r"Im($s$) [1/s]")
        ax.set_title(f"frozen-p LPV, {MODEL_TITLES.get(gm, gm)}", loc="left")
    names = {"pole": "pole", "zero_dCL": r"zero $p \to \Delta C_L$", "zero_dCM": r"zero $p \to \Delta C_M$"}
    handles = [Line2D([], [], color="#333333", marker=m, ls="none", mfc="none" if k == "zero_dCL" else None,
                      label=names[k]) for k, (m, _) in markers.items()]
    axes[0].legend(handles=handles, loc="best")
    if sc is not None:
        cb = fig.colorbar(sc, ax=list(axes))
        cb.set_label("frozen scheduling parameter p = z_K(theta_SVG) [rad], as in the model file")
    return fig


def _display_math(row: str) -> str:
    """Display-style fractions and a thin space between a coefficient and its term, for legibility."""
    row = row.replace(r"\frac", r"\dfrac")
    return re.sub(r"(\d|\}) +(?=\\(?!times)|[A-Za-z])", r"\1\\,", row)


def fig_equations(rows: Sequence[tuple[str, Sequence[str]]]) -> Figure:
    """The equations rendered with mathtext: ``rows`` = [(title, [mathtext row, ...]), ...]."""
    rows = [(title, [_display_math(r) for r in eqs]) for title, eqs in rows]
    n_lines = sum(1 + len(r) for _, r in rows)
    fig = new_figure(12.0, 0.7 * n_lines + 0.2)
    fig.set_layout_engine("none")
    y = 1.0
    step = 1.0 / max(n_lines, 1)
    for title, eqs in rows:
        fig.text(0.01, y - 0.6 * step, title, fontsize=11, fontweight="bold", va="center")
        y -= step
        for eq in eqs:
            fig.text(0.03, y - 0.5 * step, eq, fontsize=13, va="center")
            y -= step
    return fig
