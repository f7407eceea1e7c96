"""Run the blind hand-made mutant set (issue 33): each patch against the tests of its package and the end-to-end tests.

    nice -n 15 .venv/bin/python tools/blind_mutants/run.py                  # every *.patch here, in this work tree
    nice -n 15 .venv/bin/python tools/blind_mutants/run.py --copies 2   # two workers, each on a fresh export of HEAD
    .venv/bin/python tools/blind_mutants/run.py 05_sindy_criteria_min_for_max.patch --timeout 600
    nice -n 15 .venv/bin/python tools/blind_mutants/run.py --set set2 --copies 1   # the second set (set2/*.patch)

``--set NAME`` takes the patches, the README table, ``results.json``, ``baseline.json`` and ``logs/`` of the
folder ``NAME`` next to this script (set 1 is this folder itself, the default); ``--package-only`` runs only the
package stage (a later ``--resume`` run does the end-to-end stage of the package survivors).

For each patch (a unified diff of ONE source file under ``svgpipe/``, made by someone who did not read the tests):

1. ``git apply`` it in the tree (the original file's bytes are kept first);
2. run ``pytest -x -q -n 0 -p no:cacheprovider`` on the package's mirror folder (``svgpipe/ident/sindy/x.py`` ->
   ``tests/ident/sindy/``), with a time limit (``--timeout``, default 15 min);
3. ALWAYS put the original file back (its saved bytes; also on Ctrl-C, SIGTERM and errors) and check it matches;
4. once every mutant has had its package run, the package survivors are applied again, one at a time, for the
   end-to-end tests (``tests/test_end_to_end*.py``, ``--e2e-timeout``, default 40 min), so that a deadline leaves
   every mutant with at least its package verdict;
5. record ``killed`` (a non-zero pytest exit: a failure, an error, a collection error; with the stage that killed
   it), ``survived`` (both runs passed), ``survived-package`` (the end-to-end run not done yet) or ``timeout`` (a
   limit hit: reported apart, not counted as killed). ``--resume`` keeps the verdicts already in the results.

Before the mutants the unmutated tree is run once per test folder (``--no-baseline`` skips it; ``--baseline-only
FILE`` does only that, into FILE, e.g. after such a run): a folder that fails unmutated would make every mutant of it
look killed, so its mutants are marked ``baseline-failed`` instead.
Results go to ``results.json`` next to this file after every mutant (a run stopped by ``--stop-at`` or the deadline
keeps what finished). The pytest output of each run is kept in ``logs/`` (not committed).

``--copies N`` runs N workers in parallel, each in its own export of the committed HEAD (``git archive``) under a
temporary folder, so the work tree itself is never mutated; without it the work tree is used, which must then be clean
in the mutated files.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import queue
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import traceback
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
PYTEST_FLAGS = ["-x", "-q", "-n", "0", "-p", "no:cacheprovider"]
E2E_GLOB = "test_end_to_end*.py"

_lock = threading.Lock()
_stop = threading.Event()
_children: set[subprocess.Popen] = set()
_mutated: dict[Path, bytes] = {}  # file -> its original bytes, while a mutant is applied (the safety net at exit)


def target_file(patch: Path) -> str:
    """The one source file a patch changes (its ``+++ b/...`` line)."""
    files = re.findall(r"^\+\+\+ b/(\S+)", patch.read_text(), flags=re.M)
    if len(files) != 1 or not files[0].startswith("svgpipe/"):
        raise ValueError(f"{patch.name}: expected one file under svgpipe/, got {files}")
    return files[0]


def mirror_folder(source: str) -> str:
    """``svgpipe/ident/sindy/x.py`` -> ``tests/ident/sindy``."""
    return str(Path("tests", *Path(source).parts[1:-1]))


def e2e_tests(tree: Path) -> list[str]:
    return sorted(str(p.relative_to(tree)) for p in (tree / "tests").glob(E2E_GLOB))


def run_pytest(tree: Path, targets: list[str], timeout: float, log: Path) -> tuple[str, int | None, float]:
    """('passed' | 'failed' | 'timeout', exit code, seconds) of one pytest run in ``tree``."""
    env = dict(os.environ, PYTHONPATH=str(tree), OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1",
               PYTHONDONTWRITEBYTECODE="1")
    cmd = [sys.executable, "-m", "pytest", *PYTEST_FLAGS, *targets]
    start = time.monotonic()
    with open(log, "w") as out:
        out.write("$ " + " ".join(cmd) + "\n")
        out.flush()
        proc = subprocess.Popen(cmd, cwd=tree, env=env, stdout=out, stderr=subprocess.STDOUT, start_new_session=True)
        with _lock:
            _children.add(proc)
        try:
            rc = proc.wait(timeout=max(1.0, timeout))
        except subprocess.TimeoutExpired:
            _kill(proc)
            return "timeout", None, time.monotonic() - start
        finally:
            with _lock:
                _children.discard(proc)
    return ("passed" if rc == 0 else "failed"), rc, time.monotonic() - start


def _kill(proc: subprocess.Popen) -> None:
    """End the pytest run we started (its own process group: pytest and the workers it spawned)."""
    try:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=20)
    except (ProcessLookupError, subprocess.TimeoutExpired):
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait()


def summary_line(log: Path) -> str:
    """The last non-empty line of a pytest log (its counts)."""
    lines = [x for x in log.read_text(errors="replace").splitlines() if x.strip()]
    return lines[-1][:300] if lines else ""


def run_stage(tree: Path, patch: Path, stage: str, timeout: float, logs: Path, baseline: dict[str, str],
              rec: dict) -> None:
    """Apply ``patch`` in ``tree``, run one stage of its tests (``package``: the mirror folder; ``e2e``: the
    end-to-end tests), put the file back; the outcome goes into ``rec`` (status and per-stage fields)."""
    source = target_file(patch)
    folder = mirror_folder(source)
    path = tree / source
    original = path.read_bytes()
    with _lock:
        _mutated[path] = original
    rec.update(patch=patch.name, file=source, tests=[folder, "tests/" + E2E_GLOB])
    started = time.monotonic()
    try:
        check = subprocess.run(["git", "apply", "--check", str(patch)], cwd=tree, capture_output=True, text=True)
        if check.returncode != 0:
            rec.update(status="not-applied", detail=check.stderr.strip()[:300])
            return
        subprocess.run(["git", "apply", str(patch)], cwd=tree, check=True, capture_output=True)
        if path.read_bytes() == original:
            rec.update(status="not-applied", detail="the patch did not change the file")
            return
        if baseline.get(folder if stage == "package" else "e2e", "passed") != "passed":
            rec.update(status="baseline-failed", stage=stage)
            return
        targets = [folder] if stage == "package" else e2e_tests(tree)
        log = logs / f"{patch.stem}.{stage}.log"
        outcome, rc, secs = run_pytest(tree, targets, timeout, log)
        rec[f"{stage}_seconds"] = round(secs, 1)
        rec[f"{stage}_summary"] = summary_line(log)
        if _stop.is_set():  # our own kill (Ctrl-C, SIGTERM): no verdict
            rec.update(status="interrupted", stage=stage)
        elif outcome == "timeout":
            rec.update(status="timeout", stage=stage)
        elif outcome == "failed":
            rec.update(status="killed", stage=stage, exit_code=rc)
        else:
            rec.update(status="survived" if stage == "e2e" else "survived-package", stage=stage)
    finally:
        path.write_bytes(original)  # ALWAYS back to the original bytes
        rec["reverted"] = path.read_bytes() == original
        with _lock:
            _mutated.pop(path, None)
        rec["seconds"] = round(rec.get("seconds", 0.0) + time.monotonic() - started, 1)


def run_baseline(trees: list[Path], folders: list[str], timeout: float, logs: Path) -> dict[str, dict]:
    """The unmutated tests of each folder (and the end-to-end tests), spread over the trees' workers."""
    jobs: queue.Queue[tuple[str, list[str]]] = queue.Queue()
    for f in [*folders, "e2e"]:
        jobs.put((f, e2e_tests(trees[0]) if f == "e2e" else [f]))
    out: dict[str, dict] = {}

    def worker(tree: Path) -> None:
        while not _stop.is_set():
            try:
                folder, targets = jobs.get_nowait()
            except queue.Empty:
                return
            log = logs / f"baseline.{folder.replace('/', '_')}.log"
            outcome, _, secs = run_pytest(tree, targets, timeout, log)
            outcome = "interrupted" if _stop.is_set() else outcome
            with _lock:
                out[folder] = {"outcome": outcome, "seconds": round(secs, 1), "summary": summary_line(log)}
            print(f"baseline {folder}: {outcome} in {secs:.0f} s", flush=True)

    _run_threads(worker, trees)
    return dict(sorted(out.items()))


