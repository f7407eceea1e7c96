"""A small dataset for the ``steady`` stage's tests: two gust cases (C_L^0 0.5 and 0.4, C_M^0 -0.02 and -0.01, a step
of +-1 at the gust front t0 = 0.5 s) and one ``kind: steady`` case settling at C_L^0 0.476, C_M^0 -0.0171."""

from __future__ import annotations

import numpy as np
import pandas as pd


def data():
    t = np.arange(0, 1.0, 0.1)
    rows = []
    for cid, cl0, cm0 in [("g1", 0.5, -0.02), ("g2", 0.4, -0.01)]:
        gust = np.where(t >= 0.5, 1.0, 0.0)  # constant before the gust front at t0 = 0.5
        rows.append(
            pd.DataFrame(
                {
                    "case_id": cid,
                    "t": t,
                    "CL": cl0 + gust,
                    "CM": cm0 - gust,
                    "h": 0.0,
                    "theta": 0.0,
                    "theta_svg": 0.0,
                    "u_g": gust,
                    "u_g_dot": 0.0,
                }
            )
        )
    rows.append(
        pd.DataFrame(
            {
                "case_id": "st",
                "t": t,
                "CL": np.r_[np.zeros(5), np.full(5, 0.476)],
                "CM": np.r_[np.zeros(5), np.full(5, -0.0171)],
                "h": 0.0,
                "theta": 0.0,
                "theta_svg": 0.0,
                "u_g": 0.0,
                "u_g_dot": 0.0,
            }
        )
    )
    cases = pd.DataFrame(
        {
            "case_id": ["g1", "g2", "st"],
            "kind": ["gust", "gust", "steady"],
            "gust_amplitude": [1.0, -1.0, 0.0],
            "gust_t0": [0.5, 0.5, np.nan],
        }
    )
    return {"timeseries": pd.concat(rows, ignore_index=True), "cases": cases}
