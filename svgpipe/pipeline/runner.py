"""The runner: loads inputs, calls each stage, writes outputs atomically, caches and records.

A stage is skipped when its cache key is unchanged and its outputs are on disk with the
recorded hashes. The key is the hash of: the stage name, the source of the stage's module
and of every svgpipe module it imports (transitively), its canonical params, the global
config sections it uses, and the hashes of its input artifacts (as DVC does).
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

from pydantic import BaseModel

from svgpipe._version import __version__
from svgpipe.errors import InputError, StageError, SvgpipeError
from svgpipe.pipeline import store
from svgpipe.pipeline.executors import Executor, make_executor
from svgpipe.pipeline.fastpath import RUN_KEY, run_key
from svgpipe.pipeline.hashing import (
    TreeHashInBackground,
    cached_module_source,
    code_closure,
    hash_code,
    hash_file,
    hash_obj,
    hash_tree,
)
from svgpipe.pipeline.lock import LOCK_NAME, run_lock
from svgpipe.pipeline.manifest import load_manifest, save_manifest
from svgpipe.pipeline.progress import Reporter, plural
from svgpipe.pipeline.registry import Stage, input_ref
from svgpipe.pipeline.spec import RunSpec, pipeline_text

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
            self.reporter.info(f"  {self.stage}: {label}: {plural(len(items), 'work item')} on {self.executor.name}")
        done = self.executor.imap(func, items)
        return list(self.reporter.progress(self.stage, done, len(items), label or "work items"))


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

    def __init__(self, spec: RunSpec, reporter: Reporter | None = None, *,
                 data_hash: TreeHashInBackground | None = None) -> None:
        """``data_hash``: the data folder's hash, already under way (the CLI starts it before the imports)."""
        self.spec = spec
        self.reporter = reporter or Reporter()
        self.run_dir = spec.output_dir
        self._source_hash: str | None = None
        self._pending_hash = data_hash

    # -- selection -------------------------------------------------------------------------
    def _select_names(self, until: str | None, only: str | None) -> list[str]:
        """The selected stage names in order, the deferred (plugin, ``--dry-run``) ones included."""
        names = list(self.spec.pipeline.all_names)
        for opt, value in (("--until", until), ("--only", only)):
            if value is not None and value not in names:
                raise SvgpipeError(f"{opt} {value}: no such stage in pipeline '{self.spec.pipeline.name}' "
                                   f"(stages: {', '.join(names)})")
        if only is not None:
            return [only]
        if until is not None:
            return names[: names.index(until) + 1]
        return names

    def _select(self, until: str | None, only: str | None) -> list[Stage]:
        chosen = self._select_names(until, only)
        return [s for s in self.spec.pipeline.stages if s.name in chosen]

    # -- hashing ---------------------------------------------------------------------------
    def _input_hashes(self, stage: Stage, manifest: dict[str, Any]) -> dict[str, str]:
        hashes: dict[str, str] = {}
        for name, ref in stage.inputs.items():
            if ref.startswith("source:"):
                hashes[name] = self._data_hash()
                continue
            ref, optional = input_ref(ref)
            producer, _, artifact = ref.partition("/")
            if optional and producer not in self.spec.pipeline.stage_names:
                hashes[name] = "absent"  # an optional input no stage of this pipeline makes
                continue
            entry = manifest["stages"].get(producer, {})
            out = entry.get("outputs", {}).get(artifact)
            if optional and entry.get("status") == "done" and out is None:
                hashes[name] = "absent"  # the producer ran and did not make this optional output
                continue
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

    def _check_case_table(self) -> None:
        """The case table a data-reading stage names (its ``cases`` param) must exist, before the folder is hashed:
        ``data: /usr/lib`` is one line at once, not a 3.8 GB hash first."""
        for stage in self.spec.pipeline.stages:
            table = getattr(self.spec.params.get(stage.name), "cases", None)
            if isinstance(table, str) and any(r.startswith("source:") for r in stage.inputs.values()) \
                    and not (self.spec.data_dir / table).is_file():
                raise InputError(f"the case table {self.spec.data_dir / table} does not exist (the data folder must "
                                 f"hold the dataset's {table})", file=self.spec.source, key="data")

    def _data_hash(self) -> str:
        """The data folder's hash, computed once per run."""
        if self._source_hash is None:
            self._check_case_table()
            pending = self._pending_hash.result(self.spec.data_dir) if self._pending_hash else None
            self._source_hash = pending or hash_tree(self.spec.data_dir)
        return self._source_hash

    def _stage_globals(self, stage: Stage, inputs: dict[str, str], manifest: dict[str, Any]) -> dict[str, Any]:
        """What ``ctx.globals`` holds: config sections, plus ``provenance`` and ``manifest`` on request."""
        out: dict[str, Any] = {}
        for name in stage.uses:
            if name == "provenance":
                out[name] = {"config_hash": self._config_hash(), "svgpipe_version": __version__,
                             "data_hash": self._data_hash(),
                             "inputs": dict(inputs)}
            elif name == "manifest":
                out[name] = json.loads(json.dumps(manifest))
            else:
                out[name] = self.spec.globals.get(name)
        return out

    def _outputs_intact(self, stage: Stage, entry: dict[str, Any]) -> bool:
        for name in stage.output_names:
            out = entry.get("outputs", {}).get(name)
            if out is None and name not in stage.required_outputs:
                continue  # an optional output the stage did not make
            path = store.output_path(self.run_dir, stage.name, name)
            if not isinstance(out, dict) or not path.exists() or path.stat().st_size != out.get("bytes"):
                return False  # (a damaged record counts as a changed output: the stage runs again)
            if hash_file(path) != out.get("sha256"):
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
    def run(self, *, until: str | None = None, only: str | None = None, force: bool = False,
            force_stages: Sequence[str] = (), dry_run: bool = False) -> RunSummary:
        """Run the selected stages; ``force`` reruns every stage, ``force_stages`` the named ones."""
        stages = self._select(until, only)
        names = list(self.spec.pipeline.all_names)
        for name in force_stages:
            if name not in names:
                raise SvgpipeError(f"--force-stage {name}: no such stage in pipeline '{self.spec.pipeline.name}' "
                                   f"(stages: {', '.join(names)})")

        def forced(stage: Stage) -> bool:
            return force or stage.name in force_stages

        summary = RunSummary(self.run_dir)
        pipe = self.spec.pipeline
        self.reporter.info(f"pipeline '{pipe.name}' from {pipe.source}"
                           + (f", plugins: {', '.join(pipe.plugins)}" if pipe.plugins else ""))
        if dry_run:
            self._dry_run(self._select_names(until, only), lambda name: force or name in force_stages)
            return summary
        self._check_output_folder()
        with run_lock(self.run_dir):
            manifest = load_manifest(self.run_dir)
            manifest["config"] = str(self.spec.source)
            manifest["pipeline"] = self.spec.pipeline.name
            manifest["executor"] = self.spec.executor
            manifest["order"] = names
            for name, entry in manifest["stages"].items():  # stages of a pipeline no longer configured
                if name not in names and isinstance(entry, dict) and entry.get("status") == "done":
                    entry["status"] = "stale"
                    entry["reason"] = f"not a stage of pipeline '{self.spec.pipeline.name}' any more"
            manifest.pop(RUN_KEY, None)  # valid again only once every stage is done for this config
            save_manifest(self.run_dir, manifest)  # marks the folder as a run directory from the start
            executor = make_executor(self.spec.executor)
            try:
                t_run = time.perf_counter()
                for stage in stages:
                    plan = self.plan_stage(stage, manifest, forced(stage))
                    if plan.status == "cached":
                        self.reporter.info(f"{stage.name:<14} cached")
                        summary.cached.append(stage.name)
                        continue
                    self.reporter.info(f"{stage.name:<14} running ({plan.reason})")
                    self._run_stage(plan, manifest, executor)
                    summary.ran.append(stage.name)
                if [s.name for s in stages] == names:
                    self._record_run_key(manifest)
                report = self.run_dir / "report" / "index.html"
                self.reporter.info(f"done in {time.perf_counter() - t_run:.2f} s: {len(summary.ran)} ran, "
                                   f"{len(summary.cached)} cached -> "
                                   + (f"{report}" if report.exists() else f"{self.run_dir}"))
            finally:
                executor.close()
        return summary

    def _record_run_key(self, manifest: dict[str, Any]) -> None:
        """After a complete run: the key that lets the next identical run see it has nothing to do
        (:mod:`svgpipe.pipeline.fastpath`)."""
        if self.spec.source is None:
            return
        modules = sorted({m for s in self.spec.pipeline.stages for m in code_closure(s.module)})
        key = run_key(self.spec.source.read_text(encoding="utf-8"),
                      pipeline_text(self.spec.pipeline.source), self.spec.data_dir, modules,
                      data_hash=self._data_hash(), source=cached_module_source)
        if key is not None:
            manifest[RUN_KEY] = {"key": key, "modules": modules}
            save_manifest(self.run_dir, manifest)

    def _dry_run(self, names: list[str], forced: Callable[[str], bool]) -> None:
        """Say what would run and why. A stage from a plugin (not imported on ``--dry-run``) and the stages fed
        by it are listed with their cache state unknown."""
        manifest = load_manifest(self.run_dir)
        pipe = self.spec.pipeline
        by_name = {s.name: s for s in pipe.stages}
        unknown: list[str] = []
        for name in names:
            if name in pipe.deferred:
                where = f"from plugin{'s' if len(pipe.plugins) > 1 else ''} {', '.join(pipe.plugins)}, not imported"
                self.reporter.info(f"{name:<14} {'run':<7} forced ({where})" if forced(name) else
                                   f"{name:<14} {'run?':<7} {where} on --dry-run: cache state unknown")
                unknown.append(name)
                continue
            stage = by_name[name]
            feeders = [p for ref in stage.inputs.values() if (p := input_ref(ref)[0].partition("/")[0]) in unknown]
            if feeders and not forced(name):
                self.reporter.info(f"{name:<14} {'run?':<7} cache state unknown: needs plugin stage "
                                   f"'{feeders[0]}', not imported on --dry-run")
                unknown.append(name)
                continue
            try:
                plan = self.plan_stage(stage, manifest, forced(name))
                self.reporter.info(f"{stage.name:<14} {plan.status:<7} {plan.reason}")
            except SvgpipeError:
                self.reporter.info(f"{stage.name:<14} {'run':<7} after its inputs are made")
                # later stages depend on this one: they will run too
                manifest = {**manifest, "stages": {k: v for k, v in manifest["stages"].items() if k != stage.name}}

    def _check_output_folder(self) -> None:
        """The output folder is a run directory, or new, or empty, and not the data folder or inside it."""
        out, data = self.run_dir.resolve(), self.spec.data_dir.resolve()
        if out == data or data in out.parents:
            raise InputError(f"the output folder {out} is inside the data folder {data}: runs must not write into "
                             "the dataset", file=self.spec.source, key="output")
        if out.exists() and not out.is_dir():
            raise InputError(f"the output folder {out} is a file; choose a folder", file=self.spec.source,
                             key="output")
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(f"cannot create the output folder {out}: {exc.strerror or exc}", file=self.spec.source,
                             key="output") from None
        if not os.access(out, os.W_OK | os.X_OK):
            raise InputError(f"the output folder {out} is not writable", file=self.spec.source, key="output")
        others = [p for p in out.iterdir() if p.name != LOCK_NAME] if out.is_dir() else []
        if others and not (out / "manifest.json").exists():
            raise InputError(f"the output folder {out} is not empty and not a svgpipe run directory (no "
                             "manifest.json); choose a new or empty folder", file=self.spec.source, key="output")

    def _load_inputs(self, stage: Stage) -> dict[str, Any]:
        inputs: dict[str, Any] = {}
        for name, ref in stage.inputs.items():
            ref, optional = input_ref(ref)
            if ref.startswith("source:"):
                inputs[name] = self.spec.data_dir
            elif optional and (ref.partition("/")[0] not in self.spec.pipeline.stage_names
                               or not store.artifact_path(self.run_dir, ref).exists()):
                inputs[name] = None
            else:
                inputs[name] = store.load(store.artifact_path(self.run_dir, ref))
        return inputs

    def _failed(self, stage: Stage, manifest: dict[str, Any], ctx: RunContext, exc: BaseException) -> None:
        """What a failed stage leaves: its manifest entry marked failed (with its warnings), and none of its
        outputs (an earlier run's are removed: they are not this configuration's)."""
        manifest["stages"][stage.name] = {"status": "failed", "warnings": ctx.warnings,
                                          "error": f"{type(exc).__name__}: {exc}"}
        for name in stage.output_names:
            try:
                store.output_path(self.run_dir, stage.name, name).unlink(missing_ok=True)
            except OSError:
                pass  # (an output folder gone read-only: the manifest still says failed)
        try:
            save_manifest(self.run_dir, manifest)
        except OSError:
            if not isinstance(exc, OSError):
                raise

    def _run_stage(self, plan: StagePlan, manifest: dict[str, Any], executor: Executor) -> None:
        stage = plan.stage
        executor.warm(stage.warm)  # the workers import what the work items need while the inputs load
        input_hashes = self._input_hashes(stage, manifest)
        ctx = RunContext(stage=stage.name, reporter=self.reporter, executor=executor,
                         globals=self._stage_globals(stage, input_hashes, manifest))
        started = time.perf_counter()
        try:
            outputs = stage.func(self._load_inputs(stage), self.spec.params[stage.name], ctx)
            missing = set(stage.required_outputs) - set(outputs)
            extra = set(outputs) - set(stage.output_names)
            if missing or extra:
                raise RuntimeError(f"outputs {sorted(outputs)} do not match the declared {list(stage.outputs)}")
        except BaseException as exc:
            self._failed(stage, manifest, ctx, exc)
            if isinstance(exc, SvgpipeError | KeyboardInterrupt):
                raise
            if isinstance(exc, Exception):
                raise StageError(stage.name, exc) from exc
            raise
        try:
            prepared = {name: store.prepare(name, outputs[name]) for name in stage.output_names if name in outputs}
            for name in set(stage.output_names) - set(outputs):  # an optional output not made this time
                store.output_path(self.run_dir, stage.name, name).unlink(missing_ok=True)
            records = {}
            for name, ready in prepared.items():
                path = store.output_path(self.run_dir, stage.name, name)
                records[name] = {"path": path.relative_to(self.run_dir).as_posix(), **store.write(path, ready)}
        except OSError as exc:  # a full disk, a read-only or vanished output folder: the environment, not a bug
            self._failed(stage, manifest, ctx, exc)
            raise InputError(f"stage '{stage.name}': cannot write its outputs: {exc.strerror or exc}",
                             file=exc.filename or self.run_dir) from exc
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
                           + (f", {plural(len(ctx.warnings), 'warning')})" if ctx.warnings else ")"))
        if os.environ.get(CRASH_ENV) == f"{stage.name}:manifest":
            os._exit(137)
