"""Controllers from settings and loaded model files (what :func:`svgpipe.control.load_controller`
and the ``control`` stage call)."""

from __future__ import annotations

from typing import Any

from svgpipe.control.baselines import OnOffController, OpenLoopController
from svgpipe.control.mpc import MpcController
from svgpipe.control.svg import SvgSubsystem
from svgpipe.models.controller_file import ControllerSettings
from svgpipe.models.gust_file import GustModelFile
from svgpipe.models.lpv_file import LpvModelFile


def svg_subsystem(lpv: LpvModelFile) -> SvgSubsystem:
    """The SVG subsystem of an LPV model file (its scheduling filter and reference define p)."""
    return SvgSubsystem(lpv.model, lpv.scheduling.filter, lpv.reference)


def build_controller(kind: str, settings: ControllerSettings, gust: GustModelFile, lpv: LpvModelFile) -> Any:
    """``mpc`` (designed on ``gust`` + ``lpv``), ``on-off`` or ``open-loop``."""
    if kind == "mpc":
        return MpcController(gust, svg_subsystem(lpv), settings)
    if kind == "on-off":
        return OnOffController(settings, gust.reference.u_inf)
    if kind == "open-loop":
        return OpenLoopController(settings, gust.reference.u_inf)
    raise ValueError(f"unknown controller kind {kind!r}")
