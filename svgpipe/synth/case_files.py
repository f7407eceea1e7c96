"""The files of one synthetic case, as Fluent (report files, legacy histories) or OpenFOAM would write them.

Loads are TOTAL coefficients: C_L = C_L^0 + dC_L, C_M = C_M^0 + dC_M (C_M moved from the elastic axis to the
requested moment point), with the case's seeded noise; motion files hold heave (m, up), pitch (rad, nose-up)
and the SVG angle (deg), and for a turbulence record the gust u_g (m/s, up, column :data:`GUST_COLUMN`).
:mod:`svgpipe.synth.generate` decides what to write; this module writes it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from svgpipe.io.dataset.units import transfer_moment
from svgpipe.io.fluent.write import write_history_file, write_report_file
from svgpipe.io.openfoam.write import COEFFICIENT_COLUMNS, write_coefficient_file
from svgpipe.synth.design import GustCase, SteadyCase, SvgCase, TurbulenceCase
from svgpipe.synth.truth import CaseSignals, Truth

CL0 = 0.476
"""Steady lift coefficient C_L^0 (Table 3)."""
CM0 = -0.0171
"""Steady moment coefficient C_M^0 (Table 3)."""
CD0 = 0.0123
"""A constant drag coefficient written to OpenFOAM files (the truth has no drag model)."""

FORMATS = ("fluent", "openfoam")
OPENFOAM_WARTS: tuple[str, ...] = ("restart", "truncate_last", "precision_change")
"""The defects of OpenFOAM output ``warts=True`` spreads over the cases."""
FOAM_LOADS = "postProcessing/forceCoeffs"
FOAM_MOTION = "motion.dat"

LOADS_REPORT = "cl-cm-rfile"
MOTION_REPORT = "motion-rfile"
LOADS_COLUMNS = ("cl", "cm", "flow-time")
MOTION_COLUMNS = ("heave", "pitch", "svg-angle", "flow-time")

WARTS: tuple[str, ...] = ("junk_step0", "restart", "precision_change", "truncate_last", "history_crlf")
"""The defects ``warts=True`` spreads over the cases, one per case."""

GUST_COLUMN = "gust-velocity"
"""The motion file's column of u_g (m/s, up) in a turbulence record (map it: ``ingest.columns.u_g``)."""

INGEST_COLUMNS = {"CL": "cl", "CM": "cm", "h": "heave", "theta": "pitch", "theta_svg": "svg-angle"}
INGEST_UNITS = {"h": "m", "theta": "rad", "theta_svg": "deg"}


def ingest_columns(fmt: str = "fluent", structure: str = "free", moment_point: float = 0.5
                   ) -> dict[str, dict[str, str]]:
    """The ``ingest`` config (``columns``, ``units``) that reads a dataset written in ``fmt``/``structure``
    (with C_M about ``moment_point``: the OpenFOAM drag column is mapped too, for the moment transfer)."""
    cols = dict(INGEST_COLUMNS)
    if fmt == "openfoam":
        cols.update(CL="Cl", CM="CmPitch")
        if moment_point != 0.5:
            cols["CD"] = "Cd"
    units = dict(INGEST_UNITS)
    if structure == "clamped":
        for k in ("h", "theta"):
            cols.pop(k)
            units.pop(k)
    return {"columns": cols, "units": units}


def fmt_number(x: float | int | None) -> str:
    """Shortest round-trip text for a number (empty for None)."""
    if x is None:
        return ""
    if isinstance(x, int | np.integer):
        return str(int(x))
    return repr(float(x))


def step_start(case: GustCase | SvgCase | SteadyCase | TurbulenceCase, index: int) -> int:
    if isinstance(case, SvgCase):
        return 5081
    if isinstance(case, GustCase) and index % 2 == 1:
        return 20241
    return 1