def _run_threads(worker, trees: list[Path]) -> None:
    """One worker thread per tree, until all end. Ctrl-C and SIGTERM only set ``_stop`` and end the pytest runs
    (``_on_signal``): each worker then puts its file back and returns."""
    threads = [threading.Thread(target=worker, args=(t,), daemon=True) for t in trees]
    for t in threads:
        t.start()
    while any(t.is_alive() for t in threads):
        time.sleep(0.5)


def _on_signal(signum: int, frame: object) -> None:
    _stop.set()
    try:
        running = list(_children)
    except RuntimeError:  # changed by a worker meanwhile: once more
        running = list(_children)
    for p in running:
        threading.Thread(target=_kill, args=(p,), daemon=True).start()


def restore_all() -> None:
    """Put back every file a worker still has mutated (the workers do it themselves; this is the safety net)."""
    with _lock:
        for path, original in list(_mutated.items()):
            path.write_bytes(original)
            _mutated.pop(path)


FINAL = ("killed", "survived", "timeout")


def summarize(mutants: list[dict]) -> dict:
    done = [m for m in mutants if m.get("status") in FINAL]
    killed = sum(m["status"] == "killed" for m in done)
    return {"run": len(done), "killed": killed, "survived": sum(m["status"] == "survived" for m in done),
            "timeout": sum(m["status"] == "timeout" for m in done),
            "kill_rate": round(killed / len(done), 4) if done else None,
            "package_survivors_without_e2e": sum(m.get("status") == "survived-package" for m in mutants)}


