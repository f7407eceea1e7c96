"""The identified models on turbulence they were not fitted on: the min-AIC gust model of the session's run
(identified on the reduced design's two 1-cos gusts, ``cases.csv``) driven by the u_g of the dataset's held-out
von Karman records (``turbulence.csv``, ``svgpipe synth --turbulence``) predicts the loads and motion the truth
wrote. The truth (paper Eq. 14) is in the model's library, so the identification can recover it: the NRMSE of
dC_L must be below 2 % (an identified model with the Kuessner term off by 5 % would miss by ~5 %; a model of
zeros by 100 %), the records load the wing (std dC_L > 0.01)."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from svgpipe.io.fluent.read import read_report_file
from svgpipe.models.simulate import simulate_forcing
from svgpipe.synth.case_files import CL0

pytestmark = pytest.mark.xdist_group("control")


def nrmse(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean((a - b) ** 2) / np.mean(b**2)))


def test_identified_gust_model_predicts_held_out_turbulence(identified) -> None:
    data = identified.folder / "data"
    with open(data / "turbulence.csv", newline="") as f:
        records = [r for r in csv.DictReader(f) if r["case_id"].startswith("turb_")]
    assert len(records) == 2
    with open(data / "cases.csv", newline="") as f:
        assert not any(r["case_id"].startswith("turb_") for r in csv.DictReader(f))
    errors = []
    for r in records:
        loads, motion = (read_report_file(data / name) for name in r["files"].split(";"))
        t, u = motion.column("flow-time"), motion.column("gust-velocity")
        dt = float(t[1] - t[0])
        measured = loads.column("cl") - CL0
        assert np.std(measured) > 0.01
        pred = simulate_forcing(identified.gust, t, u, np.gradient(u, dt), None)
        errors.append((nrmse(pred["dCL"].to_numpy(), measured), nrmse(pred["h"].to_numpy(), motion.column("heave"))))
    worst = np.max(errors, axis=0)
    assert worst[0] < 0.02, errors
    assert worst[1] < 0.05, errors
