"""The report of the ``control`` stage: closed-loop histories, the value of preview, the metrics table.

:func:`control_page` makes ``control.html`` and its figures (:data:`~svgpipe.report.files.CONTROL_FILES`)
from the control stage's results; the stage writes them, ``svgpipe report`` redoes them from the artifacts
(:func:`control_report`), and :func:`control_section` adds the index page's short section linking to them when the
run has a control stage (the report stage's ``control`` input is optional). Loads are increments, h in m (up),
angles in deg on the figures.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd

from svgpipe.report import html as H
from svgpipe.report.files import CONTROL_FILES
from svgpipe.report.style import LABELS, new_figure, placeholder, png_bytes, style
from svgpipe.report.turbulence_plots import fig_turbulence, turbulence_table

STYLE = {"open-loop": {"color": "#7f8c8d", "ls": "-", "lw": 1.2, "label": "open loop (SVG flush)"},
         "on-off": {"color": "#c0392b", "ls": ":", "lw": 1.3, "label": "on-off (ref. [7])"},
         "optimal": {"color": "#111111", "ls": "--", "lw": 1.2, "label": "offline optimum"},
         "mpc": {"color": "#1f6fb4", "ls": "-", "lw": 1.5, "label": "MPC"}}
ROWS = (("dCL", LABELS["dCL"], 1.0), ("dCM", LABELS["dCM"], 1.0), ("h", "h [m]", 1.0),
        ("theta", r"$\theta$ [deg]", 180 / math.pi), ("theta_svg", LABELS["theta_svg"], 180 / math.pi))
COLUMNS = ("gust", "controller", "preview [m]", "peak |dCL|", "reduction", "peak |dCM|", "peak h [m]",
           "rms h post [m]", "rms dCL post", "SVG travel [deg]", "violations", "QP it. (mean)", "QP fail",
           "step median [us]", "step p99 [us]")


def _mpc_distance(runs: list[Mapping[str, Any]]) -> float | None:
    d = [r["preview_distance"] for r in runs if r["controller"] == "mpc"]
    return max(set(d), key=d.count) if d else None


def pick_gusts(runs: list[Mapping[str, Any]], n_up: int = 3) -> list[str]:
    """A few gusts for the figure: up to ``n_up`` upward gusts spread over k (low, middle, high) and the
    downward gust of the middle k."""
    gusts = {r["gust"]: (r["k"], r["sign"]) for r in runs}
    up = sorted((k, g) for g, (k, s) in gusts.items() if s > 0)
    down = sorted((k, g) for g, (k, s) in gusts.items() if s < 0)
    picks = [up[i][1] for i in sorted({round(j * (len(up) - 1) / max(n_up - 1, 1)) for j in range(n_up)})] if up else []
    if down:
        picks.append(down[len(down) // 2][1])
    return picks


def fig_histories(history: pd.DataFrame, runs: list[Mapping[str, Any]]):
    """Rows: dC_L, dC_M, h, theta, theta_SVG against t; columns: the gusts of :func:`pick_gusts`."""
    gusts = pick_gusts(runs)
    if history is None or not len(history) or not gusts:
        return placeholder("no closed-loop runs")
    dist = _mpc_distance(runs)
    fig = new_figure(3.2 * len(gusts), 8.0)
    axes = fig.subplots(len(ROWS), len(gusts), sharex="col", squeeze=False)
    for j, g in enumerate(gusts):
        h = history[history["gust"] == g]
        for name, st in STYLE.items():
            sel = h[h["controller"] == name]
            if name == "mpc":
                if dist is None:
                    continue
                sel = sel[np.isclose(sel["preview_distance"], dist)]
            if not len(sel):
                continue
            label = st["label"] + (f" ({dist:g} m preview)" if name == "mpc" else "")
            for i, (sig, _, scale) in enumerate(ROWS):
                axes[i, j].plot(sel["t"], sel[sig] * scale, color=st["color"], ls=st["ls"], lw=st["lw"],
                                label=label if (i, j) == (0, 0) else None)
        axes[0, j].set_title(f"gust {g}")
        axes[-1, j].set_xlabel(LABELS["t"])
    for i, (_, label, _) in enumerate(ROWS):
        axes[i, 0].set_ylabel(label)
    fig.legend(loc="outside lower center", ncols=4)
    return fig


def fig_preview(runs: list[Mapping[str, Any]]):
    """Peak dC_L reduction against k for the upward gusts: MPC at each preview distance, on-off, optimum."""
    up = [r for r in runs if r["sign"] > 0 and r.get("peak_dCL_reduction") is not None]
    if not up:
        return placeholder("no upward gusts")
    fig = new_figure(6.4, 3.4)
    ax = fig.add_subplot()
    frame = pd.DataFrame(up)
    for name in ("optimal", "on-off"):
        sel = frame[frame["controller"] == name].sort_values("k")
        if len(sel):
            st = STYLE[name]
            ax.plot(sel["k"], 100 * sel["peak_dCL_reduction"], marker="s", ms=3, color=st["color"], ls=st["ls"],
                    label=st["label"])
    mpc = frame[frame["controller"] == "mpc"]
    for i, (dist, sel) in enumerate(sorted(mpc.groupby("preview_distance"), key=lambda kv: kv[0])):
        sel = sel.sort_values("k")
        ax.plot(sel["k"], 100 * sel["peak_dCL_reduction"], marker="o", ms=3, color=STYLE["mpc"]["color"],
                alpha=0.35 + 0.65 * (i + 1) / max(len(mpc["preview_distance"].unique()), 1),
                label=f"MPC, {dist:g} m preview")
    ax.set_xscale("log")
    ax.set_xlabel("gust reduced frequency k = pi b / H [-]")
    ax.set_ylabel("peak |dC_L| reduction vs open loop [%]")
    if ax.get_legend_handles_labels()[0]:  # no labelled line when the table has no row to draw
        ax.legend(fontsize=7)
    return fig


def _fmt(v: Any, digits: int = 3) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return str(v)
    return f"{float(v):.{digits}g}"


def metrics_table(runs: list[Mapping[str, Any]]) -> str:
    rows = []
    for r in runs:
        red = r.get("peak_dCL_reduction")
        rows.append([r["gust"], r["controller"], _fmt(r["preview_distance"]), _fmt(r["peak_dCL"], 4),
                     "-" if red is None else f"{100 * red:.1f} %", _fmt(r["peak_dCM"], 4), _fmt(r["peak_h"], 4),
                     _fmt(r["rms_h_post"]), _fmt(r["rms_dCL_post"]), _fmt(r["svg_travel_deg"]),
                     _fmt(r["violations"]), _fmt(r["qp_iterations_mean"]), _fmt(r["qp_failures"]),
                     _fmt(r["step_time_median_us"]), _fmt(r["step_time_p99_us"])])
    return H.table(list(COLUMNS), rows, left=2, caption="per gust and controller; post = the second after the gust "
                   "has passed the leading edge; reduction = 1 - peak / open-loop peak")


def control_page(history: pd.DataFrame, body: Mapping[str, Any], dpi: int = 110) -> dict[str, bytes]:
    """``control.html`` and its figures from the closed-loop histories and the ``control.json`` body."""
    runs = list(body.get("runs") or [])
    summary = body.get("summary") or {}
    with style():
        files = {"fig_control_histories.png": png_bytes(fig_histories(history, runs), dpi),
                 "fig_control_preview.png": png_bytes(fig_preview(runs), dpi),
                 "fig_control_turbulence.png": png_bytes(fig_turbulence(body), dpi)}
    page = H.Page("Gust-load alleviation with the SVG: closed loop",
                  f"Plant: {body.get('plant', '?')}. MPC designed on the run's min-AIC gust model and LPV SVG model; "
                  "the offline optimum knows the plant and the whole gust. Loads are increments, h positive up.")
    parts = page.section("histories", "Closed-loop loads, motion and SVG angle")
    parts.append(H.figure("fig_control_histories.png", "MPC vs on-off vs open loop vs the offline optimum."))
    parts = page.section("preview", "The value of preview")
    parts.append(H.figure("fig_control_preview.png", "Peak |dC_L| reduction against open loop, upward gusts."))
    st = summary.get("mpc_step_time") or {}
    parts.append(H.para(f"MPC / optimum peak reduction, worst gust: {_fmt(summary.get('mpc_over_optimum_min'))}; "
                        f"constraint violations: {summary.get('violations', '-')}; QP failures: "
                        f"{summary.get('qp_failures', '-')}; MPC step time median {_fmt(st.get('median_us'))} us, "
                        f"p99 {_fmt(st.get('p99_us'))} us (this run's machine)."))
    parts = page.section("turbulence", "Continuous turbulence")
    parts.append(H.figure("fig_control_turbulence.png", "dC_L PSD and load-exceedance curves open and closed loop "
                          "(the strongest turbulence, first seed); the MPC's RMS dC_L against open loop for each "
                          "preview sensor (noise [m/s], delay [s], bandwidth [Hz])."))
    parts.append(turbulence_table(body))
    page.section("metrics", "Metrics").append(metrics_table(runs))
    files["control.html"] = page.render().encode("utf-8")
    return {name: files[name] for name in CONTROL_FILES}


def control_report(data: Mapping[str, Any], dpi: int = 110) -> dict[str, bytes]:
    """The control page's files from the report's inputs ``control`` (control.json) and ``control_history``
    (closed_loop.parquet); none without a control stage."""
    if data.get("control") is None or data.get("control_history") is None:
        return {}
    return control_page(data["control_history"], data["control"], dpi)


def control_section(page: H.Page, data: Mapping[str, Any]) -> None:
    """The index page's section on the control stage, when the run has one (else nothing)."""
    body = data.get("control")
    if body is None:
        return
    summary = body.get("summary") or {}
    parts = page.section("control", "Gust-load alleviation (MPC)")
    parts.append(H.figure("fig_control_preview.png", "Peak |dC_L| reduction against open loop (upward gusts) for "
                          "the MPC at each preview distance, the on-off baseline and the offline optimum."))
    parts.append(H.para(f"Plant: {body.get('plant', '?')}; MPC / optimum peak reduction, worst gust: "
                        f"{_fmt(summary.get('mpc_over_optimum_min'))}; limit violations "
                        f"{summary.get('violations', '-')}; QP failures {summary.get('qp_failures', '-')}."))
    parts.append("<p>" + H.link("control.html", "Closed-loop histories and the metrics of every run") + "</p>")
