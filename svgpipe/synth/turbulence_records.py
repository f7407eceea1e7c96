"""Records of continuous vertical turbulence in a synthetic dataset (``svgpipe synth --turbulence``).

Besides the design's 1-cos gust, SVG and steady cases (``cases.csv``, what a run identifies on), the truth flies
``records`` seeded records of von Karman or Dryden turbulence (:mod:`svgpipe.physics.turbulence`; intensity and
scale length from MIL-F-8785C's low-altitude model, or given, e.g. L = 762 m of CS-25.341(b)). They are listed
in their own case table ``turbulence.csv`` (the steady case and the records, ``kind: gust`` with
``gust_amplitude`` 0 and the turbulence's parameters as metadata), so that the identification never sees them:
they are held-out data for the identified models. Their motion files carry the gust u_g (m/s, up) in the column
``gust-velocity``; read them with ``ingest: {cases: turbulence.csv, columns: {..., u_g: gust-velocity}}``.
Record j is seeded by ``(seed, j)`` (numpy ``default_rng``), so the same arguments give the same files.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from svgpipe.errors import InputError
from svgpipe.physics.turbulence import SPECTRA, W20_KT, turbulence_parameters
from svgpipe.synth.case_files import GUST_COLUMN, fmt_number
from svgpipe.synth.design import TurbulenceCase

__all__ = ["TABLE", "TURBULENCE_COLUMNS", "TurbulenceRecords", "turbulence_row", "turbulence_truth"]

TABLE = "turbulence.csv"
"""The case table of the turbulence records (beside ``cases.csv``)."""

TURBULENCE_COLUMNS = ("turbulence_spectrum", "turbulence_sigma", "turbulence_scale_length", "turbulence_seed")


@dataclass(frozen=True)
class TurbulenceRecords:
    """``records`` records of ``spectrum`` turbulence, ``duration`` s each, faded in over ``ramp`` s. Intensity:
    ``light``/``moderate``/``severe`` (MIL-F-8785C, sigma_w = 0.1 W_20) or sigma_w in m/s; scale length L_w =
    ``altitude`` (m, below 1000 ft) unless ``scale_length`` (m) is given."""

    spectrum: str = "von-karman"
    intensity: str | float = "moderate"
    altitude: float = 150.0
    scale_length: float | None = None
    duration: float = 30.0
    records: int = 2
    ramp: float = 1.0

    def cases(self, seed: int) -> tuple[TurbulenceCase, ...]:
        """The records as cases (ids ``turb_<spectrum>_<j>``), record j seeded by ``(seed, j)``; raises
        InputError naming the option of a bad value."""
        if self.spectrum not in SPECTRA:
            raise InputError(f"unknown turbulence spectrum {self.spectrum!r} (known: {', '.join(SPECTRA)})",
                             key="turbulence")
        intensity: str | float = self.intensity
        if isinstance(intensity, str) and intensity not in W20_KT:
            try:
                intensity = float(intensity)
            except ValueError:
                raise InputError(f"turbulence intensity {self.intensity!r}: expected {', '.join(W20_KT)} or "
                                 "sigma_w in m/s", key="turbulence-intensity") from None
        if not isinstance(intensity, str) and not intensity > 0:
            raise InputError(f"turbulence intensity must be > 0 m/s, got {intensity!r}", key="turbulence-intensity")
        if not self.records >= 1:
            raise InputError(f"need at least 1 turbulence record, got {self.records}", key="turbulence-records")
        if not self.duration > 2 * self.ramp:
            raise InputError(f"turbulence duration must exceed twice the {self.ramp:g} s fade-in, got "
                             f"{self.duration!r}", key="turbulence-duration")
        try:
            sigma, length = turbulence_parameters(intensity, self.altitude, self.scale_length)
        except ValueError as exc:
            raise InputError(str(exc), key="turbulence-altitude") from None
        if not length > 0:
            raise InputError(f"turbulence scale length must be > 0 m, got {length!r}", key="turbulence-scale")
        tag = self.spectrum.replace("-", "")
        return tuple(TurbulenceCase(f"turb_{tag}_{j}", self.spectrum, sigma, length, self.duration, (seed, j),
                                    self.ramp) for j in range(self.records))


def turbulence_row(case: TurbulenceCase, row: dict[str, str]) -> dict[str, str]:
    """The case-table row of a record: ``row`` (the common columns) with kind gust, no 1-cos gust, the
    schedule ``turbulence:<spectrum>`` and the turbulence's parameters."""
    return {**row, "kind": "gust", "gust_amplitude": "0", "gust_H": "", "gust_t0": "", "k": "", "sign": "0",
            "schedule": f"turbulence:{case.spectrum}", "turbulence_spectrum": case.spectrum,
            "turbulence_sigma": fmt_number(case.sigma), "turbulence_scale_length": fmt_number(case.scale_length),
            "turbulence_seed": ";".join(str(s) for s in (case.seed if isinstance(case.seed, tuple) else (case.seed,)))}


def turbulence_truth(spec: TurbulenceRecords, cases: tuple[TurbulenceCase, ...], rows: list[dict[str, str]],
                     ingest: dict[str, dict[str, str]]) -> dict[str, Any]:
    """The ``turbulence`` section of truth.json: what generated the records and how to read them."""
    return {
        "table": TABLE, "spectrum": spec.spectrum, "intensity": spec.intensity, "sigma": cases[0].sigma,
        "scale_length": cases[0].scale_length, "duration": spec.duration, "fade_in": spec.ramp,
        "generation": "svgpipe.physics.turbulence.Turbulence.sample (Dryden: exact shaping filter; von Karman: "
                      "FFT synthesis), times a half-cosine fade-in; u_g' by central differences",
        "ingest": {"cases": TABLE, "columns": {**ingest["columns"], "u_g": GUST_COLUMN}, "units": ingest["units"]},
        "records": [{"case_id": c.case_id, "seed": list(c.seed) if isinstance(c.seed, tuple) else [c.seed],
                     "files": r["files"].split(";"), "n_steps": int(r["n_steps"])}
                    for c, r in zip(cases, rows, strict=True)],
    }
