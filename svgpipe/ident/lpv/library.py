"""The scheduling library: candidate scheduling signals p_i (and inputs u) of the LPV model, built from what is
measured in an SVG case (the paper's future work: "different candidates for the LPV scheduling parameter
resemble the candidate library within SINDYc").

Measured signals (SI, as ingest writes them): t (s), theta_SVG (rad) and its rate (rad/s), the wing's heave h
(m, positive up) and pitch theta (rad, positive nose-up). The candidates, each with its unit, are those of
``physics.svg_coupling`` (defined there so that a loaded model file and the coupled simulations can compute them
too; re-exported here): z_K(theta_svg) (rad, the paper's p and u), theta_svg (rad), theta_svg^2 (rad^2),
sin(theta_svg) (1), |theta_svg'| (rad/s), h (m), theta (rad).

Pure functions on arrays; the Kuessner filter is ``physics.indicial.kuessner_filter`` (exact for a
piecewise-linear angle), the same as the ``residuals`` stage uses for the paper's p.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import fields, replace

import numpy as np

from svgpipe.physics.indicial import KUESSNER_SEARS_SPARKS, IndicialFunction
from svgpipe.physics.reference import Reference
from svgpipe.physics.svg_coupling import (
    MOTION_SIGNALS,
    PAPER_REFERENCE,
    PAPER_SIGNAL,
    SCHEDULING_SIGNALS,
    SchedulingSignal,
    SvgRecord,
    scheduling_inputs,
    scheduling_signal,
)

__all__ = ["MOTION_SIGNALS", "PAPER_REFERENCE", "PAPER_SIGNAL", "SCHEDULING_SIGNALS", "SVG_SIGNALS",
           "SchedulingSignal", "SvgRecord", "available_signals", "library_cases", "scheduling_inputs",
           "shippable", "scheduling_signal"]

SVG_SIGNALS: tuple[str, ...] = ("z_K(theta_svg)", "theta_svg", "theta_svg^2", "sin(theta_svg)", "|theta_svg'|")
"""The candidates that need only the SVG angle (a clamped wing has no h, theta)."""


def available_signals(records: Sequence[SvgRecord]) -> tuple[str, ...]:
    """The candidates every record can provide (all of them when heave and pitch are measured)."""
    extra = tuple(n for n in MOTION_SIGNALS if all(getattr(r, n) is not None for r in records))
    return SVG_SIGNALS + extra


def library_cases(records: Sequence[SvgRecord], signals: Sequence[str], input_name: str = PAPER_SIGNAL, *,
                  ref: Reference = PAPER_REFERENCE, kuessner: IndicialFunction = KUESSNER_SEARS_SPARKS,
                  decimate: int = 1) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
    """Fit cases (t, P (n_t, n_signals), u (n_t,), y (n_t, n_y)) of ``ident.lpv.select``: the candidate
    signals and the input computed on each record's full grid (filters need it), then every ``decimate``-th
    sample kept; t from 0."""
    out = []
    for r in records:
        P, u = scheduling_inputs(signals, input_name, r, ref=ref, kuessner=kuessner)
        t = np.asarray(r.t, dtype=float)
        y = np.asarray(r.y, dtype=float)
        y = y[:, None] if y.ndim == 1 else y
        k = slice(None, None, decimate)
        out.append(((t - t[0])[k], P[k], u[k], y[k]))
    return out


def _laid_out(x: np.ndarray | None) -> np.ndarray | None:
    if x is None or x.ndim < 2:
        return None if x is None else np.ascontiguousarray(x)
    return np.asfortranarray(x) if x.strides[0] < x.strides[-1] else np.ascontiguousarray(x)


def shippable(records: Sequence[SvgRecord]) -> list[SvgRecord]:
    """The records with every array contiguous in its own memory order (a column-major view of a DataFrame's
    block, as the stage's residual loads, becomes a Fortran-ordered copy), to send to another process: pickling
    makes a non-contiguous view row-major, and numpy's reductions then sum in another order (last-bit
    differences that a fit amplifies to 1e-12); with the order kept, a fit there is the fit here, bit for bit."""
    return [replace(r, **{f.name: _laid_out(getattr(r, f.name)) for f in fields(r)
                          if isinstance(getattr(r, f.name), np.ndarray)}) for r in records]