def merge(results_path: Path, others: list[Path]) -> None:
    """Each mutant of ``others`` with a verdict that goes further than the one in ``results_path`` replaces it."""
    res = json.loads(results_path.read_text())
    rank = {"killed": 3, "survived": 3, "timeout": 2, "survived-package": 1}
    by = {m["patch"]: m for m in res["mutants"]}
    for path in others:
        for m in json.loads(path.read_text())["mutants"]:
            if rank.get(m.get("status"), 0) > rank.get(by.get(m["patch"], {}).get("status"), 0):
                by[m["patch"]] = dict(m, merged_from=path.name)
    res["mutants"] = sorted(by.values(), key=lambda m: m["patch"])
    res["summary"] = summarize(res["mutants"])
    res.setdefault("merged", []).extend(p.name for p in others)
    results_path.write_text(json.dumps(res, indent=1) + "\n")


def descriptions(folder: Path = HERE) -> dict[str, str]:
    """patch stem -> the bug it imitates (``folder``'s README.md table)."""
    out = {}
    for line in (folder / "README.md").read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 4 and cells[0].startswith("`") and cells[0].endswith(".patch`"):
            out[cells[0].strip("`")[:-len(".patch")]] = cells[3]
    return out


def markdown(results_path: Path, baseline_path: Path) -> str:
    """The results as markdown: the kill rate, then one row per mutant (survivors first)."""
    res = json.loads(results_path.read_text())
    base = json.loads(baseline_path.read_text())["baseline"] if baseline_path.exists() else res.get("baseline", {})
    desc = descriptions(baseline_path.parent)
    s = res["summary"]
    lines = [f"killed {s['killed']} / run {s['run']} = {100 * (s['kill_rate'] or 0):.1f} % "
             f"({s['survived']} survived, {s['timeout']} timed out); workers {res['workers']}, "
             f"load {' '.join(res['load_at_start'])} at the start, {' '.join(res.get('load_at_end', []))} at the end",
             "",
             "| mutant | status | killed by | seconds | the bug |", "|---|---|---|---|---|"]
    order = {"survived": 0, "survived-package": 1, "timeout": 2, "killed": 3}
    for m in sorted(res["mutants"], key=lambda m: (order.get(m["status"], 3), m["patch"])):
        stem = m["patch"][:-len(".patch")]
        folder = mirror_folder(m["file"])
        by = {"package": folder + "/", "e2e": "end-to-end tests"}.get(m.get("stage", ""), "")
        if m["status"] == "killed" and base.get(folder if m.get("stage") == "package" else "e2e", {}).get(
                "outcome", "passed") == "failed":
            by += " (that folder fails unmutated too)"
        lines.append(f"| `{stem}` | {m['status']} | {by if m['status'] == 'killed' else ''} | {m['seconds']:.0f} | "
                     f"{desc.get(stem, '')} |")
    if base:
        lines += ["", "Unmutated runs (baseline): " + "; ".join(
            f"{k} {v['outcome']} in {v['seconds']:.0f} s" for k, v in base.items())]
    return "\n".join(lines)