def _noise(sig: CaseSignals, sigma: float, seed: int, index: int) -> tuple[np.ndarray, np.ndarray]:
    if sigma <= 0:
        return np.zeros_like(sig.t), np.zeros_like(sig.t)
    rng = np.random.default_rng([seed, index])
    e = rng.normal(0.0, sigma, size=(2, len(sig.t)))
    return e[0], e[1]


def _moment_about(cm_ea: np.ndarray, cl: np.ndarray, theta: np.ndarray, cd: float, x: float) -> np.ndarray:
    """C_M about chord fraction ``x`` from C_M about the elastic axis (0.5): the inverse of ingest's transfer."""
    return transfer_moment(cm_ea, cl, x_from=0.5, x_to=x, theta=theta, cd=cd)


def write_case_openfoam(
    folder: Path, case: GustCase | SvgCase | SteadyCase | TurbulenceCase, sig: CaseSignals, *, index: int,
    wart: str | None, noise: float, seed: int, structure: str, truth: Truth, moment_point: float = 0.5,
) -> tuple[list[str], dict[str, Any], int, int]:
    """Write one case as OpenFOAM output (see the module doc); same return as :func:`write_case`."""
    cid = case.case_id
    n = len(sig.t)
    e_l, e_m = _noise(sig, noise, seed, index)
    cl = CL0 + sig.dCL + e_l
    cm = _moment_about(CM0 + sig.dCM + e_m, cl, sig.theta, CD0, moment_point)
    z = np.zeros(n)
    values = {"Time": sig.t, "Cd": np.full(n, CD0), "Cs": z, "Cl": cl, "CmRoll": z, "CmPitch": cm, "CmYaw": z,
              "Cd(f)": np.full(n, CD0 / 2), "Cd(r)": np.full(n, CD0 / 2), "Cs(f)": z, "Cs(r)": z,
              "Cl(f)": cl / 2 + cm, "Cl(r)": cl / 2 - cm}
    data = np.column_stack([values[c] for c in COEFFICIENT_COLUMNS])
    ref = truth.reference
    hdr = {"magUInf": ref.u_inf, "lRef": ref.chord, "Aref": ref.S, "CofR_x": moment_point * ref.chord}
    loads_dir = folder / cid / FOAM_LOADS
    record: dict[str, Any] = {}
    rows = n
    if wart == "restart":
        # killed at row j, resumed from the older write time at row i0: a second start-time folder
        j = n - max(2, n // 10)
        i0 = j - max(2, n // 5)
        t0 = f"{sig.t[i0]:.6g}"
        write_coefficient_file(loads_dir / "0" / "coefficient.dat", columns=COEFFICIENT_COLUMNS, data=data[:j],
                               reference=hdr)
        write_coefficient_file(loads_dir / t0 / "coefficient.dat", columns=COEFFICIENT_COLUMNS, data=data[i0:],
                               reference=hdr)
        record = {"wart": wart, "files": "loads", "folders": ["0", t0], "n_repeated": j - i0}
    else:
        write_coefficient_file(loads_dir / "0" / "coefficient.dat", columns=COEFFICIENT_COLUMNS, data=data,
                               reference=hdr, truncate_last=wart == "truncate_last",
                               precision_change_at=n // 2 if wart == "precision_change" else None)
        if wart == "truncate_last":
            rows = n - 1
            record = {"wart": wart, "files": "loads", "truncated_time": float(sig.t[-1])}
        elif wart == "precision_change":
            record = {"wart": wart, "files": "loads", "from_time": float(sig.t[n // 2]), "digits": [16, 7]}
    if structure == "clamped":
        names, motion = ["Time", "svg-angle"], np.column_stack([sig.t, sig.theta_svg_deg])
    else:
        names = ["Time", "heave", "pitch", "svg-angle"]
        motion = np.column_stack([sig.t, sig.h, sig.theta, sig.theta_svg_deg])
    if isinstance(case, TurbulenceCase):
        names, motion = [*names, GUST_COLUMN], np.column_stack([motion, sig.u_g])
    text = "# " + "\t".join(names) + "\n" + "".join("\t".join(f"{v:.16g}" for v in r) + "\n"
                                                     for r in motion.tolist())
    (folder / cid / FOAM_MOTION).write_bytes(text.encode("ascii"))
    return [f"{cid}/{FOAM_LOADS}", f"{cid}/{FOAM_MOTION}"], record, 0, rows


def write_case(
    folder: Path, case: GustCase | SvgCase | SteadyCase | TurbulenceCase, sig: CaseSignals, *, index: int,
    wart: str | None, noise: float, seed: int, structure: str = "free", moment_point: float = 0.5,
) -> tuple[list[str], dict[str, Any], int, int]:
    """Write one case's files; returns (file names, wart record, first step, number of steps written)."""
    cid = case.case_id
    n = len(sig.t)
    e_l, e_m = _noise(sig, noise, seed, index)
    cl = CL0 + sig.dCL + e_l
    cm = _moment_about(CM0 + sig.dCM + e_m, cl, sig.theta, 0.0, moment_point)
    steps = step_start(case, index) + np.arange(n)
    loads = np.column_stack([cl, cm, sig.t])
    motion_columns = MOTION_COLUMNS if structure != "clamped" else ("svg-angle", "flow-time")
    if structure == "clamped":
        motion = np.column_stack([sig.theta_svg_deg, sig.t])
    else:
        motion = np.column_stack([sig.h, sig.theta, sig.theta_svg_deg, sig.t])
    if isinstance(case, TurbulenceCase):  # the sampled gust, u_g in m/s up, before flow-time
        motion_columns = (*motion_columns[:-1], GUST_COLUMN, motion_columns[-1])
        motion = np.column_stack([motion[:, :-1], sig.u_g, motion[:, -1]])
    opts: dict[str, Any] = {}
    record: dict[str, Any] = {}
    rows = slice(0, n)
    if wart == "junk_step0":
        # as Fluent at initialisation: step 0 holds junk; the real initial row is not written
        steps = np.arange(n)
        rows = slice(1, n)
        opts["junk_step0"] = True
        record = {"wart": wart, "files": "loads+motion", "junk_step": 0, "first_real_step": 1}
    elif wart == "restart":
        i0 = n - max(2, n // 5)
        opts["restart"] = (i0, n)  # resumed from an older autosave: steps i0.. are written again
        record = {"wart": wart, "files": "loads+motion", "repeated_steps": [int(steps[i0]), int(steps[n - 1])],
                  "n_repeated": n - i0}
    elif wart == "precision_change":
        opts["precision_change_at"] = n // 2
        record = {"wart": wart, "files": "loads+motion", "from_step": int(steps[n // 2]), "digits": [16, 7]}
    elif wart == "truncate_last":
        record = {"wart": wart, "files": "loads", "truncated_step": int(steps[-1])}
    elif wart == "history_crlf":
        record = {"wart": wart, "files": "loads", "format": "legacy history, %.5e, CRLF"}
    files: list[str] = []
    if wart == "history_crlf":
        for col, title, data in (("cl", "Lift Convergence", cl), ("cm", "Moment Convergence", cm)):
            name = f"{cid}_{col}-1-history"
            write_history_file(folder / name, title=title, columns=("Flow Time", col),
                               data=np.column_stack([sig.t, data]))
            files.append(name)
    else:
        name = f"{cid}_loads.out"
        write_report_file(folder / name, name=LOADS_REPORT, columns=LOADS_COLUMNS, steps=steps[rows],
                          data=loads[rows], truncate_last=wart == "truncate_last", **opts)
        files.append(name)
    name = f"{cid}_motion.out"
    write_report_file(folder / name, name=MOTION_REPORT, columns=motion_columns, steps=steps[rows],
                      data=motion[rows], **opts)
    files.append(name)
    return files, record, int(steps[rows][0]), len(steps[rows])


