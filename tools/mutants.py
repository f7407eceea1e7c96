"""Mutation testing of svgpipe's domain packages: each module against its OWN test files only (mutmut 2.5).

    make mutants                                   # physics, ident, control, stages; the score per module at the end
    .venv/bin/python tools/mutants.py physics      # one package
    .venv/bin/python tools/mutants.py physics/indicial.py ident/sindy/criteria.py --max-minutes 10
    .venv/bin/python tools/mutants.py --list       # the modules and the test files each one is run against
    .venv/bin/python tools/mutants.py --report     # the last figures again, from the saved caches

Not part of CI (too slow: one pytest run per mutant). A mutant counts as killed when its test files fail
(any non-zero pytest exit code, collection errors included; mutmut 2 alone counts only exit code 1), as
survived when they pass. Results (mutmut's cache per module, the survivors' diffs) are kept under
``runs/mutants/``; docs/MUTANTS.md lists the survivors judged equivalent, with the reason.

mutmut mutates the source file IN PLACE while it runs; this script keeps a copy of the original and writes it
back when the module is done, interrupted or over its time limit. Run it in a clean work tree.
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "runs" / "mutants"
PACKAGES = ("physics", "ident", "control", "stages")
PYTEST_ARGS = ("-x", "-q", "-p", "no:xdist", "-p", "no:cacheprovider", "-m", "not slow", "--no-header")

# module -> test files, where the name alone does not say it (first the fast, sensitive ones: pytest -x stops
# at the first failure, so a killed mutant costs one failing test)
EXTRA_TESTS: dict[str, tuple[str, ...]] = {
    "physics/indicial.py": ("tests/physics/test_literature.py", "tests/physics/test_indicial.py"),
    "physics/reference.py": ("tests/physics/test_reference.py", "tests/physics/test_literature.py"),
    "physics/potential_flow.py": ("tests/physics/test_literature.py", "tests/physics/test_potential_flow.py"),
    "physics/structure.py": ("tests/physics/test_structure.py",),  # Eq. 1 written out by hand there
    "physics/rom_types.py": ("tests/physics/test_rom_types.py", "tests/physics/test_rom_textbook.py",
                             "tests/physics/test_rom.py"),
    "physics/rom_equations.py": ("tests/physics/test_rom_inputs.py", "tests/physics/test_rom_textbook.py",
                                 "tests/physics/test_rom.py"),
    "physics/rom.py": ("tests/physics/test_rom_inputs.py", "tests/physics/test_rom_textbook.py",
                       "tests/physics/test_rom.py"),
    "physics/rom_gust.py": ("tests/physics/test_rom_gust.py", "tests/physics/test_rom_textbook.py"),
    # ident/: the property tests (issue 33) first, then the module's own tests
    "ident/sindy/criteria.py": ("tests/ident/sindy/test_criteria_properties.py",
                                "tests/ident/sindy/test_resolution_floor_properties.py",
                                "tests/ident/sindy/test_criteria.py", "tests/ident/sindy/test_criteria_effective.py"),
    "ident/sindy/criterion_registry.py": ("tests/ident/sindy/test_criteria_properties.py",
                                          "tests/ident/sindy/test_criterion_registry.py"),
    "ident/sindy/integral_form.py": ("tests/ident/sindy/test_integral_form_properties.py",
                                     "tests/ident/sindy/test_integral_form.py"),
    "ident/sindy/indicial_fit.py": ("tests/ident/sindy/test_indicial_fit_properties.py",
                                    "tests/ident/sindy/test_indicial_fit.py"),
    "ident/sindy/admissibility.py": ("tests/ident/sindy/test_admissibility_properties.py",
                                     "tests/ident/sindy/test_admissibility.py"),
    "ident/lpv/choice.py": ("tests/ident/lpv/test_choice_judge_properties.py",
                            "tests/ident/lpv/test_choice_properties.py", "tests/ident/lpv/test_choice.py"),
    "ident/lpv/core.py": ("tests/ident/lpv/test_core.py", "tests/ident/lpv/test_fit.py",
                          "tests/ident/lpv/test_fit_default_p_range_properties.py"),
    "ident/sindy/indicial_varpro.py": ("tests/ident/sindy/test_indicial_varpro_definitions.py",
                                       "tests/ident/sindy/test_indicial_varpro.py"),
    "ident/sindy/bagging.py": ("tests/ident/sindy/test_bagging_definitions.py",
                               "tests/ident/sindy/test_bagging_properties.py", "tests/ident/sindy/test_bagging.py"),
    "ident/sindy/parsimony.py": ("tests/ident/sindy/test_parsimony_properties.py",
                                 "tests/ident/sindy/test_parsimony.py"),
    "ident/signals/differentiation_choice.py": ("tests/ident/signals/test_differentiation_choice_properties.py",
                                                "tests/ident/signals/test_differentiation_choice.py"),
    # group_importance (the Wald statistic of the backward search): its own property tests (test_select.py, which
    # runs the search, killed none of its mutants and costs minutes per survivor under load)
    "ident/lpv/criteria.py": ("tests/ident/lpv/test_criteria_properties.py",
                              "tests/ident/lpv/test_group_importance_formula_properties.py",
                              "tests/ident/lpv/test_criteria_outputs_properties.py",
                              "tests/ident/lpv/test_group_importance_properties.py",
                              "tests/ident/lpv/test_criteria.py"),
    "ident/lpv/criterion_registry.py": ("tests/ident/lpv/test_criteria_properties.py",
                                        "tests/ident/lpv/test_criterion_registry.py"),
    # select.py: its property tests (test_select.py runs whole searches on synthesized datasets: 2-3 min per
    # survivor under load; the orchestration properties run a 5 s selection on a tiny known problem)
    "ident/lpv/select.py": ("tests/ident/lpv/test_select_orchestration_properties.py",
                            "tests/ident/lpv/test_select_properties.py"),
    "ident/lpv/search.py": ("tests/ident/lpv/test_search_properties.py", "tests/ident/lpv/test_select_properties.py",
                            "tests/ident/lpv/test_search.py"),
    "ident/sindy/screening.py": ("tests/ident/sindy/test_screening_properties.py",
                                 "tests/ident/sindy/test_screening.py"),
    # control/: few modules have a test file of their name; the closed-loop objects are tested together
    "control/kalman.py": ("tests/control/test_kalman_properties.py", "tests/control/test_controllers.py"),
    "control/estimation.py": ("tests/control/test_kalman_properties.py", "tests/control/test_controllers.py"),
    "control/metrics.py": ("tests/control/test_metrics_properties.py", "tests/control/test_controllers.py"),
    "control/mpc.py": ("tests/control/test_mpc_step_definitions.py", "tests/control/test_mpc_contract_properties.py",
                       "tests/control/test_mpc_properties.py", "tests/control/test_preview_properties.py",
                       "tests/control/test_mpc_alignment.py", "tests/control/test_controllers.py"),
    "control/prediction.py": ("tests/control/test_prediction_definitions.py", "tests/control/test_prediction.py"),
    "control/lqr.py": ("tests/control/test_lqr_definitions.py", "tests/control/test_lqr.py"),
    "control/plant.py": ("tests/control/test_plant_motion_definitions.py", "tests/control/test_plant.py"),
    "control/closed_loop.py": ("tests/control/test_closed_loop_definitions.py",
                               "tests/control/test_preview_properties.py", "tests/control/test_controllers.py"),
    "control/turbulence_metrics.py": ("tests/control/test_turbulence_metrics_definitions.py",
                                      "tests/control/test_turbulence_metrics.py"),
    "control/baselines.py": ("tests/control/test_baselines_definitions.py", "tests/control/test_controllers.py"),
    "control/robustness.py": ("tests/control/test_robustness_definitions.py",
                              "tests/control/test_turbulence_metrics.py"),
    "control/optimal.py": ("tests/control/test_optimal_definitions.py", "tests/control/test_controllers.py"),
    "control/svg.py": ("tests/control/test_svg_definitions.py", "tests/control/test_svg.py"),
    "control/campaign.py": ("tests/control/test_campaign_definitions.py", "tests/control/test_controllers.py"),
    "control/build.py": ("tests/control/test_campaign_definitions.py", "tests/control/test_svg.py"),
    "control/turbulence_study.py": ("tests/control/test_campaign_definitions.py",
                                    "tests/control/test_turbulence_study.py"),
    "control/qp.py": ("tests/control/test_qp_definitions.py", "tests/control/test_controllers.py"),
    "control/disturbance.py": ("tests/control/test_disturbance_definitions.py",
                               "tests/control/test_turbulence_metrics.py", "tests/control/test_controllers.py"),
    # the sensor (test_preview_properties.py is the closed loop's preview, not the sensor's)
    "control/preview.py": ("tests/control/test_preview_sensor_properties.py", "tests/control/test_preview.py"),
    "stages/library.py": ("tests/stages/test_library_definitions.py", "tests/stages/test_library.py"),
    "stages/differentiate.py": ("tests/stages/test_differentiate_definitions.py",
                                "tests/stages/test_differentiate.py",
                                "tests/stages/test_differentiate_auto_contract.py"),
    "stages/ingest.py": ("tests/stages/test_ingest_definitions.py", "tests/stages/test_ingest.py"),
    "stages/sindy_grid.py": ("tests/stages/test_sindy_grid_definitions.py", "tests/stages/test_sindy_grid_glue.py",
                             "tests/stages/test_sindy_grid.py"),
    "stages/export.py": ("tests/stages/test_export_definitions.py", "tests/stages/test_export.py"),
    "stages/report.py": ("tests/stages/test_report_definitions.py", "tests/stages/test_report.py"),
    "stages/lpv.py": ("tests/stages/test_lpv_definitions.py", "tests/stages/test_lpv_settings.py",
                      "tests/stages/test_lpv.py"),
    "stages/lti.py": ("tests/stages/test_lti.py",),
    "stages/residuals.py": ("tests/stages/test_residuals.py",),
    "stages/steady.py": ("tests/stages/test_steady_definitions.py", "tests/stages/test_steady.py"),
    "stages/control.py": ("tests/stages/test_control_turbulence_defaults.py",
                          "tests/stages/test_control_glue_properties.py", "tests/stages/test_control_properties.py",
                          "tests/stages/test_control_params_properties.py", "tests/stages/test_control.py"),
}
STATUSES = ("ok_killed", "bad_timeout", "ok_suspicious", "bad_survived", "skipped", "untested")


def modules(package: str) -> list[str]:
    """The modules of svgpipe/<package> (paths relative to svgpipe/), smallest first, without __init__."""
    files = [p for p in (ROOT / "svgpipe" / package).rglob("*.py") if p.name != "__init__.py"]
    return [str(p.relative_to(ROOT / "svgpipe")) for p in sorted(files, key=lambda p: (p.stat().st_size, p.name))]


def tests_for(module: str) -> list[str]:
    """The test files a module is checked against: EXTRA_TESTS, else tests/<package>/test_<name>.py."""
    if module in EXTRA_TESTS:
        return [t for t in EXTRA_TESTS[module] if (ROOT / t).is_file()]
    package, name = Path(module).parent, Path(module).stem
    candidate = ROOT / "tests" / package / f"test_{name}.py"
    return [str(candidate.relative_to(ROOT))] if candidate.is_file() else []


def _die_with_parent() -> None:
    """In the child before exec: SIGKILL when the parent dies (Linux prctl PR_SET_PDEATHSIG; elsewhere nothing)."""
    if sys.platform.startswith("linux"):
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # 1 = PR_SET_PDEATHSIG


def run_pytest(tests: list[str]) -> int:
    """The mutmut runner: 0 when the tests pass, 1 for ANY failure (collection errors and crashes too).

    No bytecode is written (PYTHONDONTWRITEBYTECODE, as mutmut sets it too), so that no .pyc of a mutant is
    ever imported in place of the current one. On Linux pytest dies with this runner: mutmut kills the runner of
    a mutant past its time limit, and without that its pytest (an infinite loop, say) ran on, orphaned, taking a
    core from every later run (2026-12-25: four of control/optimal.py's, for an hour)."""
    env = {**os.environ, "PYTHONDONTWRITEBYTECODE": "1"}
    rc = subprocess.call([sys.executable, "-m", "pytest", *PYTEST_ARGS, *tests], cwd=ROOT, env=env,
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, preexec_fn=_die_with_parent)
    return 0 if rc == 0 else 1


def mutmut_command() -> list[str]:
    """mutmut beside this interpreter (``make mutants`` installs it into the venv), else ``python -m mutmut``
    (mutmut installed elsewhere on PYTHONPATH, e.g. ``pip install --target``)."""
    beside = Path(sys.executable).with_name("mutmut")
    return [str(beside)] if beside.is_file() else [sys.executable, "-m", "mutmut"]


def cache_path(module: str) -> Path:
    return OUT / (module.replace("/", ".").removesuffix(".py") + ".mutmut-cache")


def counts(cache: Path) -> dict[str, int]:
    """Mutants per status in a mutmut 2 cache (sqlite); ``stale``: the survivors among them not re-tested against
    the tests of the last run (a run stopped by its time limit leaves earlier survivors as they were)."""
    out = dict.fromkeys((*STATUSES, "stale"), 0)
    if cache.is_file():
        with sqlite3.connect(cache) as db:
            for status, n in db.execute("select status, count(*) from Mutant group by status"):
                out[status] = n
            last = db.execute("select value from MiscData where key = 'hash_of_tests'").fetchone()
            if last is not None:
                out["stale"] = db.execute("select count(*) from Mutant where status = 'bad_survived' and "
                                          "tested_against_hash != ?", last).fetchone()[0]
    return out


def score(c: dict[str, int]) -> float | None:
    """(killed + timeout + suspicious) / tested, in %; None when nothing was tested. mutmut's "suspicious": the
    tests FAILED, only slower than its baseline allows -- killed (counted as not killed before 2026-12-25)."""
    tested = c["ok_killed"] + c["bad_timeout"] + c["ok_suspicious"] + c["bad_survived"]
    return None if tested == 0 else 100.0 * (c["ok_killed"] + c["bad_timeout"] + c["ok_suspicious"]) / tested


def survivors(cache: Path) -> list[int]:
    with sqlite3.connect(cache) as db:
        return [i for (i,) in db.execute("select id from Mutant where status = 'bad_survived' order by id")]


def mutate(module: str, max_minutes: float) -> dict[str, int]:
    """Run mutmut on one module (its cache restored from runs/mutants/, saved back there)."""
    source = ROOT / "svgpipe" / module
    tests = tests_for(module)
    cache = cache_path(module)
    work_cache = ROOT / ".mutmut-cache"
    if not tests:
        print(f"{module}: no test files, skipped", flush=True)
        return dict.fromkeys((*STATUSES, "stale"), 0)
    original = source.read_bytes()
    if cache.is_file():
        shutil.copy2(cache, work_cache)
    elif work_cache.exists():
        work_cache.unlink()
    runner = " ".join([sys.executable, str(Path(__file__).resolve()), "--pytest", *tests])
    cmd = [*mutmut_command(), "run", "--paths-to-mutate", f"svgpipe/{module}",
           "--tests-dir", str(Path(tests[0]).parent), "--runner", runner, "--simple-output", "--no-progress"]
    print(f"{module}: mutmut against {' '.join(tests)} (limit {max_minutes:g} min)", flush=True)
    t0 = time.monotonic()
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    try:
        proc.wait(timeout=60 * max_minutes)
    except subprocess.TimeoutExpired:
        print(f"{module}: time limit reached, stopping (the untested mutants stay untested)", flush=True)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGTERM)
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
        if source.read_bytes() != original:
            source.write_bytes(original)
            print(f"{module}: restored the original source", flush=True)
        backup = source.with_name(source.name + ".bak")  # mutmut's own copy
        if backup.is_file() and backup.read_bytes() == original:
            backup.unlink()
        OUT.mkdir(parents=True, exist_ok=True)
        if work_cache.is_file():
            shutil.move(work_cache, cache)
    c = counts(cache)
    _write_survivors(module, cache)
    print(f"{module}: {_line(c)} ({time.monotonic() - t0:.0f} s)", flush=True)
    return c


