"""``svgpipe synth``: write a complete synthetic dataset in the ingest contract, with its ground truth.

Layout of ``out_dir``::

    cases.csv                 case_id, kind, files, gust_amplitude (signed, m/s), gust_H (m), gust_t0 (s), and
                              metadata: k, sign, schedule, svg_* (deg, s), first_step, n_steps (distinct
                              steps written, without a junk row or restart copies), dt (s)
    <case>_loads.out          report file "cl-cm-rfile": cl, cm, flow-time (TOTAL coefficients)
    <case>_motion.out         report file "motion-rfile": heave (m, up), pitch (rad), svg-angle (deg), flow-time
    <case>_cl-1-history, <case>_cm-1-history   legacy CRLF histories instead of the loads file (one case, warts)
    truth.json                everything needed to judge an identification against the data

``structure="clamped"``: the wing does not move; the motion file holds only ``svg-angle`` (no heave/pitch
columns). ``structure="prescribed"``: every gust case also plunges and pitches sinusoidally
(:func:`svgpipe.synth.design.default_prescribed_motion`, reduced frequencies cycled over the cases), the SVG
cases are held fixed; the truth's loads respond to that motion (no Eq. 1). ``fmt="openfoam"``: per case
``<case>/postProcessing/forceCoeffs/0/coefficient.dat`` (columns Time Cd Cs Cl CmRoll CmPitch ..., CmPitch
nose-up about the elastic axis) and ``<case>/motion.dat`` (``# Time heave pitch svg-angle``, tab
separated), ``cases.csv`` with a ``format`` column ``openfoam;motion``; warts there are a restart into a
second start-time folder, a truncated last line and a precision change.

Loads are C_L = C_L^0 + dC_L, C_M = C_M^0 + dC_M (C_M about the elastic axis, mid-chord, nose-up),
with dC_L, dC_M from the truth (:mod:`svgpipe.synth.truth`). Row i of a case is time step
``step_start + i`` at flow time ``i * dt`` (the ROM's zero initial condition at flow time 0);
some cases start at step 20241 or 5081 to mimic transient runs restarted from a steady solution.
Noise (``noise`` = standard deviation, in coefficient units, of independent Gaussian noise on
C_L and C_M) is seeded per case from ``(seed, case index)``. The same arguments give byte-identical
files. The dataset is written to a temporary folder next to ``out_dir`` and renamed into place.
"""

from __future__ import annotations

import csv
import io
import json
import os
import shutil
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from svgpipe.errors import InputError
from svgpipe.io.fluent_write import write_history_file, write_report_file
from svgpipe.io.openfoam_write import COEFFICIENT_COLUMNS, write_coefficient_file
from svgpipe.io.signals import transfer_moment
from svgpipe.models.gust_file import gust_model_to_dict
from svgpipe.synth.design import (
    Design,
    GustCase,
    PrescribedMotion,
    SteadyCase,
    SvgCase,
    default_prescribed_motion,
    design_by_name,
)
from svgpipe.synth.truth import (
    STRUCTURES,
    CaseSignals,
    Truth,
    lpv_truth_dict,
    resolve_truth,
    simulate_cases,
)

__all__ = ["CD0", "CL0", "CM0", "FORMATS", "OPENFOAM_WARTS", "WARTS", "SynthSummary", "ingest_columns", "synthesize"]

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


@dataclass(frozen=True)
class SynthSummary:
    """What :func:`synthesize` wrote. ``elapsed_s`` is wall time (not written to any file)."""

    out_dir: Path
    preset: str
    design: str
    case_ids: tuple[str, ...]
    files: tuple[str, ...]
    warts: dict[str, dict[str, Any]]
    n_rows: int
    elapsed_s: float


def _fmt(x: float | int | None) -> str:
    """Shortest round-trip text for a number (empty for None)."""
    if x is None:
        return ""
    if isinstance(x, int | np.integer):
        return str(int(x))
    return repr(float(x))


def _step_start(case: GustCase | SvgCase | SteadyCase, index: int) -> int:
    if isinstance(case, SvgCase):
        return 5081
    if isinstance(case, GustCase) and index % 2 == 1:
        return 20241
    return 1


