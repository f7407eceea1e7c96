"""The lazy stage registry: built-in stages are declared without importing their modules, a stage's module is
imported when its params or function are first needed, and each module's ``@stage`` must match its declaration."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from svgpipe.config import load_config
from svgpipe.errors import InputError
from svgpipe.pipeline.registry import REGISTRY, Params, declare, stage

ROOT = Path(__file__).resolve().parents[2]
STAGE_MODULES = ("ingest", "steady", "differentiate", "library", "sindy_grid", "residuals", "lti", "lpv", "control",
                 "export", "report")


def _in_subprocess(code: str, cwd: Path) -> dict:
    """Run ``code`` in a fresh interpreter with this checkout's svgpipe; it prints one JSON line last."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, env=env,
                          cwd=cwd)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.splitlines()[-1])


def _demo_config(tmp_path: Path, lpv_section: str = "") -> Path:
    text = (ROOT / "configs" / "demo.yaml").read_text()
    text = text.replace("data: ../data/demo", f"data: {ROOT / 'data' / 'demo'}")
    text = text.replace("output: ../runs/demo", f"output: {tmp_path / 'run'}")
    text = text.replace("executor: processes:2", "executor: local")
    path = tmp_path / "demo.yaml"
    path.write_text(text + lpv_section)
    return path


def test_importing_the_stages_package_imports_no_stage_module(tmp_path: Path) -> None:
    out = _in_subprocess("""
        import json, sys
        import svgpipe.stages
        from svgpipe.pipeline.registry import REGISTRY
        print(json.dumps({"names": list(REGISTRY), "loaded": [n for n, s in REGISTRY.items() if s.loaded],
                          "modules": sorted(m for m in sys.modules if m.startswith(("svgpipe.stages.", "pandas",
                                                                                    "scipy")))}))
        """, tmp_path)
    assert out["names"] == ["ingest", "steady", "differentiate", "library", "sindy-grid", "residuals", "lti", "lpv",
                            "control", "export", "report"]
    assert out["loaded"] == [] and out["modules"] == []


def test_a_run_until_ingest_imports_the_ingest_module_only(tmp_path: Path) -> None:
    config = _demo_config(tmp_path)
    out = _in_subprocess(f"""
        import json, sys
        from svgpipe.cli import app
        sys.argv = ["svgpipe", "run", {str(config)!r}, "--until", "ingest", "-q"]
        try:
            app()
        except SystemExit as exc:
            assert not exc.code, exc.code
        print(json.dumps(sorted(m for m in sys.modules if m.startswith("svgpipe.stages."))))
        """, tmp_path)
    assert out == ["svgpipe.stages.ingest", "svgpipe.stages.settings"]
    assert (tmp_path / "run" / "artifacts" / "ingest" / "timeseries.parquet").is_file()


def test_the_params_of_a_declared_stage_import_its_module(tmp_path: Path) -> None:
    out = _in_subprocess("""
        import json, sys
        import svgpipe.stages
        from svgpipe.pipeline.registry import REGISTRY
        before = "svgpipe.stages.steady" in sys.modules
        name = REGISTRY["steady"].params.__name__
        print(json.dumps([before, name, "svgpipe.stages.steady" in sys.modules, REGISTRY["steady"].loaded,
                          "svgpipe.stages.lpv" in sys.modules]))
        """, tmp_path)
    assert out == [False, "SteadyParams", True, True, False]


def test_every_declaration_matches_its_module() -> None:
    from svgpipe.stages import BUILTIN, load_all

    declared = {n: (REGISTRY[n].inputs, REGISTRY[n].outputs, REGISTRY[n].uses, REGISTRY[n].module) for n in BUILTIN}
    load_all()  # each @stage checks its declaration as it registers
    assert [REGISTRY[n].module for n in BUILTIN] == [f"svgpipe.stages.{m}" for m in STAGE_MODULES]
    for name in BUILTIN:
        got = REGISTRY[name]
        assert got.loaded and got.implementation is not None and got.params_model is not None
        assert (got.inputs, got.outputs, got.uses, got.module) == declared[name]
    assert REGISTRY["report"].warm == ("svgpipe.report.build",)  # (kept from the declaration)


def test_a_stage_that_differs_from_its_declaration_is_refused() -> None:
    class ToyParams(Params):
        pass

    declare(name="toy-declared", module=__name__, inputs={"a": "ingest/cases.parquet"}, outputs=("x.json",))
    try:
        assert not REGISTRY["toy-declared"].loaded
        with pytest.raises(RuntimeError, match="the outputs of its @stage"):
            stage(name="toy-declared", inputs={"a": "ingest/cases.parquet"}, outputs=("y.json",),
                  params=ToyParams)(lambda inputs, params, ctx: {})
        stage(name="toy-declared", inputs={"a": "ingest/cases.parquet"}, outputs=("x.json",),
              params=ToyParams)(lambda inputs, params, ctx: {})
        assert REGISTRY["toy-declared"].loaded and REGISTRY["toy-declared"].params is ToyParams
    finally:
        del REGISTRY["toy-declared"]


def test_until_validates_the_stages_it_runs_and_all_when_the_provenance_is_used(tmp_path: Path) -> None:
    config = _demo_config(tmp_path, "  no_such_key: 1\n")  # (the config ends in the lpv section)
    spec = load_config(config, until="ingest")
    assert set(spec.params) == {"ingest"}
    with pytest.raises(InputError, match="no_such_key"):
        load_config(config)
    with pytest.raises(InputError, match="no_such_key"):
        load_config(config, until="sindy-grid")  # sindy-grid's provenance hashes every section
    spec = load_config(_demo_config(tmp_path), until="sindy-grid")
    assert set(spec.params) == set(spec.pipeline.stage_names)
    assert set(load_config(_demo_config(tmp_path), until="steady").params) == {"ingest", "steady"}
