"""The ``svgpipe`` command line (Typer). Each command parses arguments and delegates; no logic here.

Bad input ends with one line ``error: ...`` naming the file, line or key, and exit code 2; an internal
error (a bug of ours inside a stage) with one line naming the stage, and exit code 1. ``--debug`` adds the
traceback; the exit codes stay the same.
"""

from __future__ import annotations

import errno
import sys
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import typer

from svgpipe._version import __version__
from svgpipe.errors import StageError, SvgpipeError, printable

app = typer.Typer(
    help="Interpretable reduced-order models (SINDYc + LPV) of wing-gust and SVG loads from CFD histories.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
    context_settings={"help_option_names": ["-h", "--help"]},
)

Debug = Annotated[bool, typer.Option("--debug", help="Show the full traceback on errors.")]


def _version(value: bool) -> None:
    if value:
        print(f"svgpipe {__version__}")
        raise typer.Exit(0)


@app.callback()
def _main(
    version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True,
                                          help="Print the version and exit.")] = False,
) -> None:
    """Interpretable reduced-order models (SINDYc + LPV) of wing-gust and SVG loads from CFD histories."""


def _guard(debug: bool, func: Callable[[], Any]) -> Any:
    """Run ``func``; a user error becomes one line and exit code 2, an internal error one line and exit code 1
    (with ``--debug`` the traceback is printed first; the exit codes are the same)."""
    try:
        return func()
    except SvgpipeError as exc:
        if debug:
            traceback.print_exc()
        print(printable(f"error: {exc}"), file=sys.stderr)
        raise typer.Exit(2) from None
    except (OSError, RecursionError, MemoryError) as exc:  # the environment (disk, permissions, links), not a bug
        if debug:
            traceback.print_exc()
        print(printable(f"error: {_environment(exc)}"), file=sys.stderr)
        raise typer.Exit(2) from None
    except KeyboardInterrupt:
        print("interrupted; the next run continues from the last complete stage", file=sys.stderr)
        raise typer.Exit(130) from None
    except typer.Exit:
        raise
    except Exception as exc:  # a bug of ours: one line, the traceback only with --debug
        if debug:
            traceback.print_exc()
        if isinstance(exc, StageError) and (isinstance(exc.error, MemoryError) or (
                isinstance(exc.error, OSError) and exc.error.errno in _ENVIRONMENT_ERRNOS)):
            print(printable(f"error: stage '{exc.stage}': {_environment(exc.error)}"), file=sys.stderr)
            raise typer.Exit(2) from None
        message = str(exc) if isinstance(exc, StageError) else f"internal error: {type(exc).__name__}: {exc}"
        print(printable(f"error: {message} (a bug in svgpipe; --debug shows the traceback)"), file=sys.stderr)
        raise typer.Exit(1) from None


_ENVIRONMENT_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EACCES, errno.EPERM, errno.EROFS, errno.ELOOP,
                                 errno.EMFILE, errno.ENAMETOOLONG})
"""Errors of the environment (not of our code) when a stage meets them: exit code 2."""


def _environment(exc: BaseException) -> str:
    """One line for an error of the environment: a full disk, a permission, a symlink loop, memory."""
    if isinstance(exc, OSError):
        where = f"{exc.filename}: " if exc.filename else ""
        return f"{where}{exc.strerror or exc} (the environment: disk space, permissions, links)"
    if isinstance(exc, RecursionError):
        return f"input nested too deeply: {exc}"
    return "out of memory (an input asks for more than this machine has)"


