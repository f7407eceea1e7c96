"""End to end (issue 26): through `svgpipe run`, the gust model file says how sure it is and was admissible.

Ground truth: paper-eq14 with Fluent warts and noise 5e-4 (the demo's data), the integral formulation (whose
coefficients carry no differentiation bias, README): exact support, 95 % intervals covering the truth."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from svgpipe.models.gust_file import coefficients_over, gust_model_from_dict
from svgpipe.synth.paper_models import paper_eq14_model
from tests.test_end_to_end import gust_run


@pytest.mark.slow
def test_eq14_noisy_integral_form_intervals_cover_the_truth_and_grid_records_inadmissible(tmp_path: Path) -> None:
    run = gust_run(tmp_path, "paper-eq14", [], "library: {formulation: integral}\n", noise=5e-4, warts=True,
                   dt=2e-3)
    raw = json.loads((run / "models" / "gust_min_aic.json").read_text())
    model = gust_model_from_dict(raw)
    truth = coefficients_over(paper_eq14_model(), model.model.terms)
    np.testing.assert_array_equal(model.model.coefficients != 0, truth != 0)
    unc = model.uncertainty
    lo, hi = np.asarray(unc["lower"]), np.asarray(unc["upper"])
    assert ((lo <= truth) & (truth <= hi))[truth != 0].all()
    assert (np.asarray(unc["inclusion"])[truth != 0] > 0.5).all() and len(unc["bags"]) == 100
    adm = raw["metadata"]["admissibility"]
    assert adm["growth_rate"] <= adm["max_growth_rate"] and adm["fastest_pole"] <= adm["max_pole_rate"]
    assert adm["nyquist_rate"] == pytest.approx(np.pi / 2e-3)
    assert all(1.0 <= c < 100.0 for c in adm["column_condition"].values())
    scores = pd.read_parquet(run / "artifacts" / "sindy-grid" / "scores.parquet")
    assert (scores["reason"] == "rhp-pole").any()  # load feedback with growing loads is in the grid, not selected
    assert np.isposinf(scores.loc[scores["reason"] != "", "mean_aic_hat"]).all()
    text = (run / "models" / "gust_min_aic.txt").read_text()
    assert "+-" in text and "condition of the equilibrated selected columns" in text


HOLDOUT = ["gust_k0p6_pos", "gust_k1p5_neg"]


def _default_run(tmp_path: Path, truth: str, **synth: Any) -> Path:
    """``truth`` synthesized on 8 gust cases (k = 0.1 ... 2 alternating in sign, Fluent warts, 1 ms) through `svgpipe
    run` with the default settings (the default grid), 2 cases held out."""
    import textwrap

    from svgpipe.config import load_config
    from svgpipe.pipeline.progress import Reporter
    from svgpipe.pipeline.runner import Runner
    from svgpipe.synth.generate import synthesize
    from tests.test_accuracy_integral import small_design
    from tests.test_end_to_end import ROOT

    synthesize(truth, tmp_path / "data", warts=True, dt=1e-3, design=small_design(), **synth)
    columns = json.loads((tmp_path / "data" / "truth.json").read_text())["ingest"]
    (tmp_path / "cfg.yaml").write_text(textwrap.dedent(f"""\
        pipeline: {ROOT / "pipelines" / "gust.yaml"}
        data: {tmp_path / "data"}
        output: {tmp_path / "run"}
        ingest: {json.dumps(columns)}
        steady: {{source: steady-case}}
        sindy-grid: {{holdout: {json.dumps(HOLDOUT)}}}
        """))
    Runner(load_config(tmp_path / "cfg.yaml"), Reporter(quiet=True)).run()
    return tmp_path / "run"


@pytest.mark.slow
def test_the_default_settings_recover_eq14_where_the_derivative_form_added_terms(tmp_path: Path) -> None:
    """The default (integral form, Savitzky-Golay, bic-eff, parsimony one-se-feedback; the default grid) through
    `svgpipe run` on paper-eq14 with warts and noise 5e-4, seed 1, 8 gust cases (2 held out): Eq. 14's exact
    support within 2 % (measured 0.16 %), admissible. The derivative form (the default before issue 26) selects 4
    extra terms on these data (u_g'/u_inf, z_W'(h'/b) in dC_L'; h''/b, u_g'/u_inf in dC_M'; bench/parsimony_study.py).
    """
    from tests.test_end_to_end import assert_eq14

    run = _default_run(tmp_path, "paper-eq14", noise=5e-4, seed=1)
    assert json.loads((run / "artifacts" / "library" / "library.json").read_text())["formulation"] == "integral"
    raw = json.loads((run / "models" / "gust_min_aic.json").read_text())
    assert_eq14(raw, rtol=0.02)
    note = raw["metadata"]["parsimony"]  # the minimum has no load feedback: it is the pick
    assert note["rule"] == "one-se-feedback" and note["picked_criterion"] == note["min_criterion"]
    adm = raw["metadata"]["admissibility"]
    assert adm["growth_rate"] <= adm["max_growth_rate"] and adm["fastest_pole"] <= adm["max_pole_rate"]


OUTSIDE = {"dCL": {"h_ddot_b": -0.0992, "zW_dot_hdot_b": -1.5, "zK_dot_ug_uinf": 6.21},
           "dCM": {"theta_dot": -0.02, "zW_dot_hdot_b": -0.0485, "zK_dot_ug_uinf": 1.64}}


@pytest.mark.slow
def test_a_load_feedback_must_earn_its_place_on_a_truth_outside_the_library(tmp_path: Path) -> None:
    """A clean free-wing truth outside the library (3 terms per equation, a 3-term Wagner and the 3-term Kuessner
    function; the library has Jones' and Sears-Sparks' 2-term ones), default settings: the lowest criterion
    (parsimony min) takes dC_M into dC_L' and dC_L, dC_M into dC_M' (they stand in for the indicial lag the library
    lacks; held-out NRMSE 1.9 %, bench/parsimony_study.py); one-se-feedback, the default, keeps none of them, misses
    none of the truth's terms and predicts the held-out gusts as well (measured 1.8 %)."""
    from svgpipe.ident.sindy.library import library_terms
    from svgpipe.models.gust_file import GustModelFile, gust_model_to_dict
    from svgpipe.physics.indicial import KUESSNER_3TERM, IndicialFunction
    from svgpipe.physics.rom_types import GustModel

    terms = tuple(library_terms())
    coef = np.array([[OUTSIDE[s].get(t, 0.0) for t in terms] for s in ("dCL", "dCM")])
    wagner = IndicialFunction("wagner_3term", (0.2, 0.2, 0.1), (0.03, 0.25, 1.5))  # phi(0+) = 1/2
    truth = tmp_path / "truth.json"
    truth.write_text(json.dumps(gust_model_to_dict(GustModelFile(GustModel(terms, coef), wagner=wagner,
                                                                 kuessner=KUESSNER_3TERM, mode="free"))))
    run = _default_run(tmp_path, str(truth))
    raw = json.loads((run / "models" / "gust_min_aic.json").read_text())
    found = {s: {t for t, c in zip(raw["terms"], raw["coefficients"][i], strict=True) if c}
             for i, s in enumerate(raw["states"])}
    for state, true_terms in OUTSIDE.items():
        assert set(true_terms) <= found[state], (state, found[state])
        assert not found[state] & {"dCL", "dCM"}, (state, found[state])
    note = raw["metadata"]["parsimony"]
    assert note["rule"] == "one-se-feedback" and note["picked_criterion"] > note["min_criterion"]  # not the minimum
    held = [max(v["dCL"], v["dCM"]) for v in raw["metadata"]["per_case_nrmse"].values() if v["held_out"]]
    assert len(held) == 2 and max(held) < 0.025