def _write_survivors(module: str, cache: Path) -> None:
    """runs/mutants/<module>.survivors.txt: the diff of every surviving mutant."""
    if not cache.is_file():
        return
    ids = survivors(cache)
    text = []
    work_cache = ROOT / ".mutmut-cache"
    shutil.copy2(cache, work_cache)
    try:
        for i in ids:
            show = subprocess.run([*mutmut_command(), "show", str(i)], cwd=ROOT,
                                  capture_output=True, text=True)
            text.append(f"# mutant {i}\n{show.stdout.strip()}\n")
    finally:
        work_cache.unlink()
    cache.with_suffix(".survivors.txt").write_text("\n".join(text))


def _line(c: dict[str, int]) -> str:
    s = score(c)
    return (f"killed {c['ok_killed']}, timeout {c['bad_timeout']}, survived {c['bad_survived']} (not re-tested "
            f"against the last tests: {c['stale']}), suspicious {c['ok_suspicious']}, untested {c['untested']}, "
            f"score {'-' if s is None else f'{s:.1f} %'}")


def report(mods: list[str]) -> None:
    """The score per module and per package, from the saved caches."""
    total: dict[str, dict[str, int]] = {}
    print(f"\n{'module':34s} {'killed':>6s} {'timeout':>7s} {'survived':>8s} {'(stale)':>7s} {'untested':>8s} "
          f"{'score':>7s}")
    for m in mods:
        c = counts(cache_path(m))
        s = score(c)
        print(f"{m:34s} {c['ok_killed']:6d} {c['bad_timeout']:7d} {c['bad_survived']:8d} {c['stale']:7d} "
              f"{c['untested']:8d} {'-' if s is None else f'{s:6.1f}%':>7s}")
        pkg = total.setdefault(m.split("/")[0], dict.fromkeys((*STATUSES, "stale"), 0))
        for k in pkg:
            pkg[k] += c[k]
    for pkg, c in total.items():
        print(f"{pkg + '/ (all modules)':34s} {_line(c)}")


