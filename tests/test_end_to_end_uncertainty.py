"""End to end (issue 26): through `svgpipe run`, the gust model file says how sure it is and was admissible.

Ground truth: paper-eq14 with Fluent warts and noise 5e-4 (the demo's data), the integral formulation (whose
coefficients carry no differentiation bias, README): exact support, 95 % intervals covering the truth."""

from __future__ import annotations

import json
from pathlib import Path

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


@pytest.mark.slow
def test_the_default_settings_recover_eq14_where_the_derivative_form_added_terms(tmp_path: Path) -> None:
    """The default (integral form, Savitzky-Golay, bic-eff, parsimony min; the default grid) through `svgpipe run` on
    paper-eq14 with warts and noise 5e-4, seed 1, 8 gust cases (2 held out): Eq. 14's exact support within 2 %
    (measured 0.16 %), admissible. The derivative form (the default before issue 26) selects 4 extra terms on these
    data (u_g'/u_inf, z_W'(h'/b) in dC_L'; h''/b, u_g'/u_inf in dC_M'; bench/parsimony_study.py)."""
    import textwrap

    from svgpipe.config import load_config
    from svgpipe.pipeline.progress import Reporter
    from svgpipe.pipeline.runner import Runner
    from svgpipe.synth.generate import synthesize
    from tests.test_accuracy_integral import small_design
    from tests.test_end_to_end import ROOT, assert_eq14

    synthesize("paper-eq14", tmp_path / "data", warts=True, noise=5e-4, seed=1, dt=1e-3, design=small_design())
    (tmp_path / "cfg.yaml").write_text(textwrap.dedent(f"""\
        pipeline: {ROOT / "pipelines" / "gust.yaml"}
        data: {tmp_path / "data"}
        output: {tmp_path / "run"}
        ingest:
          columns: {{CL: cl, CM: cm, h: heave, theta: pitch, theta_svg: svg-angle}}
          units: {{h: m, theta: rad, theta_svg: deg}}
        steady: {{source: steady-case}}
        sindy-grid: {{holdout: [gust_k0p6_pos, gust_k1p5_neg]}}
        """))
    Runner(load_config(tmp_path / "cfg.yaml"), Reporter(quiet=True)).run()
    run = tmp_path / "run"
    assert json.loads((run / "artifacts" / "library" / "library.json").read_text())["formulation"] == "integral"
    raw = json.loads((run / "models" / "gust_min_aic.json").read_text())
    assert_eq14(raw, rtol=0.02)
    assert "parsimony" not in raw["metadata"]  # min: the lowest mean criterion
    adm = raw["metadata"]["admissibility"]
    assert adm["growth_rate"] <= adm["max_growth_rate"] and adm["fastest_pole"] <= adm["max_pole_rate"]
