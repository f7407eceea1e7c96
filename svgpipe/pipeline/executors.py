"""Executors that map work items: ``local``, ``processes:N``, ``dask`` and ``dask:tcp://host:port``.

Every executor returns results in the order of the items, so the choice of executor never
changes a result (tests check this). :meth:`Executor.imap` yields them in that order as they are done,
so that the run can show progress while a map runs.
"""

from __future__ import annotations

import importlib
import importlib.util
import multiprocessing
import os
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any

from svgpipe.errors import SvgpipeError


class Executor:
    """Serial, in-process mapping (the default)."""

    name = "local"

    def imap(self, func: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[Any]:
        """``func(item)`` for every item, yielded in item order as each is done."""
        return (func(item) for item in items)

    def map(self, func: Callable[[Any], Any], items: Sequence[Any]) -> list[Any]:
        return list(self.imap(func, items))

    def warm(self, modules: Sequence[str]) -> None:
        """Have the workers import ``modules`` now, without waiting for them (nothing for in-process mapping)."""

    def close(self) -> None:
        pass


WARM_MODULES: tuple[str, ...] = ("numpy", "scipy.linalg", "pandas")
"""What every worker imports as it starts, before its first work item: the libraries nearly every stage's work
items need, imported while the main process is still importing the stages and reading the config (see
:meth:`ProcessExecutor.start`)."""


class ProcessExecutor(Executor):
    """A pool of N worker processes, started once per run (on first use, or early by :meth:`start`) and shared by
    every stage of the run."""

    def __init__(self, workers: int) -> None:
        self.name = f"processes:{workers}"
        self.workers = workers
        self._pool: ProcessPoolExecutor | None = None

    def _ensure(self) -> ProcessPoolExecutor:
        if self._pool is None:
            ctx = multiprocessing.get_context("spawn")
            self._pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=ctx, initializer=worker_start,
                                             initargs=(os.getpid(), WARM_MODULES))
        return self._pool

    def start(self) -> None:
        """Spawn all N workers now, without waiting for them: they start up (interpreter, :data:`WARM_MODULES`)
        on the other cores while the main process goes on (the CLI calls this before it imports the stages)."""
        pool = self._ensure()
        for _ in range(self.workers):  # one spawn per submit while no worker is idle (concurrent.futures)
            pool.submit(_nothing)

    def imap(self, func: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[Any]:
        if len(items) <= 1:
            return (func(item) for item in items)
        return self._ensure().map(func, items)  # submitted at once, yielded in order

    def warm(self, modules: Sequence[str]) -> None:
        """One import of ``modules`` per worker queued now (the pool started if need be), ahead of the work items
        that need them: the runner asks it as a stage that declares ``warm`` modules starts (the report's
        matplotlib), so the workers import them while the main process loads the stage's inputs."""
        if modules:
            pool = self._ensure()
            for _ in range(self.workers):
                pool.submit(import_modules, tuple(modules))

    def close(self) -> None:
        """End the workers. They hold no state and every result is in by now, so they are terminated rather than
        left to tear down their imports (numpy, scipy, pandas, matplotlib: ~0.5 s on 2 cores, more when busy)."""
        if self._pool is None:
            return
        pool, self._pool = self._pool, None
        workers = list((getattr(pool, "_processes", None) or {}).values())
        for process in workers:
            process.terminate()
        # the pool's manager thread reaps the workers (one thread joins them: two would race on waitpid) and
        # releases its queues (no leaked semaphores); work not started yet (none in a run) is cancelled
        pool.shutdown(wait=True, cancel_futures=True)


class DaskExecutor(Executor):
    """A ``dask.distributed`` client: a LocalCluster, or an existing scheduler's address."""

    def __init__(self, address: str | None = None, workers: int = 2) -> None:
        self.name = f"dask:{address}" if address else "dask"
        self.address = address
        self.workers = workers
        self._client: Any = None
        self._cluster: Any = None

    def _ensure(self) -> Any:
        if self._client is None:
            from distributed import Client, LocalCluster

            if self.address:
                try:
                    self._client = Client(self.address, timeout="10s")
                except OSError as exc:
                    raise SvgpipeError(f"executor: cannot reach dask scheduler {self.address}: {exc}") from None
            else:
                self._cluster = LocalCluster(
                    n_workers=self.workers, threads_per_worker=1, processes=True, dashboard_address=None
                )
                self._client = Client(self._cluster)
        return self._client

    def imap(self, func: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[Any]:
        if not items:
            return iter(())
        client = self._ensure()
        futures = client.map(func, list(items), pure=False)
        return (future.result() for future in futures)

    def close(self) -> None:
        if self._client is not None:
            self._client.close()
        if self._cluster is not None:
            self._cluster.close()
        self._client = self._cluster = None


def _nothing() -> None:
    """The work item :meth:`ProcessExecutor.start` submits to spawn the workers."""


def worker_start(parent: int, modules: Sequence[str] = ()) -> None:
    """Worker initializer: :func:`die_with_parent`, the stage package made importable without its registering
    ``__init__`` (:func:`bare_stage_package`), then ``modules`` imported."""
    die_with_parent(parent)
    bare_stage_package()
    import_modules(modules)


def import_modules(modules: Sequence[str]) -> None:
    """Import ``modules`` (in a worker: its start-up, :meth:`ProcessExecutor.warm`)."""
    for name in modules:
        try:
            importlib.import_module(name)
        except ImportError:  # (a missing optional library is the work item's error to report, not the worker's)
            pass


def bare_stage_package(package: str = "svgpipe.stages") -> None:
    """Make ``package`` importable without running its ``__init__``, in a worker process: ``svgpipe.stages``
    declares every stage for the main process's config and pipeline checks, which a worker never needs. (Until
    the lazy registry its ``__init__`` imported every stage module: a work item of the ingest stage,
    ``svgpipe.stages.ingest._ingest_job``, imported every stage's libraries, ~1.8 s of CPU, before reading its first
    file.) The package's submodules import as usual (its ``__path__`` is set)."""
    if package in sys.modules:
        return
    spec = importlib.util.find_spec(package)
    if spec is None or spec.submodule_search_locations is None:
        return
    module = importlib.util.module_from_spec(spec)
    sys.modules[package] = module
    parent, _, child = package.rpartition(".")
    if parent:
        setattr(sys.modules[parent], child, module)


def die_with_parent(parent: int, period: float = 0.5) -> None:
    """Worker initializer: the worker ends when the main process is gone (a ``kill -9`` of it would otherwise
    leave the workers alive for minutes): a daemon thread checks every ``period`` s that the worker's parent is
    still ``parent``. (Not ``PR_SET_PDEATHSIG``: Linux sends it when the parent THREAD that started the worker
    ends, which a pool started from a work thread would do; the standard library has no portable alternative.)
    """
    def watch() -> None:
        while True:
            if os.getppid() != parent:  # re-parented: the main process died
                os._exit(1)
            time.sleep(period)

    threading.Thread(target=watch, name="svgpipe-parent-watch", daemon=True).start()
    if os.getppid() != parent:
        os._exit(1)


_STARTED: dict[str, Executor] = {}
"""Executors started early (:func:`start_executor`) that the run's :func:`make_executor` takes over."""


def start_executor(spec: str) -> None:
    """Start the ``processes:N`` pool a config names before the run asks for it (:meth:`ProcessExecutor.start`);
    the next :func:`make_executor` of the same spec returns it. Anything else, or a bad spec, is left to the run."""
    spec = spec.strip()
    if spec in _STARTED or not spec.startswith("processes:"):
        return
    try:
        executor = make_executor(spec)
    except SvgpipeError:
        return
    if isinstance(executor, ProcessExecutor):
        executor.start()
        _STARTED[spec] = executor


def close_started() -> None:
    """End the executors started early that no run took over (e.g. the config was refused)."""
    while _STARTED:
        _STARTED.popitem()[1].close()


def make_executor(spec: str) -> Executor:
    """Build the executor named by a config's ``executor:`` value (the one :func:`start_executor` started, if any)."""
    spec = spec.strip()
    if spec in _STARTED:
        return _STARTED.pop(spec)
    if spec == "local":
        return Executor()
    if spec.startswith("processes:"):
        count = spec.partition(":")[2]
        if not count.isdigit() or int(count) < 1:
            raise SvgpipeError(f"executor: '{spec}': expected processes:N with N a positive integer")
        return ProcessExecutor(int(count))
    if spec == "dask":
        return DaskExecutor()
    if spec.startswith("dask:"):
        return DaskExecutor(spec.partition(":")[2])
    raise SvgpipeError(f"executor: unknown executor '{spec}'; use local, processes:N, dask or dask:tcp://host:port")