def _stop(signum: int, _frame: object) -> None:
    """SIGTERM/SIGHUP: unwind like Ctrl-C, so that the module being mutated is restored."""
    raise KeyboardInterrupt(f"signal {signum}")


def main(argv: list[str] | None = None) -> int:
    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGHUP, _stop)
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("targets", nargs="*", help="packages (physics, ident, control, stages) or modules (physics/rom.py)")
    ap.add_argument("--max-minutes", type=float, default=30.0, help="time limit per module (default 30)")
    ap.add_argument("--list", action="store_true", help="list the modules and their test files, run nothing")
    ap.add_argument("--report", action="store_true", help="print the saved figures, run nothing")
    ap.add_argument("--pytest", nargs="+", metavar="TEST", help=argparse.SUPPRESS)  # mutmut's runner
    args = ap.parse_args(argv)
    if args.pytest:
        return run_pytest(args.pytest)
    mods: list[str] = []
    for target in args.targets or PACKAGES:
        mods += modules(target) if target in PACKAGES else [target.removeprefix("svgpipe/")]
    if args.list:
        for m in mods:
            print(f"{m:34s} {' '.join(tests_for(m)) or '(no test files)'}")
        return 0
    if not args.report:
        try:
            for m in mods:
                mutate(m, args.max_minutes)
        except KeyboardInterrupt:
            print("interrupted: the module being mutated was restored; figures so far:", flush=True)
            report(mods)
            return 130
    report(mods)
    return 0


if __name__ == "__main__":
    sys.exit(main())