@app.command()
def run(
    config: Annotated[Path, typer.Argument(metavar="CONFIG", help="Run config (YAML).")],
    until: Annotated[str | None, typer.Option(metavar="STAGE",
                                              help="Run the stages up to and including STAGE.")] = None,
    only: Annotated[str | None, typer.Option(metavar="STAGE", help="Run only STAGE (its inputs must exist).")] = None,
    force: Annotated[bool, typer.Option("--force", help="Rerun every selected stage even if cached.")] = False,
    force_stage: Annotated[
        list[str] | None,
        typer.Option("--force-stage", metavar="STAGE", help="Rerun STAGE even if cached (repeatable)."),
    ] = None,
    dry_run: Annotated[bool, typer.Option("--dry-run", help="Show what would run and why; write nothing.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="Print warnings and errors only.")] = False,
    debug: Debug = False,
) -> None:
    """Run a pipeline config: every stage whose inputs, params or code changed since the last run."""

    def go() -> None:
        from svgpipe.pipeline.fastpath import say_nothing_to_do, take_data_hash

        # the dataset hashed on a second core while the stages import (not for --only: a later stage alone
        # may not need the data's hash, and a large dataset would be read for nothing)
        data_hash = take_data_hash(config) if only is None else None
        plain = not (until or only or force or force_stage or dry_run)
        if plain and say_nothing_to_do(config, quiet=quiet, data_hash=data_hash):
            return
        from svgpipe.pipeline import executors

        # the workers start up on the other cores while this process imports the stages; not for --only (one
        # stage, which may map nothing: idle workers' start-up would only compete with it) nor --dry-run
        if not (dry_run or only):
            executors.start_executor(_configured_executor(config))
        try:
            from svgpipe.config import load_config
            from svgpipe.pipeline.progress import Reporter
            from svgpipe.pipeline.runner import Runner

            # --dry-run imports no plugin code; --until validates the params of the stages it runs (and imports
            # their modules) only
            cfg = load_config(config, import_plugins=not dry_run, until=until if only is None else None)
            runner = Runner(cfg, Reporter(quiet=quiet), data_hash=data_hash)
            runner.run(until=until, only=only, force=force, force_stages=force_stage or (), dry_run=dry_run)
        finally:
            executors.close_started()  # (a pool the run did not take over: the config was refused)

    _guard(debug, go)


def _configured_executor(config: Path) -> str:
    """The config's ``executor:`` as written, read before the config is validated (``load_config`` checks it and
    says what is wrong); "local" when the file cannot be read or has none."""
    try:
        import yaml

        raw = yaml.safe_load(config.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, yaml.YAMLError):
        return "local"
    value = raw.get("executor") if isinstance(raw, dict) else None
    return value if isinstance(value, str) else "local"


@app.command()
def inspect(
    run_dir: Annotated[Path, typer.Argument(metavar="RUN_DIR", help="A run's output folder (holding manifest.json).")],
    debug: Debug = False,
) -> None:
    """Show a run's stages: status, hashes, timings, warnings and artifacts with row counts."""

    def go() -> None:
        from svgpipe.pipeline.inspect import describe_run

        print(describe_run(run_dir))

    _guard(debug, go)


@app.command()
def stages(debug: Debug = False) -> None:
    """List the registered stages, one line each."""

    def go() -> None:
        from svgpipe.pipeline.registry import REGISTRY
        from svgpipe.stages import load_all

        load_all()  # (the first lines of the stage functions' docstrings)

        width = max((len(n) for n in REGISTRY), default=0)
        for name, stage in REGISTRY.items():
            print(f"{name:<{width}}  {stage.doc}")

    _guard(debug, go)


@app.command()
def synth(
    preset: Annotated[str, typer.Argument(metavar="PRESET",
                                          help="paper-eq14, paper-eq16, potential, or a truth JSON file.")],
    out_dir: Annotated[Path, typer.Argument(metavar="OUT_DIR",
                                            help="Folder to write the dataset into (must be empty or new).")],
    warts: Annotated[bool, typer.Option("--warts", help="Add real Fluent warts (restarts, junk rows, ...).")] = False,
    noise: Annotated[float, typer.Option(help="Gaussian noise (std) added to C_L and C_M.")] = 0.0,
    seed: Annotated[int, typer.Option(help="Seed of the noise.")] = 0,
    dt: Annotated[float, typer.Option(help="Time step in s.")] = 1e-3,
    design: Annotated[str, typer.Option(help="full (Table 4 + SVG cases) or reduced (a few cases).")] = "full",
    overwrite: Annotated[bool, typer.Option("--overwrite", help="Replace a non-empty OUT_DIR.")] = False,
    structure: Annotated[str, typer.Option(help="free (Eq. 1), prescribed (sinusoidal plunge and pitch during the "
                                                "gusts) or clamped (no motion).")] = "free",
    fmt: Annotated[str, typer.Option("--format", help="fluent (report files) or openfoam (forceCoeffs "
                                                      "postProcessing folders).")] = "fluent",
    turbulence: Annotated[str | None, typer.Option(
        "--turbulence", help="Also fly records of continuous vertical turbulence, von-karman or dryden (listed in "
                             "turbulence.csv, held out of cases.csv).")] = None,
    turbulence_intensity: Annotated[str, typer.Option(
        help="light, moderate or severe (MIL-F-8785C: sigma_w = 0.1 W_20) or sigma_w in m/s.")] = "moderate",
    turbulence_altitude: Annotated[float, typer.Option(
        help="m above ground (< 304.8): the low-altitude scale length L_w = altitude.")] = 150.0,
    turbulence_scale: Annotated[float | None, typer.Option(
        help="Scale length L in m instead (762 for CS-25.341(b)).")] = None,
    turbulence_duration: Annotated[float, typer.Option(help="s per turbulence record.")] = 30.0,
    turbulence_records: Annotated[int, typer.Option(help="Number of turbulence records (seeds (seed, 0..)).")] = 2,
    debug: Debug = False,
) -> None:
    """Write a synthetic CFD-like dataset with a known answer (cases.csv, Fluent or OpenFOAM files, truth.json)."""

    def go() -> None:
        from svgpipe.synth.generate import TurbulenceRecords, synthesize

        if design not in ("full", "reduced"):
            raise SvgpipeError(f"--design {design}: expected full or reduced")
        if structure not in ("free", "prescribed", "clamped"):
            raise SvgpipeError(f"--structure {structure}: expected free, prescribed or clamped")
        if fmt not in ("fluent", "openfoam"):
            raise SvgpipeError(f"--format {fmt}: expected fluent or openfoam")
        turb = None if turbulence is None else TurbulenceRecords(
            turbulence, turbulence_intensity, turbulence_altitude, turbulence_scale, turbulence_duration,
            turbulence_records)
        summary = synthesize(preset, out_dir, warts=warts, noise=noise, seed=seed, dt=dt,
                             design=design, overwrite=overwrite, structure=structure,  # type: ignore[arg-type]
                             fmt=fmt, turbulence=turb)  # type: ignore[arg-type]
        print(f"wrote {len(summary.case_ids)} cases ({summary.n_rows} rows, {len(summary.files)} files) "
              f"to {summary.out_dir} in {summary.elapsed_s:.1f} s")

    _guard(debug, go)


@app.command()
def simulate(
    model: Annotated[Path, typer.Argument(metavar="MODEL", help="A gust-model file (svgpipe.sindyc/1 JSON).")],
    out: Annotated[Path, typer.Option("--out", help="Output table: .csv or .parquet.")],
    gust_k: Annotated[float | None, typer.Option("--gust-k", help="Gust reduced frequency k = pi b / H.")] = None,
    gust_sign: Annotated[str, typer.Option("--gust-sign", help="+ (up) or - (down).")] = "+",
    amplitude: Annotated[float, typer.Option(help="Gust amplitude A_g in m/s.")] = 7.62,
    gust_t0: Annotated[float, typer.Option("--gust-t0", help="Time the gust front reaches the LE, s.")] = 0.0,
    duration: Annotated[float | None, typer.Option(help="Simulated time in s (default 2H/u_inf + 1 s).")] = None,
    dt: Annotated[float | None, typer.Option(help="Time step in s.")] = None,
    lpv: Annotated[Path | None, typer.Option("--lpv", help="An SVG LPV model file (svgpipe.lpv/1).")] = None,
    svg: Annotated[str | None, typer.Option("--svg", help="SVG schedule: ramp, step or a CSV file (t, theta_svg "
                                                          "in deg).")] = None,
    motion: Annotated[Path | None, typer.Option("--motion", help="Measured motion CSV (t, h, theta) for a model "
                                                                "identified with prescribed motion.")] = None,
    debug: Debug = False,
) -> None:
    """Simulate the coupled ROM (structure + gust model [+ SVG LPV model]) from zero initial condition."""

    def go() -> None:
        from svgpipe.commands.simulate import run_simulate

        if gust_sign not in ("+", "-"):
            raise SvgpipeError(f"--gust-sign {gust_sign}: expected + or -")
        frame = run_simulate(model, gust_k=gust_k, sign=1 if gust_sign == "+" else -1, amplitude=amplitude,
                             gust_t0=gust_t0, duration=duration, dt=dt, lpv=lpv, svg=svg, motion=motion,
                             out=out)
        print(f"wrote {len(frame)} rows to {out}")

    _guard(debug, go)


@app.command()
def control(
    run_dir: Annotated[Path, typer.Argument(metavar="RUN_DIR", help="A run's output folder (models/controller.json).")],
    out: Annotated[Path, typer.Option("--out", help="Output table: .csv or .parquet.")],
    gust_k: Annotated[float, typer.Option("--gust-k", help="Gust reduced frequency k = pi b / H.")],
    gust_sign: Annotated[str, typer.Option("--gust-sign", help="+ (up) or - (down).")] = "+",
    amplitude: Annotated[float, typer.Option(help="Gust amplitude A_g in m/s.")] = 7.62,
    controller: Annotated[str, typer.Option(help="mpc, on-off, open-loop or optimal.")] = "mpc",
    preview_distance: Annotated[float | None, typer.Option("--preview-distance", help="MPC gust preview, m "
                                                           "(default: the controller file's).")] = None,
    truth: Annotated[Path | None, typer.Option("--truth", help="A truth JSON as the plant (default: the run's "
                                                              "coupled ROM).")] = None,
    debug: Debug = False,
) -> None:
    """Closed-loop gust-load alleviation: the run's controller on the coupled ROM in a 1-cos gust."""

    def go() -> None:
        from svgpipe.commands.control import run_control

        if gust_sign not in ("+", "-"):
            raise SvgpipeError(f"--gust-sign {gust_sign}: expected + or -")
        frame, m = run_control(run_dir, gust_k=gust_k, sign=1 if gust_sign == "+" else -1, out=out,
                               amplitude=amplitude, controller=controller, preview_distance=preview_distance,
                               truth=truth)
        print(f"wrote {len(frame)} rows to {out}: peak |dCL| {m['peak_dCL']:.4g}, peak h {m['peak_h']:.4g} m, "
              f"SVG travel {m['svg_travel_deg']:.0f} deg, {m['violations']} limit violations")

    _guard(debug, go)


@app.command()
def export(
    run_dir: Annotated[Path, typer.Argument(metavar="RUN_DIR", help="A run's output folder (models/).")],
    out: Annotated[Path, typer.Argument(metavar="OUT", help="Output file: .mat or .fmu.")],
    fmt: Annotated[str | None, typer.Option("--format", help="mat (linear ROM + frozen LPV systems) or fmu "
                                                             "(FMI 2.0 FMU); default from OUT's extension.")] = None,
    which: Annotated[str, typer.Option("--model", help="min_aic or overfit.")] = "min_aic",
    no_lpv: Annotated[bool, typer.Option("--no-lpv", help="Leave the SVG LPV model out.")] = False,
    grid: Annotated[int, typer.Option("--grid", help="mat: frozen LPV systems per scheduling signal.")] = 11,
    debug: Debug = False,
) -> None:
    """Export a run's models for other tools: a MATLAB .mat file or an FMI 2.0 FMU (see export-fmu)."""

    def go() -> None:
        from svgpipe.commands.export_fmu import run_export

        print(run_export(run_dir, out, fmt=fmt, which=which, lpv=not no_lpv, n_grid=grid, version=__version__))

    _guard(debug, go)


@app.command("export-fmu")
def export_fmu(
    run_dir: Annotated[Path, typer.Argument(metavar="RUN_DIR", help="A run's output folder (models/).")],
    out: Annotated[Path, typer.Argument(metavar="OUT.fmu", help="The FMU to write.")],
    which: Annotated[str, typer.Option("--model", help="min_aic or overfit.")] = "min_aic",
    no_lpv: Annotated[bool, typer.Option("--no-lpv", help="Leave the SVG LPV model out.")] = False,
    debug: Debug = False,
) -> None:
    """The coupled ROM as an FMI 2.0 FMU (model exchange + co-simulation, C source, compiled for this platform)."""

    def go() -> None:
        from svgpipe.commands.export_fmu import run_export

        print(run_export(run_dir, out, fmt="fmu", which=which, lpv=not no_lpv, version=__version__))

    _guard(debug, go)


@app.command()
def report(
    run_dir: Annotated[Path, typer.Argument(metavar="RUN_DIR", help="A run's output folder.")],
    debug: Debug = False,
) -> None:
    """Render a run's report again (report/index.html, figures, model copies) through the runner, from its artifacts."""

    def go() -> None:
        from svgpipe.commands.report import rerender_report

        print(f"wrote {rerender_report(run_dir)}")

    _guard(debug, go)


def main() -> None:
    """Entry point (the console script is :func:`svgpipe.__main__.main`, which answers a no-op rerun first)."""
    app()


if __name__ == "__main__":
    main()
