"""``svgpipe synth``: write a complete synthetic dataset in the ingest contract, with its ground truth.

Layout of ``out_dir``::

    cases.csv                 case_id, kind, files, gust_amplitude (signed, m/s), gust_H (m), gust_t0 (s), and
                              metadata: k, sign, schedule, svg_* (deg, s), first_step, n_steps (distinct
                              steps written, without a junk row or restart copies), dt (s)
    <case>_loads.out          report file "cl-cm-rfile": cl, cm, flow-time (TOTAL coefficients)
    <case>_motion.out         report file "motion-rfile": heave (m, up), pitch (rad), svg-angle (deg), flow-time
    <case>_cl-1-history, <case>_cm-1-history   legacy CRLF histories instead of the loads file (one case, warts)
    truth.json                everything needed to judge an identification against the data
    turbulence.csv, turb_<spectrum>_<j>_loads.out / _motion.out   with ``turbulence``: records of continuous
                              turbulence, held out of cases.csv (:mod:`svgpipe.synth.turbulence_records`)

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
from svgpipe.models.gust_file import gust_model_to_dict
from svgpipe.synth.case_files import (
    CD0,
    CL0,
    CM0,
    FORMATS,
    OPENFOAM_WARTS,
    WARTS,
    fmt_number,
    ingest_columns,
    write_case,
    write_case_openfoam,
)
from svgpipe.synth.design import (
    Design,
    GustCase,
    PrescribedMotion,
    SteadyCase,
    SvgCase,
    TurbulenceCase,
    default_prescribed_motion,
    design_by_name,
)
from svgpipe.synth.truth import (
    STRUCTURES,
    Truth,
    lpv_truth_dict,
    resolve_truth,
    simulate_cases,
)
from svgpipe.synth.turbulence_records import (
    TABLE,
    TURBULENCE_COLUMNS,
    TurbulenceRecords,
    turbulence_row,
    turbulence_truth,
)

__all__ = ["CD0", "CL0", "CM0", "FORMATS", "OPENFOAM_WARTS", "WARTS", "SynthSummary", "TurbulenceRecords",
           "ingest_columns", "synthesize"]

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


def _case_row(case: GustCase | SvgCase | SteadyCase | TurbulenceCase, files: list[str], truth: Truth, first_step: int,
              dt: float, n: int) -> dict[str, str]:
    ref = truth.reference
    row = {"case_id": case.case_id, "files": ";".join(files), "first_step": fmt_number(first_step),
           "dt": fmt_number(dt),
           "n_steps": fmt_number(n), "gust_amplitude": "0", "gust_H": "", "gust_t0": "", "k": "", "sign": "0",
           "schedule": "", "svg_peak_deg": "", "svg_t_on": "", "svg_rise": "", "svg_hold": "", "svg_fall": ""}
    if isinstance(case, GustCase):
        row.update(kind="gust", gust_amplitude=fmt_number(case.sign * case.amplitude), gust_H=fmt_number(case.H(ref.b)),
                   gust_t0=fmt_number(case.gust_t0), k=fmt_number(case.k), sign=fmt_number(case.sign), schedule="1-cos")
    elif isinstance(case, SvgCase):
        s = case.schedule
        row.update(kind="svg", schedule=f"{s.kind}:{s.name}", svg_peak_deg=fmt_number(s.peak_deg),
                   svg_t_on=fmt_number(s.t_on),
                   svg_rise=fmt_number(s.rise), svg_hold=fmt_number(s.hold), svg_fall=fmt_number(s.fall))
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


def _write_table(path: Path, columns: tuple[str, ...], rows: list[dict[str, str]]) -> None:
    """A case table (CSV, LF line ends, the columns in this order; missing values empty)."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n", restval="")
    writer.writeheader()
    writer.writerows(rows)
    path.write_bytes(buf.getvalue().encode("utf-8"))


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
    turbulence: TurbulenceRecords | None = None,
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
    ``reference.moment_point`` set to it. turbulence: also fly these records of continuous turbulence, listed in
    ``turbulence.csv`` (:mod:`svgpipe.synth.turbulence_records`; not in ``cases.csv``).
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
    turb_cases = turbulence.cases(seed) if turbulence is not None else ()  # its bad values before any work
    signals = simulate_cases(truth, cases, dt, structure=structure, motions=motions)
    turb_signals = simulate_cases(truth, turb_cases, dt, structure=structure) if turb_cases else []
    wart_of = _assign_warts(des, OPENFOAM_WARTS if fmt == "openfoam" else WARTS) if warts else {}

    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.tmp-", dir=out_dir.parent))
    try:
        rows: list[dict[str, str]] = []
        all_files: list[str] = []
        wart_records: dict[str, dict[str, Any]] = {}
        n_rows = 0
        for i, (case, sig) in enumerate(zip(cases, signals, strict=True)):
            if fmt == "openfoam":
                files, rec, first, n_written = write_case_openfoam(
                    tmp, case, sig, index=i, wart=wart_of.get(case.case_id), noise=noise, seed=seed,
                    structure=structure, truth=truth, moment_point=moment_point)
            else:
                files, rec, first, n_written = write_case(
                    tmp, case, sig, index=i, wart=wart_of.get(case.case_id), noise=noise, seed=seed,
                    structure=structure, moment_point=moment_point)
            if rec:
                wart_records[case.case_id] = rec
            rows.append(_case_row(case, files, truth, first, dt, n_written))
            if fmt == "openfoam":
                rows[-1]["format"] = "openfoam;motion"
            all_files += files
            n_rows += n_written
        columns = (*CASE_COLUMNS, "format") if fmt == "openfoam" else CASE_COLUMNS
        _write_table(tmp / "cases.csv", columns, rows)
        turb_rows: list[dict[str, str]] = []
        for j, (case, sig) in enumerate(zip(turb_cases, turb_signals, strict=True)):
            writer_of = write_case_openfoam if fmt == "openfoam" else write_case
            extra = {"truth": truth} if fmt == "openfoam" else {}
            files, _, first, n_written = writer_of(tmp, case, sig, index=len(cases) + j, wart=None, noise=noise,
                                                   seed=seed, structure=structure, moment_point=moment_point, **extra)
            turb_rows.append(turbulence_row(case, _case_row(case, files, truth, first, dt, n_written)))
            if fmt == "openfoam":
                turb_rows[-1]["format"] = "openfoam;motion"
            all_files += files
            n_rows += n_written
        if turbulence is not None:
            steady_rows = [r for r in rows if r["kind"] == "steady"]
            _write_table(tmp / TABLE, (*columns, *TURBULENCE_COLUMNS), steady_rows + turb_rows)
            all_files.append(TABLE)
        truth_obj = _truth_dict(truth, des, dt=dt, noise=noise, seed=seed, warts=wart_records, case_rows=rows,
                                structure=structure, fmt=fmt, motions=motions, moment_point=moment_point)
        if turbulence is not None:
            truth_obj["turbulence"] = turbulence_truth(turbulence, turb_cases, turb_rows,
                                                       ingest_columns(fmt, structure, moment_point))
        (tmp / "truth.json").write_bytes((json.dumps(truth_obj, indent=2, sort_keys=True) + "\n").encode("utf-8"))
        os.chmod(tmp, 0o755)
        _move_into_place(tmp, out_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return SynthSummary(out_dir, truth.preset, des.name, tuple(c.case_id for c in cases),
                        ("cases.csv", *all_files, "truth.json"), wart_records, n_rows,
                        time.perf_counter() - t_start)
