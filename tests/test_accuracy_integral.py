"""The integral formulation through the pipeline: the library writes the running integrals and the dC
targets, sindy-grid reads them from library.json, and the paper's Eq. 14 comes back (clean data, warts)."""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import pandas as pd
import pytest

from svgpipe.config import load_config
from svgpipe.pipeline.progress import Reporter
from svgpipe.pipeline.runner import Runner
from svgpipe.synth.design import Design, eight_case_design
from svgpipe.synth.generate import synthesize

ROOT = Path(__file__).resolve().parents[1]
EQ14 = {"dCL": {"h_ddot_b": -0.0992, "zK_dot_ug_uinf": 6.21}, "dCM": {"zW_dot_hdot_b": -0.0485, "zK_dot_ug_uinf": 1.64}}


def small_design() -> Design:
    return eight_case_design("small")


@pytest.mark.slow
def test_integral_formulation_through_the_pipeline_gives_eq14(tmp_path: Path) -> None:
    synthesize("paper-eq14", tmp_path / "data", warts=True, dt=2e-3, design=small_design())
    (tmp_path / "cfg.yaml").write_text(textwrap.dedent(f"""\
        pipeline: {ROOT / "pipelines" / "gust.yaml"}
        data: {tmp_path / "data"}
        output: {tmp_path / "run"}
        ingest:
          columns: {{CL: cl, CM: cm, h: heave, theta: pitch, theta_svg: svg-angle}}
          units: {{h: m, theta: rad, theta_svg: deg}}
        steady: {{source: steady-case}}
        library: {{formulation: integral}}
        sindy-grid:
          threshold: {{logspace: [-4, 1, 26]}}
          alpha: {{logspace: [-8, 0, 9]}}
        """))
    Runner(load_config(tmp_path / "cfg.yaml"), Reporter(quiet=True)).run()
    run = tmp_path / "run"
    library = json.loads((run / "artifacts" / "library" / "library.json").read_text())
    assert library["formulation"] == "integral" and library["targets"] == ["dCL", "dCM"]
    assert library["columns"] == [f"int:{t}" for t in library["terms"]]
    features = pd.read_parquet(run / "artifacts" / "library" / "features.parquet")
    first = features.groupby("case_id").head(1)
    assert (first[library["columns"]] == 0).all().all()  # integrals from rest at each case's start
    model = json.loads((run / "models" / "gust_min_aic.json").read_text())
    for i, state in enumerate(model["states"]):
        found = {t: c for t, c in zip(model["terms"], model["coefficients"][i], strict=True) if c != 0}
        assert set(found) == set(EQ14[state]), (state, found)
        for term, value in EQ14[state].items():
            assert found[term] == pytest.approx(value, rel=0.005), (state, term)
