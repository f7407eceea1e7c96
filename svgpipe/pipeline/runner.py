"""The runner: loads inputs, calls each stage, writes outputs atomically, caches and records.

A stage is skipped when its cache key is unchanged and its outputs are on disk with the
recorded hashes. The key is the hash of: the stage name, the source of the stage's module
and of every svgpipe module it imports (transitively), its canonical params, the global
config sections it uses, and the hashes of its input artifacts (as DVC does).
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

from pydantic import BaseModel

from svgpipe._version import __version__
from svgpipe.errors import InputError, SvgpipeError
from svgpipe.io.files import atomic_write
from svgpipe.pipeline import store
from svgpipe.pipeline.executors import Executor, make_executor
from svgpipe.pipeline.hashing import hash_code, hash_file, hash_obj, hash_tree
from svgpipe.pipeline.lock import run_lock
from svgpipe.pipeline.manifest import load_manifest, save_manifest
from svgpipe.pipeline.progress import Reporter
from svgpipe.pipeline.registry import Stage
from svgpipe.pipeline.spec import RunSpec

T = TypeVar("T")
R = TypeVar("R")

# Test hook: exit abruptly (as a kill would) right after the named stage wrote its outputs,
# before its manifest entry; or with the suffix ":manifest", right after the manifest entry.
CRASH_ENV = "SVGPIPE_TEST_CRASH_AFTER"


def _json(value: Any) -> Any:
    """The JSON form of a global section (pydantic models are dumped), as it enters cache keys."""
    return value.model_dump(mode="json") if isinstance(value, BaseModel) else value


@dataclass
class RunContext:
    """The :class:`~svgpipe.pipeline.registry.StageContext` the runner hands to a stage."""

    stage: str
    reporter: Reporter
    executor: Executor
    globals: dict[str, Any]
    warnings: list[str] = field(default_factory=list)
    notes: dict[str, Any] = field(default_factory=dict)

    def warn(self, message: str) -> None:
        self.warnings.append(message)
        self.reporter.warn(self.stage, message)

    def note(self, key: str, value: Any) -> None:
        self.notes[key] = value

    def progress(self, items: Iterable[T], total: int | None = None, label: str = "") -> Iterator[T]:
        return self.reporter.progress(self.stage, items, total, label)

    def map(self, func: Callable[[T], R], items: Sequence[T], label: str = "") -> list[R]:
        items = list(items)
        if label:
            self.reporter.info(f"  {self.stage}: {label}: {len(items)} work items on {self.executor.name}")
        return self.executor.map(func, items)


@dataclass(frozen=True)
class StagePlan:
    stage: Stage
    key: str
    status: str  # "run" | "cached"
    reason: str


@dataclass
class RunSummary:
    run_dir: Path
    ran: list[str] = field(default_factory=list)
    cached: list[str] = field(default_factory=list)


class Runner:
    """Runs a validated config's pipeline in its output folder."""

    def __init__(self, spec: RunSpec, reporter: Reporter | None = None) -> None:
        self.spec = spec
        self.reporter = reporter or Reporter()
        self.run_dir = spec.output_dir
        self._source_hash: str | None = None

    # -- selection -------------------------------------------------------------------------
    def _select(self, until: str | None, only: str | None) -> list[Stage]:
        names = [s.name for s in self.spec.pipeline.stages]
        for opt, value in (("--until", until), ("--only", only)):
            if value is not None and value not in names:
                raise SvgpipeError(f"{opt} {value}: no such stage in pipeline '{self.spec.pipeline.name}' "
                                   f"(stages: {', '.join(names)})")
        stages = list(self.spec.pipeline.stages)
        if only is not None:
            return [s for s in stages if s.name == only]
        if until is not None:
            return stages[: names.index(until) + 1]
        return stages

    # -- hashing ---------------------------------------------------------------------------
    def _input_hashes(self, stage: Stage, manifest: dict[str, Any]) -> dict[str, str]:
        hashes: dict[str, str] = {}
        for name, ref in stage.inputs.items():
            if ref.startswith("source:"):
                if self._source_hash is None:
                    self._source_hash = hash_tree(self.spec.data_dir)
                hashes[name] = self._source_hash
                continue
            producer, _, artifact = ref.partition("/")
            entry = manifest["stages"].get(producer, {})
            out = entry.get("outputs", {}).get(artifact)
            if entry.get("status") != "done" or out is None:
                raise SvgpipeError(f"stage '{stage.name}' needs '{ref}': run stage '{producer}' first "
                                   f"(e.g. svgpipe run {self.spec.source} --until {producer})")
            hashes[name] = out["sha256"]
        return hashes

    def _key(self, stage: Stage, inputs: dict[str, str]) -> str:
        return hash_obj({
            "stage": stage.name,
            "code": hash_code(stage.module),
            "params": self.spec.params[stage.name].model_dump(mode="json"),
            "globals": self._hashed_globals(stage),
            "inputs": inputs,
        })

    def _hashed_globals(self, stage: Stage) -> dict[str, Any]:
        """The global sections a stage uses that enter its cache key (not the manifest: it holds timings)."""
        out: dict[str, Any] = {}
        for name in stage.uses:
            if name == "provenance":
                out[name] = self._config_hash()
            elif name != "manifest":
                out[name] = _json(self.spec.globals.get(name))
        return out

    def _config_hash(self) -> str:
        """Hash of the validated config without its paths: the data folder's CONTENT enters the
        provenance as ``data_hash``, so the same data and config elsewhere give identical models; the
        executor is left out too (results never depend on it)."""
        return hash_obj({"pipeline": list(self.spec.pipeline.stage_names),
                         "globals": {k: _json(v) for k, v in self.spec.globals.items()},
                         "params": {k: v.model_dump(mode="json") for k, v in self.spec.params.items()}})

    def _stage_globals(self, stage: Stage, inputs: dict[str, str], manifest: dict[str, Any]) -> dict[str, Any]:
        """What ``ctx.globals`` holds: config sections, plus ``provenance`` and ``manifest`` on request."""
        out: dict[str, Any] = {}
        for name in stage.uses:
            if name == "provenance":
                out[name] = {"config_hash": self._config_hash(), "svgpipe_version": __version__,
                             "data_hash": self._source_hash or hash_tree(self.spec.data_dir),
                             "inputs": dict(inputs)}
            elif name == "manifest":
                out[name] = json.loads(json.dumps(manifest))
            else:
                out[name] = self.spec.globals.get(name)
        return out

    def _outputs_intact(self, stage: Stage, entry: dict[str, Any]) -> bool:
        for name in stage.outputs:
            out = entry.get("outputs", {}).get(name)
            path = store.output_path(self.run_dir, stage.name, name)
            if out is None or not path.exists() or path.stat().st_size != out["bytes"]:
                return False
            if hash_file(path) != out["sha256"]:
                return False
        return True

    def plan_stage(self, stage: Stage, manifest: dict[str, Any], force: bool) -> StagePlan:
        key = self._key(stage, self._input_hashes(stage, manifest))
        entry = manifest["stages"].get(stage.name)
        if force:
            return StagePlan(stage, key, "run", "forced")
        if entry is None or entry.get("status") != "done":
            return StagePlan(stage, key, "run", "not run yet" if entry is None else f"last {entry.get('status')}")
        if entry.get("key") != key:
            return StagePlan(stage, key, "run", self._why_changed(stage, entry, manifest))
        if not self._outputs_intact(stage, entry):
            return StagePlan(stage, key, "run", "outputs missing or changed on disk")
        return StagePlan(stage, key, "cached", "unchanged")

    def _why_changed(self, stage: Stage, entry: dict[str, Any], manifest: dict[str, Any]) -> str:
        reasons = []
        if entry.get("code_hash") != hash_code(stage.module):
            reasons.append("code")
        if entry.get("params_hash") != hash_obj(self.spec.params[stage.name].model_dump(mode="json")):
            reasons.append("params")
        if entry.get("inputs") != self._input_hashes(stage, manifest):
            reasons.append("inputs")
        if entry.get("globals_hash") != self._globals_hash(stage):
            reasons.append(", ".join(stage.uses))
        return "changed: " + (", ".join(reasons) or "key")

    def _globals_hash(self, stage: Stage) -> str:
        return hash_obj(self._hashed_globals(stage))

    # -- running ---------------------------------------------------------------------------
    def run(self, *, until: str | None = None, only: str | None = None, force: str | None = None,
            dry_run: bool = False) -> RunSummary:
        """Run the selected stages. ``force`` is a stage name, or ``"all"``."""
        stages = self._select(until, only)
        if force not in (None, "all") and force not in [s.name for s in self.spec.pipeline.stages]:
            raise SvgpipeError(f"--force {force}: no such stage in pipeline '{self.spec.pipeline.name}'")
        summary = RunSummary(self.run_dir)
        if dry_run:
            manifest = load_manifest(self.run_dir)
            for stage in stages:
                try:
                    plan = self.plan_stage(stage, manifest, force in ("all", stage.name))
                    self.reporter.info(f"{stage.name:<14} {plan.status:<7} {plan.reason}")
                except SvgpipeError:
                    self.reporter.info(f"{stage.name:<14} {'run':<7} after its inputs are made")
                    # later stages depend on this one: they will run too
                    manifest = {**manifest, "stages": {k: v for k, v in manifest["stages"].items()
                                                       if k != stage.name}}
            return summary
        with run_lock(self.run_dir):
            manifest = load_manifest(self.run_dir)
            manifest["config"] = str(self.spec.source)
            manifest["pipeline"] = self.spec.pipeline.name
            manifest["executor"] = self.spec.executor
            manifest["order"] = [s.name for s in self.spec.pipeline.stages]
            executor = make_executor(self.spec.executor)
            try:
                t_run = time.perf_counter()
                for stage in stages:
                    plan = self.plan_stage(stage, manifest, force in ("all", stage.name))
                    if plan.status == "cached":
                        self.reporter.info(f"{stage.name:<14} cached")
                        summary.cached.append(stage.name)
                        continue
                    self.reporter.info(f"{stage.name:<14} running ({plan.reason})")
                    self._run_stage(plan, manifest, executor)
                    summary.ran.append(stage.name)
                self.reporter.info(f"done in {time.perf_counter() - t_run:.2f} s: {len(summary.ran)} ran, "
                                   f"{len(summary.cached)} cached -> {self.run_dir}")
            finally:
                executor.close()
        return summary

    def _load_inputs(self, stage: Stage) -> dict[str, Any]:
        inputs: dict[str, Any] = {}
        for name, ref in stage.inputs.items():
            if ref.startswith("source:"):
                inputs[name] = self.spec.data_dir
            else:
                inputs[name] = store.load(store.artifact_path(self.run_dir, ref))
        return inputs

    def _run_stage(self, plan: StagePlan, manifest: dict[str, Any], executor: Executor) -> None:
        stage = plan.stage
        input_hashes = self._input_hashes(stage, manifest)
        ctx = RunContext(stage=stage.name, reporter=self.reporter, executor=executor,
                         globals=self._stage_globals(stage, input_hashes, manifest))
        started = time.perf_counter()
        try:
            outputs = stage.func(self._load_inputs(stage), self.spec.params[stage.name], ctx)
        except InputError:
            manifest["stages"][stage.name] = {"status": "failed", "warnings": ctx.warnings}
            save_manifest(self.run_dir, manifest)
            raise
        missing = set(stage.outputs) - set(outputs)
        extra = set(outputs) - set(stage.outputs)
        if missing or extra:
            raise RuntimeError(f"stage {stage.name}: outputs {sorted(outputs)} do not match the declared "
                               f"{sorted(stage.outputs)}")
        encoded = {name: store.encode(name, outputs[name]) for name in stage.outputs}
        records = {}
        for name, data in encoded.items():
            path = store.output_path(self.run_dir, stage.name, name)
            atomic_write(path, data)
            records[name] = {
                "path": path.relative_to(self.run_dir).as_posix(),
                "sha256": hashlib.sha256(data).hexdigest(),
                "bytes": len(data),
                "rows": store.row_count(name, data),
            }
        wall = time.perf_counter() - started
        if os.environ.get(CRASH_ENV) == stage.name:
            os._exit(137)
        manifest["stages"][stage.name] = {
            "status": "done",
            "key": plan.key,
            "code_hash": hash_code(stage.module),
            "params_hash": hash_obj(self.spec.params[stage.name].model_dump(mode="json")),
            "globals_hash": self._globals_hash(stage),
            "inputs": input_hashes,
            "outputs": records,
            "wall_time_s": round(wall, 4),
            "warnings": ctx.warnings,
            "notes": ctx.notes,
        }
        save_manifest(self.run_dir, manifest)
        rows = sum(r["rows"] or 0 for r in records.values())
        self.reporter.info(f"{stage.name:<14} done in {wall:.2f} s ({len(records)} outputs, {rows} rows"
                           + (f", {len(ctx.warnings)} warnings)" if ctx.warnings else ")"))
        if os.environ.get(CRASH_ENV) == f"{stage.name}:manifest":
            os._exit(137)
