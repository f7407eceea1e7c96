"""``svgpipe synth --turbulence``: records of von Karman / Dryden turbulence flown by the truth, deterministic per
seed, their u_g with the closed-form spectrum, held out of cases.csv, and read back by ``svgpipe run``."""

from __future__ import annotations

import csv
import json
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy.signal import welch
from typer.testing import CliRunner

from svgpipe.cli import app
from svgpipe.config import load_config
from svgpipe.errors import InputError
from svgpipe.io.fluent.read import read_report_file
from svgpipe.models.simulate import simulate_forcing
from svgpipe.physics.turbulence import Turbulence, turbulence_parameters
from svgpipe.pipeline.progress import Reporter
from svgpipe.pipeline.runner import Runner
from svgpipe.synth.case_files import CL0
from svgpipe.synth.generate import TurbulenceRecords, synthesize
from svgpipe.synth.truth import resolve_truth

pytestmark = pytest.mark.xdist_group("synth-turbulence")

DT = 2e-3
RECORDS = TurbulenceRecords("von-karman", "severe", altitude=150.0, duration=40.0, records=3)


def _rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _gust(folder: Path, case_id: str) -> tuple[np.ndarray, np.ndarray]:
    tab = read_report_file(folder / f"{case_id}_motion.out")
    return tab.column("flow-time"), tab.column("gust-velocity")


