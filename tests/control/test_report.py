"""The control report: figures and page from closed-loop histories and metrics; the index section only when the
run has a control stage."""

from __future__ import annotations

import numpy as np
import pandas as pd

from svgpipe.report import html as H
from svgpipe.report.control_plots import control_page, control_report, control_section, pick_gusts
from svgpipe.report.files import CONTROL_FILES


def fake() -> tuple[pd.DataFrame, dict]:
    t = np.arange(0, 1.0, 0.01)
    frames, runs = [], []
    for k, sign in ((0.1, 1), (0.4, 1), (1.0, 1), (2.0, 1), (0.4, -1)):
        label = f"k{k:g}{'+' if sign > 0 else '-'}"
        for ctrl, dist, scale in (("open-loop", np.nan, 1.0), ("on-off", 0.0, 0.8), ("optimal", np.nan, 0.4),
                                  ("mpc", 30.0, 0.42), ("mpc", 0.0, 0.7)):
            frames.append(pd.DataFrame({"gust": label, "k": k, "sign": sign, "amplitude": 7.62, "controller": ctrl,
                                        "preview_distance": dist, "t": t, "u_g": sign * np.sin(np.pi * t),
                                        "dCL": sign * scale * np.sin(np.pi * t), "dCM": 0.1 * t, "h": 0.01 * t,
                                        "theta": 0.001 * t, "theta_svg": (1 - scale) * np.ones_like(t)}))
            runs.append({"gust": label, "k": k, "sign": sign, "controller": ctrl,
                         "preview_distance": None if np.isnan(dist) else dist, "peak_dCL": scale,
                         "peak_dCL_reduction": 1 - scale, "peak_dCM": 0.1, "peak_h": 0.01, "rms_h_post": 0.001,
                         "rms_dCL_post": 0.01, "svg_travel_deg": 180.0, "violations": 0, "qp_iterations_mean": 12.5,
                         "qp_failures": 0, "step_time_median_us": 400.0, "step_time_p99_us": 900.0})
    return pd.concat(frames, ignore_index=True), {"plant": "truth", "runs": runs,
                                                  "summary": {"mpc_over_optimum_min": 0.97, "violations": 0}}


def test_page_figures_and_table():
    hist, body = fake()
    files = control_page(hist, body, dpi=50)
    assert set(files) == set(CONTROL_FILES)
    assert all(files[n][:4] == b"\x89PNG" for n in CONTROL_FILES if n.endswith(".png"))
    page = files["control.html"].decode()
    assert page.count("<tr>") == 1 + len(body["runs"]) and "Plant: truth" in page
    assert control_page(hist, body, dpi=50) == files  # deterministic bytes
    assert pick_gusts(body["runs"]) == ["k0.1+", "k1+", "k2+", "k0.4-"]  # low, middle, high k; one down


def test_index_section_and_report_files_only_with_a_control_stage():
    hist, body = fake()
    with_control, without = H.Page("r"), H.Page("r")
    control_section(with_control, {"control": body})
    control_section(without, {})
    assert 'href="control.html"' in with_control.render() and "control.html" not in without.render()
    assert control_report({}) == {} and set(control_report({"control": body, "control_history": hist}, 50)) == set(
        CONTROL_FILES)
