"""Stage differentiate with method auto: every candidate scored by the model-selection criterion on the gust
cases, the lowest chosen and applied, the choice and the scores in differentiate.json and the manifest."""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from pydantic import ValidationError

from svgpipe.config import load_config
from svgpipe.ident.signals.derivatives import parse_method
from svgpipe.pipeline.progress import Reporter
from svgpipe.pipeline.runner import Runner
from svgpipe.stages.differentiate import DifferentiateParams, differentiate_case
from svgpipe.synth.generate import synthesize

# the whole module on one worker (make test uses --dist loadgroup), so that its session fixtures are built once
pytestmark = pytest.mark.xdist_group("stages-differentiate_auto")

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def auto_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    tmp = tmp_path_factory.mktemp("auto")
    synthesize("paper-eq14", tmp / "data", design="reduced", noise=5e-4, dt=2e-3)
    (tmp / "cfg.yaml").write_text(textwrap.dedent(f"""\
        pipeline: {ROOT / "pipelines" / "gust.yaml"}
        data: {tmp / "data"}
        output: {tmp / "run"}
        ingest:
          columns: {{CL: cl, CM: cm, h: heave, theta: pitch, theta_svg: svg-angle}}
          units: {{h: m, theta: rad, theta_svg: deg}}
        steady: {{source: steady-case}}
        differentiate:
          method: auto
          auto:
            candidates:
              - {{method: finite-difference}}
              - {{method: savitzky-golay, window: 7, order: 3}}
              - {{method: savitzky-golay, window: 41, order: 3}}
            threshold: [0.001, 0.01, 0.1, 1.0]
            folds: 1                    # the reduced design has 2 gust cases
            formulation: derivative     # (the default is integral) the loads are differentiated too
        """))
    Runner(load_config(tmp / "cfg.yaml"), Reporter(quiet=True)).run(until="differentiate")
    return tmp / "run"


def test_auto_records_every_candidate_and_applies_the_best(auto_run: Path) -> None:
    record = json.loads((auto_run / "artifacts" / "differentiate" / "differentiate.json").read_text())
    auto = record["auto"]
    scored = [c for c in auto["candidates"]]
    names = [c["describe"] for c in scored] + list(auto["pruned"])
    assert sorted(names) == sorted(["finite-difference()", "savitzky-golay(order=3, window=7)",
                                    "savitzky-golay(order=3, window=41)"])
    assert all(np.isfinite(c["score"]) for c in scored) and len(scored) >= 2
    best = min(scored, key=lambda c: c["score"])
    assert auto["chosen"] == best["describe"] == record["first_derivative"]
    assert [c["chosen"] for c in scored].count(True) == 1 and best["delta_score"] == 0.0
    assert {"dCL", "dCM", "h", "theta"} <= set(auto["noise"])  # the derivative form differentiates loads too
    assert auto["noise"]["dCL"]["sigma"] == pytest.approx(5e-4, rel=0.2)  # the synthetic noise
    assert auto["formulation"] == "derivative" and auto["criterion"] == "bic-eff"
    manifest = json.loads((auto_run / "manifest.json").read_text())["stages"]["differentiate"]["notes"]
    assert manifest["derivative_method"] == auto["chosen"]
    assert manifest["derivative_choice"] == {c["describe"]: c["score"] for c in scored}
    # the table is differentiated with the chosen method
    table = pd.read_parquet(auto_run / "artifacts" / "differentiate" / "derivatives.parquet")
    deltas = pd.read_parquet(auto_run / "artifacts" / "steady" / "deltas.parquet")
    cid = "gust_k0p4_pos"
    method = parse_method(auto["chosen_method"], auto["chosen_params"])
    expected = differentiate_case(deltas[deltas["case_id"] == cid].sort_values("t"), method)
    got = table[table["case_id"] == cid].sort_values("t")
    np.testing.assert_allclose(got["dCL_dot"].to_numpy(), expected["dCL_dot"].to_numpy())


def test_auto_settings_are_validated() -> None:
    with pytest.raises(ValidationError, match="auto"):
        DifferentiateParams(method="auto", window=7)
    with pytest.raises(ValidationError, match="candidate"):
        DifferentiateParams(method="auto", auto={"candidates": [{"method": "auto"}]})
    with pytest.raises(ValidationError):
        DifferentiateParams(method="auto", auto={"candidates": [{"method": "savitzky-golay", "window": 4}]})
    with pytest.raises(ValidationError):
        DifferentiateParams(method="auto", auto={"alpha": []})
    assert DifferentiateParams(method="auto").auto.formulation == "integral"  # the library's default


