"""synthesize(structure=..., fmt=...): prescribed motion (closed-form derivatives), clamped files, OpenFOAM layout."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from svgpipe.errors import InputError
from svgpipe.io.fluent_read import read_report_file
from svgpipe.io.tables import read_table
from svgpipe.physics.gust import gust_1cos
from svgpipe.physics.reference import Reference
from svgpipe.physics.rom import coupled_rom
from svgpipe.physics.rom_types import CaseForcing
from svgpipe.synth.design import PrescribedMotion, default_prescribed_motion
from svgpipe.synth.generate import CL0, synthesize
from svgpipe.synth.paper_models import paper_eq14_model

REF = Reference()


def test_prescribed_motion_derivatives_match_central_differences_and_start_from_rest() -> None:
    m = PrescribedMotion(h_amp=0.1, k_h=0.3, theta_amp=0.02, k_theta=0.7, ramp=0.2)
    t = np.linspace(0.0, 1.0, 37)[1:-1]
    e = 1e-5
    at = m.signals(t, REF.b, REF.u_inf)
    up, dn = m.signals(t + e, REF.b, REF.u_inf), m.signals(t - e, REF.b, REF.u_inf)
    for q in ("h", "theta"):
        np.testing.assert_allclose(at[f"{q}_dot"], (up[q] - dn[q]) / (2 * e), rtol=1e-5, atol=1e-7)
        np.testing.assert_allclose(at[f"{q}_ddot"], (up[f"{q}_dot"] - dn[f"{q}_dot"]) / (2 * e), rtol=1e-5,
                                   atol=1e-5)
    zero = m.signals(np.array([0.0]), REF.b, REF.u_inf)
    assert all(float(v[0]) == 0.0 for v in zero.values())
    late = m.signals(np.array([0.5]), REF.b, REF.u_inf)  # after the ramp: the plain sinusoid
    assert late["h"][0] == pytest.approx(0.1 * np.sin(0.3 * REF.u_inf / REF.b * 0.5), rel=1e-12)


def _rows(folder: Path) -> list[dict[str, str]]:
    with open(folder / "cases.csv", newline="") as f:
        return list(csv.DictReader(f))


def test_prescribed_loads_are_eq14_driven_by_the_written_motion(tmp_path: Path) -> None:
    out = tmp_path / "ds"
    synthesize("paper-eq14", out, design="reduced", dt=2e-3, structure="prescribed")
    truth = json.loads((out / "truth.json").read_text())
    assert truth["structure_mode"] == "prescribed"
    row = next(r for r in _rows(out) if r["kind"] == "gust")
    loads = read_report_file(out / row["files"].split(";")[0])
    motion = read_report_file(out / row["files"].split(";")[1])
    spec = next(c for c in truth["design"]["cases"] if c["case_id"] == row["case_id"])
    m = PrescribedMotion(**spec["prescribed_motion"])
    assert m == default_prescribed_motion(0, REF.b)
    t = motion.column("flow-time")
    sig = m.signals(t, REF.b, REF.u_inf)
    np.testing.assert_allclose(motion.column("heave"), sig["h"], rtol=1e-15, atol=1e-17)
    # independent re-simulation: Eq. 14 in prescribed mode fed with the closed-form motion
    ug, ugd = gust_1cos(t, amplitude=float(row["gust_amplitude"]), H=float(row["gust_H"]),
                        t0=float(row["gust_t0"]), ref=REF)
    gm = paper_eq14_model()
    res = coupled_rom(gm.model.terms, np.asarray(gm.model.coefficients)[None],
                      [CaseForcing(t, np.asarray(ug), np.asarray(ugd), motion=sig)], structure=gm.structure,
                      ref=REF, mode="prescribed")
    np.testing.assert_allclose(loads.column("cl") - CL0, res.dCL[0, 0, :len(t)], rtol=0, atol=1e-12)
    assert np.max(np.abs(sig["h_ddot"])) > 1.0  # the motion is not negligible


def test_clamped_files_have_no_motion_columns_and_openfoam_layout(tmp_path: Path) -> None:
    out = tmp_path / "c"
    synthesize("paper-eq14", out, design="reduced", dt=2e-3, structure="clamped", fmt="openfoam")
    for r in _rows(out):
        loads_dir, motion = r["files"].split(";")
        assert r["format"] == "openfoam;motion"
        assert (out / loads_dir / "0" / "coefficient.dat").is_file()
        tb = read_table(out / motion, fmt="motion")
        assert tb.columns == ("Time", "svg-angle")
    with pytest.raises(InputError, match="structure 'loose'"):
        synthesize("paper-eq14", tmp_path / "x", structure="loose")  # type: ignore[arg-type]
    clamped = synthesize("potential", tmp_path / "y", design="reduced", structure="clamped")
    assert clamped.case_ids  # the potential-flow truth runs on a clamped wing too (issue 13's done-when)