def _assign_warts(design: Design, warts: tuple[str, ...] = WARTS) -> dict[str, str]:
    """One wart per case, spread evenly over the gust and SVG cases (the steady case too when there are
    fewer of those than warts; with fewer cases than warts in all, the last warts are left out)."""
    ids = [c.case_id for c in (*design.gust, *design.svg)]
    if len(ids) < len(warts):
        ids += [c.case_id for c in design.steady]
    n = len(ids)
    picks: dict[str, str] = {}
    for j, wart in enumerate(warts[:n]):
        picks[ids[(j * n) // len(warts) if n >= len(warts) else j]] = wart
    return picks


def _noise(sig: CaseSignals, sigma: float, seed: int, index: int) -> tuple[np.ndarray, np.ndarray]:
    if sigma <= 0:
        return np.zeros_like(sig.t), np.zeros_like(sig.t)
    rng = np.random.default_rng([seed, index])
    e = rng.normal(0.0, sigma, size=(2, len(sig.t)))
    return e[0], e[1]


def _moment_about(cm_ea: np.ndarray, cl: np.ndarray, theta: np.ndarray, cd: float, x: float) -> np.ndarray:
    """C_M about chord fraction ``x`` from C_M about the elastic axis (0.5): the inverse of ingest's transfer."""
    return transfer_moment(cm_ea, cl, x_from=0.5, x_to=x, theta=theta, cd=cd)


def _write_case_openfoam(
    folder: Path, case: GustCase | SvgCase | SteadyCase, sig: CaseSignals, *, index: int, wart: str | None,
    noise: float, seed: int, structure: str, truth: Truth, moment_point: float = 0.5,
) -> tuple[list[str], dict[str, Any], int, int]:
    """Write one case as OpenFOAM output (see the module doc); same return as :func:`_write_case`."""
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
    text = "# " + "\t".join(names) + "\n" + "".join("\t".join(f"{v:.16g}" for v in r) + "\n"
                                                     for r in motion.tolist())
    (folder / cid / FOAM_MOTION).write_bytes(text.encode("ascii"))
    return [f"{cid}/{FOAM_LOADS}", f"{cid}/{FOAM_MOTION}"], record, 0, rows


def _write_case(
    folder: Path, case: GustCase | SvgCase | SteadyCase, sig: CaseSignals, *, index: int, wart: str | None,
    noise: float, seed: int, structure: str = "free", moment_point: float = 0.5,
) -> tuple[list[str], dict[str, Any], int, int]:
    """Write one case's files; returns (file names, wart record, first step, number of steps written)."""
    cid = case.case_id
    n = len(sig.t)
    e_l, e_m = _noise(sig, noise, seed, index)
    cl = CL0 + sig.dCL + e_l
    cm = _moment_about(CM0 + sig.dCM + e_m, cl, sig.theta, 0.0, moment_point)
    steps = _step_start(case, index) + np.arange(n)
    loads = np.column_stack([cl, cm, sig.t])
    motion_columns = MOTION_COLUMNS if structure != "clamped" else ("svg-angle", "flow-time")
    if structure == "clamped":
        motion = np.column_stack([sig.theta_svg_deg, sig.t])
    else:
        motion = np.column_stack([sig.h, sig.theta, sig.theta_svg_deg, sig.t])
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


def _case_row(case: GustCase | SvgCase | SteadyCase, files: list[str], truth: Truth, first_step: int,
              dt: float, n: int) -> dict[str, str]:
    ref = truth.reference
    row = {"case_id": case.case_id, "files": ";".join(files), "first_step": _fmt(first_step), "dt": _fmt(dt),
           "n_steps": _fmt(n), "gust_amplitude": "0", "gust_H": "", "gust_t0": "", "k": "", "sign": "0",
           "schedule": "", "svg_peak_deg": "", "svg_t_on": "", "svg_rise": "", "svg_hold": "", "svg_fall": ""}
    if isinstance(case, GustCase):
        row.update(kind="gust", gust_amplitude=_fmt(case.sign * case.amplitude), gust_H=_fmt(case.H(ref.b)),
                   gust_t0=_fmt(case.gust_t0), k=_fmt(case.k), sign=_fmt(case.sign), schedule="1-cos")
    elif isinstance(case, SvgCase):
        s = case.schedule
        row.update(kind="svg", schedule=f"{s.kind}:{s.name}", svg_peak_deg=_fmt(s.peak_deg), svg_t_on=_fmt(s.t_on),
                   svg_rise=_fmt(s.rise), svg_hold=_fmt(s.hold), svg_fall=_fmt(s.fall))
    else:
        row.update(kind="steady", schedule="steady")
    return row


CASE_COLUMNS = ("case_id", "kind", "files", "gust_amplitude", "gust_H", "gust_t0", "k", "sign", "schedule",
                "svg_peak_deg", "svg_t_on", "svg_rise", "svg_hold", "svg_fall", "first_step", "n_steps", "dt")


def _case_truth(case: GustCase | SvgCase | SteadyCase, row: dict[str, str], ref: Any,
                motion: PrescribedMotion | None = None) -> dict[str, Any]:
    """Typed description of one case for truth.json (the design parameters plus what was written)."""
    d: dict[str, Any] = {"case_id": case.case_id, "kind": row["kind"], "files": row["files"].split(";"),
                         "first_step": int(row["first_step"]), "n_steps": int(row["n_steps"]),
                         "duration": case.duration(ref.b, ref.u_inf)}
    if isinstance(case, GustCase):
        d.update(k=case.k, sign=case.sign, gust_amplitude=case.sign * case.amplitude, gust_H=case.H(ref.b),
                 gust_t0=case.gust_t0)
    elif isinstance(case, SvgCase):
        d.update(schedule={"kind": case.schedule.kind, **asdict(case.schedule)})
    if motion is not None:
        d["prescribed_motion"] = asdict(motion)
    return d


def _truth_dict(truth: Truth, design: Design, *, dt: float, noise: float, seed: int, warts: dict,
                case_rows: list[dict[str, str]], structure: str = "free", fmt: str = "fluent",
                moment_point: float = 0.5, motions: dict[str, PrescribedMotion] | None = None) -> dict[str, Any]:
    ref = truth.reference
    lpv = lpv_truth_dict(truth)
    return {
        "schema": "svgpipe.synth-truth/1",
        "preset": truth.preset,
        "gust_model": None if truth.gust_model is None else gust_model_to_dict(truth.gust_model),
        "potential": None if truth.potential is None else truth.potential.to_dict(),
        "lpv": lpv,
        "reference": asdict(ref),
        "structure": asdict(truth.structure),
        "steady": {"CL": CL0, "CM": CM0},
        "conventions": {"h": "m, positive up", "theta": "rad, positive nose-up", "theta_svg": "deg in files",
                        "u_g": "m/s, positive up", "CM": "about the elastic axis (mid-chord), nose-up positive",
                        "t": "flow time in s; row i at i*dt, ROM from zero initial condition at t = 0"},
        "ingest": ingest_columns(fmt, structure, moment_point),
        "moment_point": moment_point,
        "structure_mode": structure,
        "format": fmt,
        "design": {"name": design.name, "cases": [_case_truth(c, r, ref, (motions or {}).get(c.case_id))
                                                  for c, r in zip(design.cases, case_rows, strict=True)]},
        "dt": dt,
        "noise": {"sigma": noise, "signals": ["cl", "cm"], "distribution": "gaussian, independent",
                  "seed": seed, "stream": "numpy default_rng([seed, case index])"},
        "seed": seed,
        "warts": warts,
    }


def _prepare_out(out_dir: Path, overwrite: bool) -> None:
    if out_dir.exists():
        if not out_dir.is_dir():
            raise InputError("output path exists and is not a folder", file=out_dir)
        if any(out_dir.iterdir()) and not overwrite:
            raise InputError("output folder is not empty (use overwrite to replace it)", file=out_dir)
    out_dir.parent.mkdir(parents=True, exist_ok=True)


def _move_into_place(tmp: Path, out_dir: Path) -> None:
    if out_dir.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.old-", dir=out_dir.parent))
        os.rename(out_dir, old / "d")
        os.rename(tmp, out_dir)
        shutil.rmtree(old)
    else:
        os.rename(tmp, out_dir)


def synthesize(
    preset_or_truth_path: str | Path,
    out_dir: str | Path,
    *,
    warts: bool = False,
    noise: float = 0.0,
    seed: int = 0,
    dt: float = 1e-3,
    design: Literal["full", "reduced"] | Design = "full",
    overwrite: bool = False,
    structure: Literal["free", "prescribed", "clamped"] = "free",
    fmt: Literal["fluent", "openfoam"] = "fluent",
    motions: dict[str, PrescribedMotion] | None = None,
    moment_point: float = 0.5,
) -> SynthSummary:
    """Write a synthetic dataset (cases.csv, Fluent report files, truth.json) to ``out_dir``.

    preset_or_truth_path: ``paper-eq14``, ``paper-eq16``, ``potential`` or a truth JSON file.
    warts: spread :data:`WARTS` over the cases (recorded per case in truth.json).
    noise: standard deviation of Gaussian noise on C_L and C_M (coefficient units), seeded by ``seed``.
    dt: time step in s. design: ``"full"`` (paper Table 4 + 4 SVG cases) or ``"reduced"`` (tests).
    structure: ``free`` (Eq. 1), ``prescribed`` (the gust cases also plunge and pitch: ``motions`` per case id,
    default :func:`~svgpipe.synth.design.default_prescribed_motion` cycled) or ``clamped`` (no motion, no
    heave/pitch columns). fmt: ``fluent`` report files or ``openfoam`` forceCoeffs output (module doc).
    moment_point: chord fraction the files' C_M is taken about (default the elastic axis, 0.5; OpenFOAM
    files then also carry C_D = :data:`CD0` and it enters the transfer); read back with
    ``reference.moment_point`` set to it.
    Raises InputError for a non-empty ``out_dir`` unless ``overwrite``, a bad truth file or bad values.
    """
    t_start = time.perf_counter()
    if not (np.isfinite(dt) and dt > 0):
        raise InputError(f"dt must be a positive number of seconds, got {dt!r}", key="dt")
    if not (np.isfinite(noise) and noise >= 0):
        raise InputError(f"noise must be >= 0, got {noise!r}", key="noise")
    if structure not in STRUCTURES:
        raise InputError(f"structure {structure!r} is not one of {', '.join(STRUCTURES)}", key="structure")
    if fmt not in FORMATS:
        raise InputError(f"format {fmt!r} is not one of {', '.join(FORMATS)}", key="format")
    out_dir = Path(out_dir)
    _prepare_out(out_dir, overwrite)
    truth = resolve_truth(preset_or_truth_path)
    des = design_by_name(design) if isinstance(design, str) else design
    cases = des.cases
    if structure == "prescribed":
        b = truth.reference.b
        motions = motions if motions is not None else {
            c.case_id: default_prescribed_motion(j, b) for j, c in enumerate(des.gust)}
    else:
        motions = {}
    signals = simulate_cases(truth, cases, dt, structure=structure, motions=motions)
    wart_of = _assign_warts(des, OPENFOAM_WARTS if fmt == "openfoam" else WARTS) if warts else {}

    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.tmp-", dir=out_dir.parent))
    try:
        rows: list[dict[str, str]] = []
        all_files: list[str] = []
        wart_records: dict[str, dict[str, Any]] = {}
        n_rows = 0
        for i, (case, sig) in enumerate(zip(cases, signals, strict=True)):
            if fmt == "openfoam":
                files, rec, first, n_written = _write_case_openfoam(
                    tmp, case, sig, index=i, wart=wart_of.get(case.case_id), noise=noise, seed=seed,
                    structure=structure, truth=truth, moment_point=moment_point)
            else:
                files, rec, first, n_written = _write_case(
                    tmp, case, sig, index=i, wart=wart_of.get(case.case_id), noise=noise, seed=seed,
                    structure=structure, moment_point=moment_point)
            if rec:
                wart_records[case.case_id] = rec
            rows.append(_case_row(case, files, truth, first, dt, n_written))
            if fmt == "openfoam":
                rows[-1]["format"] = "openfoam;motion"
            all_files += files
            n_rows += n_written
        buf = io.StringIO()
        columns = (*CASE_COLUMNS, "format") if fmt == "openfoam" else CASE_COLUMNS
        writer = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
        (tmp / "cases.csv").write_bytes(buf.getvalue().encode("utf-8"))
        truth_obj = _truth_dict(truth, des, dt=dt, noise=noise, seed=seed, warts=wart_records, case_rows=rows,
                                structure=structure, fmt=fmt, motions=motions, moment_point=moment_point)
        (tmp / "truth.json").write_bytes((json.dumps(truth_obj, indent=2, sort_keys=True) + "\n").encode("utf-8"))
        os.chmod(tmp, 0o755)
        _move_into_place(tmp, out_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return SynthSummary(out_dir, truth.preset, des.name, tuple(c.case_id for c in cases),
                        ("cases.csv", *all_files, "truth.json"), wart_records, n_rows,
                        time.perf_counter() - t_start)