def export_head(dest: Path) -> Path:
    """A fresh copy of the committed HEAD (``git archive``) at ``dest``."""
    dest.mkdir(parents=True)
    archive = subprocess.run(["git", "archive", "HEAD"], cwd=ROOT, capture_output=True, check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(dest)], input=archive, check=True)
    return dest


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("patches", nargs="*", help="patch files (default: every *.patch next to this script)")
    ap.add_argument("--timeout", type=float, default=900.0, help="seconds per package run (default 900)")
    ap.add_argument("--e2e-timeout", type=float, default=2400.0, help="seconds per end-to-end run (default 2400)")
    ap.add_argument("--resume", action="store_true",
                    help="keep the verdicts of --results (killed, survived) and run only what is missing")
    ap.add_argument("--copies", type=int, default=0, help="N parallel workers on exports of HEAD (0: the work tree)")
    ap.add_argument("--set", dest="set_name", default="",
                    help="a mutant set: the folder of that name next to this script (default: set 1, this folder)")
    ap.add_argument("--package-only", action="store_true",
                    help="only the package stage; the end-to-end stage of the survivors is left to a --resume run")
    ap.add_argument("--results", type=Path, default=None, help="default: the set's results.json")
    ap.add_argument("--stop-at", help="UTC time HH:MM after which no new mutant is started")
    ap.add_argument("--no-baseline", action="store_true", help="skip the unmutated runs of the test folders")
    ap.add_argument("--baseline-only", type=Path, metavar="JSON",
                    help="only the unmutated runs of the patches' test folders, written to JSON (e.g. after a run "
                         "with --no-baseline; another run may be writing results.json meanwhile)")
    ap.add_argument("--markdown", action="store_true",
                    help="print the results (results.json, and baseline.json if there) as a markdown table; no run")
    ap.add_argument("--merge", type=Path, nargs="+", metavar="JSON",
                    help="fold the verdicts of other runs' results (e.g. end-to-end runs of package survivors started "
                         "in a second process) into --results; no run")
    args = ap.parse_args(argv)
    here = HERE / args.set_name if args.set_name else HERE
    if not here.is_dir():
        ap.error(f"no mutant set {args.set_name!r} ({here} is not a folder)")
    if args.results is None:
        args.results = here / "results.json"
    if args.merge:
        merge(args.results, args.merge)
        return 0
    if args.markdown:
        print(markdown(args.results, here / "baseline.json"))
        return 0

    patches = [Path(p) if Path(p).is_absolute() else (here / p if (here / p).exists() else Path(p).resolve())
               for p in args.patches] or sorted(here.glob("*.patch"))
    logs = here / "logs"
    logs.mkdir(exist_ok=True)
    stop_at = None
    if args.stop_at:
        h, m = map(int, args.stop_at.split(":"))
        now = dt.datetime.now(dt.UTC)
        stop_at = now.replace(hour=h, minute=m, second=0, microsecond=0)

    signal.signal(signal.SIGTERM, _on_signal)
    signal.signal(signal.SIGINT, _on_signal)

    if args.baseline_only:
        folders = sorted({mirror_folder(target_file(p)) for p in patches})
        tmp = Path(tempfile.mkdtemp(prefix="blind_baseline_"))
        try:
            trees = [export_head(tmp / f"tree{i}") for i in range(max(1, args.copies))]
            out = {"started_utc": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
                   "load_at_start": Path("/proc/loadavg").read_text().split()[:3],
                   "baseline": run_baseline(trees, folders, 3 * args.timeout, logs),
                   "finished_utc": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
                   "load_at_end": Path("/proc/loadavg").read_text().split()[:3]}
            args.baseline_only.write_text(json.dumps(out, indent=1) + "\n")
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
        return 0

    tmp = None
    if args.copies > 0:
        tmp = Path(tempfile.mkdtemp(prefix="blind_mutants_"))
        trees = [export_head(tmp / f"tree{i}") for i in range(args.copies)]
    else:
        trees = [ROOT]
    results: dict = {"started_utc": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
                     "pytest": " ".join(PYTEST_FLAGS), "timeout_s": {"package": args.timeout, "e2e": args.e2e_timeout},
                     "workers": len(trees), "load_at_start": Path("/proc/loadavg").read_text().split()[:3],
                     "baseline": {}, "mutants": []}
    records: dict[str, dict] = {}
    if args.resume and args.results.exists():
        old = json.loads(args.results.read_text())
        records = {m["patch"]: m for m in old["mutants"] if m["status"] in ("killed", "survived", "survived-package")}
        results["resumed_from"] = old.get("started_utc")

    def save() -> None:
        with _lock:
            results["mutants"] = sorted((m for m in records.values() if "status" in m), key=lambda m: m["patch"])
            results["summary"] = summarize(results["mutants"])
            args.results.write_text(json.dumps(results, indent=1) + "\n")

    try:
        baseline_status: dict[str, str] = {}
        if not args.no_baseline:
            folders = sorted({mirror_folder(target_file(p)) for p in patches})
            results["baseline"] = run_baseline(trees, folders, 3 * args.timeout, logs)
            baseline_status = {k: v["outcome"] for k, v in results["baseline"].items()}
            save()
        # every mutant's package tests first, then the end-to-end tests of the package survivors: a deadline
        # leaves every mutant with at least its package verdict
        package = [p for p in patches if p.name not in records]
        e2e = [] if args.package_only else [p for p in patches
               if records.get(p.name, {}).get("status") == "survived-package"]

        def take() -> tuple[Path, str] | None:
            with _lock:
                if package:
                    return package.pop(0), "package"
                if e2e:
                    return e2e.pop(0), "e2e"
                return None

        def worker(tree: Path) -> None:
            while not _stop.is_set():
                if stop_at is not None and dt.datetime.now(dt.UTC) >= stop_at:
                    return
                item = take()
                if item is None:
                    return
                p, stage = item
                with _lock:
                    rec = records.setdefault(p.name, {})
                try:
                    run_stage(tree, p, stage, args.timeout if stage == "package" else args.e2e_timeout, logs,
                              baseline_status, rec)
                    if rec["status"] == "survived-package" and not args.package_only:
                        with _lock:
                            e2e.append(p)
                    print(f"{rec['patch']}: {rec['status']} ({stage}, {rec['seconds']:.0f} s)", flush=True)
                    save()
                except Exception:  # the runner's own error: say it, keep the worker going (the file is back)
                    traceback.print_exc()
                    rec.setdefault("status", "runner-error")

        _run_threads(worker, trees)
        if _stop.is_set():
            print("interrupted: the mutated files were put back", file=sys.stderr)
    finally:
        restore_all()
        results["finished_utc"] = dt.datetime.now(dt.UTC).isoformat(timespec="seconds")
        results["load_at_end"] = Path("/proc/loadavg").read_text().split()[:3]
        save()
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
    s = results["summary"]
    print(f"{s['killed']} killed / {s['run']} run ({s['survived']} survived, {s['timeout']} timeout)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
