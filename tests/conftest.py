"""A toy project (its own stage plugin, pipeline, data and config) to prove the engine on."""

from __future__ import annotations

import sys
import textwrap
from pathlib import Path

import pytest

from svgpipe.pipeline import hashing

# shared test helpers (pytest runs in importlib mode: test folders are not packages)
sys.path.insert(0, str(Path(__file__).resolve().parent / "support"))

MAKE = '''
from __future__ import annotations

import pandas as pd

from svgpipe.pipeline.registry import Params, stage


class MakeParams(Params):
    scale: float = 1.0


@stage(name="toy-make", inputs={"data": "source:data"}, outputs=("table.parquet",), params=MakeParams)
def make(inputs, params, ctx):
    """Read data/values.csv and scale it."""
    df = pd.read_csv(inputs["data"] / "values.csv")
    df["x"] = df["x"] * params.scale
    return {"table.parquet": df}
'''

SQUARE = '''
from __future__ import annotations

from svgpipe.pipeline.registry import Params, stage
from toypkg.helper import transform


class SquareParams(Params):
    offset: float = 0.0
    threshold: float = 0.5


@stage(name="toy-square", inputs={"table": "toy-make/table.parquet"},
       outputs=("squared.parquet", "models:summary.json"), params=SquareParams, uses=("provenance",))
def square(inputs, params, ctx):
    """Square the table through the helper module, map work through the executor."""
    df = inputs["table"].copy()
    df["y"] = ctx.map(transform, [float(v) + params.offset for v in df["x"]], label="squares")
    ctx.warn("toy warning")
    ctx.note("n", len(df))
    return {"squared.parquet": df, "models:summary.json": {"sum": float(df["y"].sum()),
                                                           "config_hash": ctx.globals["provenance"]["config_hash"]}}
'''

HELPER = '''
def transform(value: float) -> float:
    """The helper the stage uses; changing it must invalidate the stage."""
    return value * value
'''


@pytest.fixture()
def toy(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A project folder with toypkg/, pipelines/toy.yaml, data/values.csv and toy.yaml."""
    pkg = tmp_path / "toypkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "make.py").write_text(MAKE)
    (pkg / "square.py").write_text(SQUARE)
    (pkg / "helper.py").write_text(HELPER)
    (tmp_path / "pipelines").mkdir()
    (tmp_path / "pipelines" / "toy.yaml").write_text(
        "description: toy pipeline\nplugins: [toypkg.make, toypkg.square]\nstages: [toy-make, toy-square]\n"
    )
    (tmp_path / "data").mkdir()
    (tmp_path / "data" / "values.csv").write_text("x\n1\n2\n3\n")
    (tmp_path / "toy.yaml").write_text(textwrap.dedent("""\
        pipeline: toy
        data: data
        output: runs/toy
        toy-make:
          scale: 2.0
        toy-square:
          offset: 0.5
        """))
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv("PYTHONPATH", str(tmp_path))
    for name in [m for m in sys.modules if m.startswith("toypkg")]:
        del sys.modules[name]
    hashing.clear_caches()
    yield tmp_path
    for name in [m for m in sys.modules if m.startswith("toypkg")]:
        del sys.modules[name]
    hashing.clear_caches()
