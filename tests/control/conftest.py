"""Shared fixtures of the control tests: models identified ONCE per session from `svgpipe synth paper-eq14
--design reduced` (a small STLSQ grid), the dataset's truth as the closed-loop plant.

Tests that use them are in the xdist group "control", so that one worker identifies the models once."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pytest

from svgpipe.config import load_config
from svgpipe.control.build import svg_subsystem
from svgpipe.control.plant import CoupledPlant
from svgpipe.control.svg import SvgSubsystem
from svgpipe.models.controller_file import ControllerSettings
from svgpipe.models.gust_file import GustModelFile, load_gust_model
from svgpipe.models.lpv_file import load_lpv_model
from svgpipe.pipeline.progress import Reporter
from svgpipe.pipeline.runner import Runner
from svgpipe.synth.generate import TurbulenceRecords, synthesize
from svgpipe.synth.truth import SVG_SCHEDULING_FILTER, resolve_truth

IDENTIFY = """\
pipeline: gust-svg-control
data: data
output: run
ingest:
  columns: {CL: cl, CM: cm, h: heave, theta: pitch, theta_svg: svg-angle}
  units: {h: m, theta: rad, theta_svg: deg}
steady: {source: steady-case}
sindy-grid:
  folds: 1
  eval_fraction: 0.4
  threshold: {logspace: [-3, 1, 5]}
  alpha: {values: [1.0e-6]}
lti: {max_order: 2}
lpv: {states: 2, sweep: [2]}
"""


@dataclass(frozen=True)
class Identified:
    """The identified models (design), the truth (plant) and the folders they came from."""

    folder: Path
    gust: GustModelFile
    svg: SvgSubsystem
    truth_gust: GustModelFile
    truth_svg: SvgSubsystem

    def plant(self, dt: float = 1e-3) -> CoupledPlant:
        return CoupledPlant(self.truth_gust, self.truth_svg, dt)


@pytest.fixture(scope="session")
def identified(tmp_path_factory: pytest.TempPathFactory) -> Identified:
    folder = tmp_path_factory.mktemp("control_identified")
    # with two held-out records of moderate von Karman turbulence (turbulence.csv; the identification reads cases.csv)
    synthesize("paper-eq14", folder / "data", design="reduced",
               turbulence=TurbulenceRecords("von-karman", "moderate", duration=12.0, records=2))
    (folder / "config.yaml").write_text(IDENTIFY)
    Runner(load_config(folder / "config.yaml"), Reporter(quiet=True)).run(until="lpv")
    models = folder / "run" / "models"
    truth = resolve_truth(folder / "data" / "truth.json")
    return Identified(folder, load_gust_model(models / "gust_min_aic.json"),
                      svg_subsystem(load_lpv_model(models / "svg_lpv_min_aic.json")),
                      truth.gust_model, SvgSubsystem(truth.lpv, SVG_SCHEDULING_FILTER, truth.reference))


@pytest.fixture(scope="session")
def settings() -> ControllerSettings:
    return ControllerSettings()
