"""The control page's turbulence part: dC_L PSDs open and closed loop, the load-exceedance curves and the preview
study (how the benefit of preview falls with the sensor's noise and delay), from control.json's ``turbulence``
(:func:`svgpipe.control.turbulence_study.turbulence_rows`)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from svgpipe.report import html as H
from svgpipe.report.style import new_figure, placeholder

CURVES = (("open-loop", "", "#7f8c8d", "-", "open loop"), ("lqr", "", "#27ae60", "--", "LQR (no preview)"),
          ("mpc", "no-preview", "#8e44ad", ":", "MPC, no preview"),
          ("mpc", "perfect", "#1f6fb4", "-", "MPC, perfect preview"))


def _first_record(rows: list[Mapping[str, Any]]) -> list[Mapping[str, Any]]:
    """The runs of the strongest turbulence's first seed."""
    sigma = max(r["sigma"] for r in rows)
    label = next(r["turbulence"] for r in rows if r["sigma"] == sigma)
    return [r for r in rows if r["turbulence"] == label]


def fig_turbulence(body: Mapping[str, Any] | None):
    """Three panels: the dC_L PSD, the dC_L exceedance curve, the preview study (mean RMS ratio over the seeds)."""
    turb = (body or {}).get("turbulence") or {}
    rows = list(turb.get("runs") or [])
    if not rows:
        return placeholder("no turbulence runs (control.turbulence)")
    fig = new_figure(13.0, 3.8)
    ax_psd, ax_exc, ax_prev = fig.subplots(1, 3)
    record = _first_record(rows)
    for controller, variant, color, ls, label in CURVES:
        r = next((x for x in record if x["controller"] == controller and x["variant"] == variant), None)
        if r is None:
            continue
        ax_psd.loglog(r["psd_omega"][1:], r["psd_dCL"][1:], color=color, ls=ls, lw=1.2, label=label)
        counts = np.asarray(r["exceedance_curve_dCL"], dtype=float)
        pos = counts > 0
        ax_exc.semilogy(np.asarray(r["exceedance_levels_rms"])[pos], counts[pos], color=color, ls=ls, lw=1.2,
                        label=label)
    ax_psd.set_xlabel("omega [rad/s]")
    ax_psd.set_ylabel("PSD of dC_L [1/(rad/s)]")
    ax_psd.set_title(f"{record[0]['turbulence']}", fontsize=8)
    ax_psd.legend(fontsize=6)
    ax_exc.set_xlabel("|dC_L| level / open-loop RMS")
    ax_exc.set_ylabel("crossings per s")
    summary = [s for s in turb.get("summary") or [] if s["intensity"] == record[0]["intensity"]]
    mpc = [s for s in summary if s["controller"] == "mpc"]
    if mpc:
        x = np.arange(len(mpc))
        ax_prev.bar(x, [s["rms_dCL_ratio_mean"] for s in mpc], color="#1f6fb4", alpha=0.8)
        ax_prev.errorbar(x, [s["rms_dCL_ratio_mean"] for s in mpc],
                         yerr=[[s["rms_dCL_ratio_mean"] - s["rms_dCL_ratio_min"] for s in mpc],
                               [s["rms_dCL_ratio_max"] - s["rms_dCL_ratio_mean"] for s in mpc]],
                         fmt="none", color="k", lw=0.8)
        ax_prev.set_xticks(x, [s["variant"] for s in mpc], rotation=60, ha="right", fontsize=6)
        lqr = next((s for s in summary if s["controller"] == "lqr"), None)
        if lqr is not None:
            ax_prev.axhline(lqr["rms_dCL_ratio_mean"], color="#27ae60", ls="--", lw=1, label="LQR")
            ax_prev.legend(fontsize=6)
        lo = min(s["rms_dCL_ratio_min"] for s in mpc)
        ax_prev.set_ylim(max(0.0, lo - 0.1 * (1.05 - lo) - 0.02), 1.05)
        ax_prev.set_ylabel("RMS dC_L / open loop (mean, range over seeds)")
        ax_prev.set_title("MPC preview quality", fontsize=8)
    return fig


def _fmt(v: Any) -> str:
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{float(v):.3g}"


def turbulence_table(body: Mapping[str, Any] | None) -> str:
    """Per intensity, controller and preview variant: the ratios to open loop (mean [min, max] over seeds)."""
    summary = ((body or {}).get("turbulence") or {}).get("summary") or []
    if not summary:
        return H.para("No turbulence runs (set control.turbulence).")
    rows = [[s["intensity"], s["controller"], s["variant"] or "-", str(s["seeds"]),
             *(f"{_fmt(s[k + '_mean'])} [{_fmt(s[k + '_min'])}, {_fmt(s[k + '_max'])}]"
               for k in ("rms_dCL_ratio", "p999_dCL_up_ratio", "p999_dCL_ratio", "peak_dCL_ratio", "rms_dCM_ratio")),
             str(s["violations"]), str(s["qp_failures"])] for s in summary]
    return H.table(["intensity", "controller", "preview", "seeds", "RMS dCL", "99.9 % dCL up", "99.9 % |dCL|",
                    "peak |dCL|", "RMS dCM", "violations", "QP fail"], rows, left=3,
                   caption="ratio to open loop on the same turbulence: mean [best, worst] over the seeds. "
                           "99.9 % dCL up: the 99.9th percentile of the signed dC_L, i.e. of the upward load "
                           "increments, the design load an SVG can cut (deployed it only spoils lift); the two-sided "
                           "99.9 % |dCL| is set by the downward loads, which no SVG action reduces, and ties")