@pytest.fixture(scope="module")
def vk(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("turb") / "ds"
    synthesize("paper-eq14", out, design="reduced", dt=DT, turbulence=RECORDS)
    return out


def test_records_are_held_out_of_cases_csv_and_listed_in_their_own_table(vk: Path) -> None:
    assert all(not r["case_id"].startswith("turb_") for r in _rows(vk / "cases.csv"))
    rows = _rows(vk / "turbulence.csv")
    assert [r["kind"] for r in rows] == ["steady", "gust", "gust", "gust"]
    sigma, length = turbulence_parameters("severe", 150.0)
    for j, r in enumerate(rows[1:]):
        assert r["case_id"] == f"turb_vonkarman_{j}" and r["gust_amplitude"] == "0"
        assert r["schedule"] == "turbulence:von-karman" and r["turbulence_seed"] == f"0;{j}"
        assert float(r["turbulence_sigma"]) == sigma and float(r["turbulence_scale_length"]) == length
    truth = json.loads((vk / "truth.json").read_text())["turbulence"]
    assert truth["ingest"]["columns"]["u_g"] == "gust-velocity" and truth["ingest"]["cases"] == "turbulence.csv"
    assert [r["case_id"] for r in truth["records"]] == [r["case_id"] for r in rows[1:]]


def test_same_seed_same_files_other_seed_other_gust(vk: Path, tmp_path: Path) -> None:
    small = TurbulenceRecords("von-karman", "severe", duration=4.0, records=2)
    a, b, c = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    for out, seed in ((a, 3), (b, 3), (c, 4)):
        synthesize("paper-eq14", out, design="reduced", dt=DT, seed=seed, turbulence=small)
    for name in ("turbulence.csv", "turb_vonkarman_0_motion.out", "turb_vonkarman_1_loads.out"):
        assert (a / name).read_bytes() == (b / name).read_bytes()
    u_a0, u_a1, u_c0 = (_gust(f, cid)[1] for f, cid in ((a, "turb_vonkarman_0"), (a, "turb_vonkarman_1"),
                                                          (c, "turb_vonkarman_0")))
    assert not np.allclose(u_a0, u_a1) and not np.allclose(u_a0, u_c0)
    # the records do not touch the 1-cos dataset (noise-free: the same for any seed and records)
    for name in ("cases.csv", "gust_k0p4_pos_loads.out", "svg_step90_motion.out"):
        assert (a / name).read_bytes() == (vk / name).read_bytes()


def test_the_records_u_g_has_the_closed_form_spectrum(vk: Path) -> None:
    """Welch PSD of the 3 records (after the 1 s fade-in), 4.1 s Hann segments (~54 in all), pooled over bands:
    3-24 rad/s (14 bins) and octaves 24-384 rad/s (16-125 bins). The estimate's relative scatter in a band of m bins
    is ~ 1/sqrt(54 m / 2), at most 5.5 %: a 15 % tolerance is > 2.7 of it, and a wrong exponent (-5/3 -> -2) or
    intensity (moderate for severe: -56 %) is far outside it."""
    sigma, length = turbulence_parameters("severe", 150.0)
    turb = Turbulence("von-karman", sigma, length, 70.0)
    psds = []
    for j in range(3):
        t, u = _gust(vk, f"turb_vonkarman_{j}")
        assert np.allclose(np.diff(t), DT) and t[-1] == pytest.approx(40.0)
        f, p = welch(u[t >= 1.0], fs=1 / DT, nperseg=2048)
        psds.append(p / (2 * np.pi))  # one-sided per Hz -> per rad/s
    omega, psd = 2 * np.pi * f, np.mean(psds, axis=0)
    for lo, hi in ((3, 24), (24, 48), (48, 96), (96, 192), (192, 384)):
        band = (omega >= lo) & (omega < hi)
        ratio = psd[band].mean() / turb.psd(omega[band]).mean()
        assert ratio == pytest.approx(1.0, abs=0.15), (lo, hi, ratio)


def test_dryden_records_have_the_dryden_spectrum(tmp_path: Path) -> None:
    """As above, one Dryden record of 40 s (~18 segments), sigma_w 2 m/s, L = 533 m: bands of >= 16 bins, scatter
    <= 1/sqrt(18 * 8) = 8 %, tolerance 20 % (a von Karman record of the same sigma and L has 3-6x the PSD there)."""
    synthesize("paper-eq14", tmp_path / "d", design="reduced", dt=DT, turbulence=TurbulenceRecords(
        "dryden", 2.0, scale_length=533.0, duration=40.0, records=1))
    t, u = _gust(tmp_path / "d", "turb_dryden_0")
    f, p = welch(u[t >= 1.0], fs=1 / DT, nperseg=2048)
    omega, psd = 2 * np.pi * f, p / (2 * np.pi)
    turb = Turbulence("dryden", 2.0, 533.0, 70.0)
    for lo, hi in ((24, 48), (48, 96), (96, 192), (192, 384)):
        band = (omega >= lo) & (omega < hi)
        assert psd[band].mean() / turb.psd(omega[band]).mean() == pytest.approx(1.0, abs=0.2), (lo, hi)


def test_svgpipe_run_reads_the_records_and_the_truth_reproduces_their_loads(vk: Path, tmp_path: Path) -> None:
    (tmp_path / "cfg.yaml").write_text(textwrap.dedent(f"""\
        pipeline: gust
        data: {vk}
        output: {tmp_path / "run"}
        ingest:
          cases: turbulence.csv
          columns: {{CL: cl, CM: cm, h: heave, theta: pitch, theta_svg: svg-angle, u_g: gust-velocity}}
          units: {{h: m, theta: rad, theta_svg: deg}}
        steady: {{source: steady-case}}
        """))
    Runner(load_config(tmp_path / "cfg.yaml"), Reporter(quiet=True)).run(until="steady")
    ts = pd.read_parquet(tmp_path / "run" / "artifacts" / "ingest" / "timeseries.parquet")
    cases = pd.read_parquet(tmp_path / "run" / "artifacts" / "ingest" / "cases.parquet").set_index("case_id")
    assert (cases.loc[[f"turb_vonkarman_{j}" for j in range(3)], "u_g_source"] == "column").all()
    truth = resolve_truth(vk / "truth.json").gust_model
    for j in range(3):
        cid = f"turb_vonkarman_{j}"
        c = ts[ts["case_id"] == cid]
        t, u = _gust(vk, cid)
        assert np.array_equal(c["u_g"].to_numpy(), u)
        sim = simulate_forcing(truth, t, u, np.gradient(u, DT), None)
        np.testing.assert_allclose(c["CL"].to_numpy() - CL0, sim["dCL"], atol=1e-12)
        np.testing.assert_allclose(c["h"].to_numpy(), sim["h"], atol=1e-12)
        assert np.std(sim["dCL"]) > 0.01  # the records load the wing: not a test of zeros


def test_cli_option_and_bad_values(tmp_path: Path) -> None:
    res = CliRunner().invoke(app, ["synth", "paper-eq14", str(tmp_path / "ok"), "--design", "reduced",
                                   "--turbulence", "dryden", "--turbulence-intensity", "1.5",
                                   "--turbulence-duration", "3", "--turbulence-records", "1"])
    assert res.exit_code == 0, res.output
    assert _rows(tmp_path / "ok" / "turbulence.csv")[1]["turbulence_sigma"] == "1.5"
    for opts, key in ((["--turbulence", "kolmogorov"], "turbulence"),
                      (["--turbulence", "dryden", "--turbulence-intensity", "gusty"], "turbulence-intensity"),
                      (["--turbulence", "dryden", "--turbulence-altitude", "900"], "turbulence-altitude"),
                      (["--turbulence", "dryden", "--turbulence-records", "0"], "turbulence-records")):
        res = CliRunner().invoke(app, ["synth", "paper-eq14", str(tmp_path / "bad"), "--design", "reduced", *opts])
        assert res.exit_code == 2 and key in res.output and "Traceback" not in res.output, (opts, res.output)
    with pytest.raises(InputError, match="duration"):
        TurbulenceRecords(duration=1.5).cases(0)
