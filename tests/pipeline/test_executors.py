"""The same work through local, processes:2 and a dask LocalCluster gives identical results."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from svgpipe.config import load_config
from svgpipe.errors import SvgpipeError
from svgpipe.pipeline.executors import make_executor
from svgpipe.pipeline.hashing import hash_obj
from svgpipe.pipeline.progress import Reporter
from svgpipe.pipeline.runner import Runner

ITEMS = [{"case": f"c{i}", "values": list(np.linspace(0, 1, 7) * i)} for i in range(9)]


@pytest.mark.slow
def test_executors_agree_on_work_items() -> None:
    results = {}
    for spec in ("local", "processes:2", "dask"):
        executor = make_executor(spec)
        try:
            results[spec] = executor.map(hash_obj, ITEMS)
        finally:
            executor.close()
    assert results["local"] == results["processes:2"] == results["dask"]
    assert len(set(results["local"])) == len(ITEMS)


@pytest.mark.slow
def test_pipeline_artifacts_identical_across_executors(toy: Path) -> None:
    outputs = {}
    original = (toy / "toy.yaml").read_text()
    for spec in ("local", "processes:2", "dask"):
        run_name = spec.replace(":", "-")
        text = original.replace("output: runs/toy", f"output: runs/{run_name}")
        (toy / "toy.yaml").write_text(text + f"executor: '{spec}'\n")
        Runner(load_config(toy / "toy.yaml"), Reporter(quiet=True)).run()
        root = toy / "runs" / run_name
        outputs[spec] = {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*"))
                         if p.is_file() and p.name != "manifest.json" and not p.name.startswith(".")}
    assert outputs["local"] == outputs["processes:2"] == outputs["dask"]


@pytest.mark.parametrize("spec", ["gpu", "processes:0", "processes:x"])
def test_bad_executor_spec(spec: str) -> None:
    with pytest.raises(SvgpipeError, match="executor"):
        make_executor(spec)
