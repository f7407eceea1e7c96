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


def _stage_modules_after_importing_ingest(_: object) -> list[str]:
    """In a worker: the svgpipe.stages modules loaded once an ingest work item's module is imported."""
    import importlib
    import sys

    importlib.import_module("svgpipe.stages.ingest")
    return sorted(m for m in sys.modules if m.startswith("svgpipe.stages."))


def _pid(_: object) -> int:
    import os

    return os.getpid()


@pytest.mark.slow
def test_started_pool_is_taken_over_shared_and_ended() -> None:
    """start_executor spawns the processes:2 workers before the run asks (issue 32): make_executor returns that
    very pool, which maps as before; close ends its workers; a pool no run took is ended by close_started."""
    from svgpipe.pipeline.executors import ProcessExecutor, close_started, start_executor

    start_executor("processes:2")
    executor = make_executor("processes:2")
    assert isinstance(executor, ProcessExecutor) and executor._pool is not None  # started, not lazily on first use
    try:
        assert executor.map(hash_obj, ITEMS) == [hash_obj(item) for item in ITEMS]
        workers = list(executor._pool._processes.values())
        assert len(workers) == 2 and all(w.is_alive() for w in workers)
        assert len(set(executor.map(_pid, list(range(40))))) <= 2  # the same workers for every map
    finally:
        executor.close()
    assert all(w.exitcode is not None for w in workers)  # ended and reaped
    assert make_executor("processes:2")._pool is None  # taken once: the next run builds its own
    start_executor("processes:2")
    start_executor("local")  # nothing to start
    close_started()
    assert make_executor("processes:2")._pool is None


@pytest.mark.slow
def test_workers_import_a_stage_module_without_the_registering_package() -> None:
    """A worker importing svgpipe.stages.ingest (an ingest work item) loads that stage's module, not every
    stage of the package's __init__ (scipy.stats through sindy-grid's bagging, the control stage's solvers)."""
    executor = make_executor("processes:2")
    try:
        loaded = executor.map(_stage_modules_after_importing_ingest, [0, 1])
    finally:
        executor.close()
    for modules in loaded:
        assert "svgpipe.stages.ingest" in modules
        assert not {"svgpipe.stages.sindy_grid", "svgpipe.stages.control", "svgpipe.stages.lpv"} & set(modules)


def _imported(name: str) -> bool:
    import sys

    return name in sys.modules


@pytest.mark.slow
def test_warm_has_the_workers_import_modules_before_the_next_work_items() -> None:
    """warm (the runner's, as a stage with ``warm`` modules starts: the report's matplotlib) queues one import per
    worker ahead of the work items; the local executor has nothing to warm."""
    executor = make_executor("processes:1")
    try:
        assert executor.map(_imported, ["colorsys", "colorsys"]) == [False, False]  # not a worker's start-up import
        executor.warm(["colorsys"])
        assert executor.map(_imported, ["colorsys", "colorsys"]) == [True, True]
    finally:
        executor.close()
    make_executor("local").warm(["colorsys"])  # (a no-op)