def test_auto_passes_over_a_method_whose_models_are_all_inadmissible(auto_run: Path, tmp_path: Path,
                                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    """auto scores its candidates with sindy-grid's admissibility check (ident.sindy.admissibility): the models of a
    method whose every model has an inadmissible pole are scored as diverged, the method is passed over with a
    warning naming it and why, and the next best is chosen. Every finite-difference model is made inadmissible here
    (the pole check answers rhp-pole while that method's library is scored); the others are checked as usual."""
    import svgpipe.stages.differentiate as stage
    from svgpipe.ident.sindy.simulator import CoupledRomSimulator

    current: dict[str, str] = {}
    real_case, real_check = stage.differentiate_case, CoupledRomSimulator.inadmissible
    seen_dt: list[float] = []

    def case(frame, method):  # noqa: ANN001, ANN202
        current["method"] = method.name
        return real_case(frame, method)

    def check(self, coefficients):  # noqa: ANN001, ANN202
        seen_dt.append(self.rom_kwargs.get("admissibility_dt"))
        out = real_check(self, coefficients)
        return out * 0 + 1 if current.get("method") == "finite-difference" else out

    monkeypatch.setattr(stage, "differentiate_case", case)
    monkeypatch.setattr(CoupledRomSimulator, "inadmissible", check)
    cfg = (auto_run.parent / "cfg.yaml").read_text().replace(str(auto_run), str(tmp_path / "run"))
    assert "    folds: 1" in cfg
    (tmp_path / "cfg.yaml").write_text(cfg.replace("    folds: 1", "    folds: 1\n    prune_by_noise: false"))
    Runner(load_config(tmp_path / "cfg.yaml"), Reporter(quiet=True)).run(until="differentiate")
    assert seen_dt and all(d == pytest.approx(2e-3) for d in seen_dt)  # the check is on, at the data's dt
    record = json.loads((tmp_path / "run" / "artifacts" / "differentiate" / "differentiate.json").read_text())
    by_name = {c["method"]: c for c in record["auto"]["candidates"]}
    assert by_name["finite-difference"]["score"] is None
    assert "not admitted" in by_name["finite-difference"]["error"] and "rhp-pole" in by_name["finite-difference"][
        "error"]
    assert record["auto"]["chosen_method"] == "savitzky-golay"
    manifest = json.loads((tmp_path / "run" / "manifest.json").read_text())["stages"]["differentiate"]
    warned = [w for w in manifest["warnings"] if "finite-difference() passed over" in w]
    assert len(warned) == 1 and "rhp-pole" in warned[0]


def test_auto_scores_every_candidate_with_the_criterion_it_names(auto_run: Path, tmp_path: Path,
                                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    """Module docstring: "the candidate with the lowest mean ``auto.criterion`` wins". With a criterion that is
    neither the stage's default (bic-eff) nor the grid function's (eq11), every candidate's grid is scored with it,
    and the scores differentiate.json records are those grids' best mean criteria (blind mutant set 2 no. 29: the
    criterion not passed on, so sindy_grid's eq11 scored while the record said bic-eff, passed every test)."""
    import svgpipe.ident.sindy.selection as selection

    real_grid, real_best = selection.sindy_grid, selection.best_point
    criteria: list[str | None] = []
    scores: list[float] = []

    def grid(*args, **kwargs):  # noqa: ANN002, ANN003, ANN202
        criteria.append(kwargs.get("criterion"))
        out = real_grid(*args, **kwargs)
        scores.append(float(real_best(out.summary)["mean_aic_hat"]))
        return out

    monkeypatch.setattr(selection, "sindy_grid", grid)
    recorded = {}
    for name in ("aic-eff", "eq11"):
        criteria.clear()
        scores.clear()
        run = tmp_path / name
        cfg = (auto_run.parent / "cfg.yaml").read_text().replace(str(auto_run), str(run / "run"))
        assert "    folds: 1" in cfg
        run.mkdir()
        (run / "cfg.yaml").write_text(cfg.replace("    folds: 1", f"    folds: 1\n    criterion: {name}"))
        Runner(load_config(run / "cfg.yaml"), Reporter(quiet=True)).run(until="differentiate")
        record = json.loads((run / "run" / "artifacts" / "differentiate" / "differentiate.json").read_text())
        assert record["auto"]["criterion"] == name
        scored = {c["describe"]: c["score"] for c in record["auto"]["candidates"] if c["score"] is not None}
        assert len(scored) >= 2 and criteria == [name] * len(criteria)
        assert sorted(scored.values()) == pytest.approx(sorted(scores), rel=1e-12)
        recorded[name] = scored
    # metamorphic: the criterion named is the one scored, so the scores move with it (eq11's weight is 2 per
    # sample, the effective-sample criteria's the effective sample counts)
    same = set(recorded["aic-eff"]) & set(recorded["eq11"])
    assert same and all(recorded["aic-eff"][m] != pytest.approx(recorded["eq11"][m], rel=1e-6) for m in same)
