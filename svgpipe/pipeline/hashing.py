"""Content hashes for the cache: canonical params, artifact files, dataset folders and stage code.

A stage's cache key covers its own module and every ``svgpipe`` module it imports,
transitively (found statically from the ``import`` statements, so a change in a helper
module such as ``svgpipe.ident.stlsq`` invalidates the stages that use it).
"""

from __future__ import annotations

import ast
import hashlib
import importlib.util
import json
import math
from functools import cache
from pathlib import Path
from typing import Any

CHUNK = 1 << 20


def canonical_json(obj: Any) -> str:
    """Deterministic JSON text: sorted keys, no whitespace, floats by ``repr``."""
    return json.dumps(_canonical(obj), sort_keys=True, separators=(",", ":"), allow_nan=False)


def _canonical(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _canonical(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_canonical(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return repr(obj)
    if isinstance(obj, Path):
        return str(obj)
    return obj


def hash_text(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()


def hash_obj(obj: Any) -> str:
    """Hash of an object's canonical JSON form."""
    return hash_text(canonical_json(obj))


def hash_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while block := fh.read(CHUNK):
            h.update(block)
    return h.hexdigest()


def hash_tree(root: Path) -> str:
    """Hash of every file below ``root`` (relative path and content), in sorted order."""
    h = hashlib.sha256()
    for path in sorted(p for p in root.rglob("*") if p.is_file()):
        rel = path.relative_to(root).as_posix()
        if any(part.startswith(".") for part in Path(rel).parts):
            continue
        h.update(rel.encode() + b"\0" + hash_file(path).encode() + b"\n")
    return h.hexdigest()


@cache
def _module_source(module: str) -> tuple[str, str] | None:
    try:
        spec = importlib.util.find_spec(module)
    except (ImportError, ValueError):  # "pkg.mod.name" where name is a function, not a module
        return None
    if spec is None or spec.origin is None or not spec.origin.endswith(".py"):
        return None
    return spec.origin, Path(spec.origin).read_text(encoding="utf-8")


def _local_imports(module: str, source: str, is_package: bool) -> set[str]:
    """Modules of svgpipe, or of ``module``'s own top-level package, that ``module`` imports."""
    found: set[str] = set()
    roots = {"svgpipe", module.partition(".")[0]}
    package = module if is_package else module.rpartition(".")[0]
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                prefix = ".".join(base)
                mod = f"{prefix}.{node.module}" if node.module else prefix
            else:
                mod = node.module or ""
            names = [mod] + [f"{mod}.{a.name}" for a in node.names]
        else:
            continue
        for name in names:
            if name.partition(".")[0] in roots:
                found.add(name)
    return found


@cache
def code_closure(module: str) -> tuple[str, ...]:
    """``module`` and every svgpipe (or same-package) module it imports, transitively, sorted."""
    seen: set[str] = set()
    todo = [module]
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        found = _module_source(name)
        if found is None:
            continue
        seen.add(name)
        origin, source = found
        todo.extend(_local_imports(name, source, origin.endswith("__init__.py")) - seen)
    return tuple(sorted(seen))


def hash_code(module: str) -> str:
    """Hash of the source of ``module`` and of its transitive svgpipe imports."""
    h = hashlib.sha256()
    for name in code_closure(module):
        found = _module_source(name)
        assert found is not None
        h.update(name.encode() + b"\0" + found[1].encode() + b"\n")
    return h.hexdigest()
