"""``library.indicial: fit`` end to end through ``svgpipe run``'s runner: a clamped wing whose Kuessner function is
a 3-term one outside the library (not Sears-Sparks, not KUESSNER_3TERM, not the fit's start), steady lift slope
2 pi x 0.98, Fluent warts: the fitted model's z_K' coefficient is the steady gain within 1 %, its support the
truth's, the held-out gusts predicted to < 0.3 % NRMSE."""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import numpy as np
import pytest

from svgpipe.config import load_config
from svgpipe.models.gust_file import GustModelFile, gust_model_to_dict
from svgpipe.physics.indicial import IndicialFunction
from svgpipe.physics.rom_types import GustModel
from svgpipe.pipeline.progress import Reporter
from svgpipe.pipeline.runner import Runner
from svgpipe.synth.generate import synthesize

ROOT = Path(__file__).resolve().parent.parent
K_OUTSIDE = IndicialFunction("k_outside", (0.30, 0.42, 0.28), (0.035, 0.22, 1.6))
GAIN = 0.98 * 2 * np.pi
HOLDOUT = ["gust_k0p2_neg", "gust_k0p8_pos"]


@pytest.fixture(scope="module")
def clamped_fit(tmp_path_factory: pytest.TempPathFactory) -> dict:
    tmp = tmp_path_factory.mktemp("clamped-outside")
    gm = GustModelFile(GustModel(("zK_dot_ug_uinf",), np.array([[GAIN], [GAIN / 4]])), kuessner=K_OUTSIDE,
                       mode="clamped")
    (tmp / "truth.json").write_text(json.dumps(gust_model_to_dict(gm)))
    synthesize(tmp / "truth.json", tmp / "data", warts=True, structure="clamped")
    truth = json.loads((tmp / "data" / "truth.json").read_text())
    (tmp / "config.yaml").write_text(textwrap.dedent(f"""\
        pipeline: {ROOT / "pipelines" / "gust.yaml"}
        data: {tmp / "data"}
        output: {tmp / "run"}
        ingest: {{columns: {json.dumps(truth["ingest"]["columns"])}, units: {json.dumps(truth["ingest"]["units"])}}}
        steady: {{source: steady-case}}
        structure: clamped
        library: {{indicial: fit}}
        sindy-grid:
          threshold: {{logspace: [-4, 1, 11]}}
          alpha: {{logspace: [-8, 0, 5]}}
          holdout: {json.dumps(HOLDOUT)}
        """))
    cfg = load_config(tmp / "config.yaml")
    Runner(cfg, Reporter(quiet=True)).run(until="sindy-grid")
    model = json.loads((cfg.output_dir / "models" / "gust_min_aic.json").read_text())
    stages = json.loads((cfg.output_dir / "manifest.json").read_text())["stages"]
    return {"model": model, "note": stages["sindy-grid"]["notes"]["indicial_fit"]}


@pytest.mark.slow
def test_clamped_outside_kuessner_steady_gain_within_one_percent(clamped_fit) -> None:
    model, note = clamped_fit["model"], clamped_fit["note"]
    coef = {s: {t: c for t, c in zip(model["terms"], row, strict=True) if c != 0.0}
            for s, row in zip(model["states"], model["coefficients"], strict=True)}
    assert set(coef["dCL"]) == {"zK_dot_ug_uinf"} and set(coef["dCM"]) == {"zK_dot_ug_uinf"}, coef
    assert coef["dCL"]["zK_dot_ug_uinf"] == pytest.approx(GAIN, rel=0.01)
    assert coef["dCM"]["zK_dot_ug_uinf"] == pytest.approx(GAIN / 4, rel=0.01)
    k = model["indicial"]["kuessner"]
    psi = IndicialFunction("fitted", tuple(k["amplitudes"]), tuple(k["rates"]))
    assert psi(1e9) == pytest.approx(1.0) and psi.phi0 == pytest.approx(0.0, abs=1e-12)  # psi(inf) = 1, psi(0) = 0
    s = np.linspace(0.0, 40.0, 401)
    assert np.abs(psi(s) - K_OUTSIDE(s)).max() < 0.01
    lo, hi = note["rate_bounds"]
    assert all(lo <= r <= hi for r in k["rates"])
    assert note["jacobian"] == "exact" and note["settled"] and len(note["rounds"]) == 1
    errors = model["metadata"]["per_case_nrmse"]
    assert max(max(errors[c]["dCL"], errors[c]["dCM"]) for c in HOLDOUT) < 3e-3
