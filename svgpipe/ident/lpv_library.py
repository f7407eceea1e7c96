"""The scheduling library: candidate scheduling signals p_i (and inputs u) of the LPV model, built from what is
measured in an SVG case (the paper's future work: "different candidates for the LPV scheduling parameter
resemble the candidate library within SINDYc").

Measured signals (SI, as ingest writes them): t (s), theta_SVG (rad) and its rate (rad/s), the wing's heave h
(m, positive up) and pitch theta (rad, positive nose-up). The candidates, each with its unit:

====================  =======  =====================================================================
name                  unit     definition
====================  =======  =====================================================================
``z_K(theta_svg)``    rad      theta_SVG * h_Kuessner: Duhamel integral with the Kuessner function, zero
                               state at t[0] (paper Eq. 18: p = u = this)
``theta_svg``         rad      the SVG rotation angle itself
``theta_svg^2``       rad^2    its square (a symmetric effect of deployment)
``sin(theta_svg)``    1        the SVG's projected area fraction normal to the flow
``|theta_svg'|``      rad/s    the SVG rotation speed (fast and slow actuation differ)
``h``                 m        heave (coupled wing-motion effects, which the free-flying runs reveal)
``theta``             rad      pitch
====================  =======  =====================================================================

Pure functions on arrays; the Kuessner filter is ``physics.indicial.kuessner_filter`` (exact for a
piecewise-linear angle), the same as the ``residuals`` stage uses for the paper's p.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from svgpipe.physics.indicial import KUESSNER_SEARS_SPARKS, IndicialFunction, kuessner_filter
from svgpipe.physics.reference import Reference


@dataclass(frozen=True)
class SchedulingSignal:
    """One candidate: its name (as written in model files and tables), unit and meaning."""

    name: str
    unit: str
    meaning: str


SCHEDULING_SIGNALS: dict[str, SchedulingSignal] = {s.name: s for s in (
    SchedulingSignal("z_K(theta_svg)", "rad", "Kuessner-filtered SVG angle (the paper's p and u)"),
    SchedulingSignal("theta_svg", "rad", "SVG rotation angle"),
    SchedulingSignal("theta_svg^2", "rad^2", "squared SVG rotation angle"),
    SchedulingSignal("sin(theta_svg)", "1", "projected SVG area fraction"),
    SchedulingSignal("|theta_svg'|", "rad/s", "SVG rotation speed"),
    SchedulingSignal("h", "m", "heave of the wing, positive up"),
    SchedulingSignal("theta", "rad", "pitch of the wing, positive nose-up"),
)}
"""Every candidate scheduling signal (and input), by name."""

PAPER_REFERENCE = Reference()
"""The paper's section (b, u_inf of the Kuessner time scale) when no reference is given."""

PAPER_SIGNAL = "z_K(theta_svg)"
"""The paper's scheduling signal and input (Eq. 18)."""

SVG_SIGNALS: tuple[str, ...] = ("z_K(theta_svg)", "theta_svg", "theta_svg^2", "sin(theta_svg)", "|theta_svg'|")
"""The candidates that need only the SVG angle (a clamped wing has no h, theta)."""


@dataclass(frozen=True)
class SvgRecord:
    """The measured signals of one SVG case: t (s, strictly increasing), y (n_t, n_y) = residual [dC_L, dC_M],
    theta_svg (rad), and optionally theta_svg_dot (rad/s; default ``numpy.gradient``), h (m), theta (rad)."""

    t: np.ndarray
    y: np.ndarray
    theta_svg: np.ndarray
    theta_svg_dot: np.ndarray | None = None
    h: np.ndarray | None = None
    theta: np.ndarray | None = None


def scheduling_signal(name: str, record: SvgRecord, *, ref: Reference = PAPER_REFERENCE,
                      kuessner: IndicialFunction = KUESSNER_SEARS_SPARKS) -> np.ndarray:
    """The candidate ``name`` (``SCHEDULING_SIGNALS``) on the record's samples, in its unit; ValueError for an
    unknown name or a signal the record does not have (h, theta of a clamped wing)."""
    t = np.asarray(record.t, dtype=float)
    th = np.asarray(record.theta_svg, dtype=float)
    if name == "z_K(theta_svg)":
        return np.asarray(kuessner_filter(t - t[0], th, ref, fn=kuessner)[0], dtype=float)
    if name == "theta_svg":
        return th.copy()
    if name == "theta_svg^2":
        return th**2
    if name == "sin(theta_svg)":
        return np.sin(th)
    if name == "|theta_svg'|":
        rate = np.gradient(th, t) if record.theta_svg_dot is None else np.asarray(record.theta_svg_dot, float)
        return np.abs(rate)
    if name in ("h", "theta"):
        value = getattr(record, name)
        if value is None:
            raise ValueError(f"scheduling signal {name!r} needs the wing's {name}, which this record lacks")
        return np.asarray(value, dtype=float).copy()
    raise ValueError(f"unknown scheduling signal {name!r}; candidates: {', '.join(SCHEDULING_SIGNALS)}")


def available_signals(records: Sequence[SvgRecord]) -> tuple[str, ...]:
    """The candidates every record can provide (all of them when heave and pitch are measured)."""
    extra = tuple(n for n in ("h", "theta") if all(getattr(r, n) is not None for r in records))
    return SVG_SIGNALS + extra


def library_cases(records: Sequence[SvgRecord], signals: Sequence[str], input_name: str = PAPER_SIGNAL, *,
                  ref: Reference = PAPER_REFERENCE, kuessner: IndicialFunction = KUESSNER_SEARS_SPARKS,
                  decimate: int = 1) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
    """Fit cases (t, P (n_t, n_signals), u (n_t,), y (n_t, n_y)) of ``ident.lpv_select``: the candidate
    signals and the input computed on each record's full grid (filters need it), then every ``decimate``-th
    sample kept; t from 0."""
    out = []
    for r in records:
        P = np.column_stack([scheduling_signal(s, r, ref=ref, kuessner=kuessner) for s in signals]) if signals \
            else np.zeros((len(r.t), 0))
        u = scheduling_signal(input_name, r, ref=ref, kuessner=kuessner)
        t = np.asarray(r.t, dtype=float)
        y = np.asarray(r.y, dtype=float)
        y = y[:, None] if y.ndim == 1 else y
        k = slice(None, None, decimate)
        out.append(((t - t[0])[k], P[k], u[k], y[k]))
    return out
