"""The ``svgpipe`` command line (Typer). Each command parses arguments and delegates; no logic here.

Bad input ends with one line ``error: ...`` naming the file, line or key, and exit code 2.
``--debug`` shows the traceback instead.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import typer

from svgpipe.errors import SvgpipeError

app = typer.Typer(
    help="Interpretable reduced-order models (SINDYc + LPV) of wing-gust and SVG loads from CFD histories.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

Debug = Annotated[bool, typer.Option("--debug", help="Show the full traceback on errors.")]


def _guard(debug: bool, func: Callable[[], Any]) -> Any:
    """Run ``func``; user errors become one line on stderr and exit code 2."""
    try:
        return func()
    except SvgpipeError as exc:
        if debug:
            raise
        print(f"error: {exc}", file=sys.stderr)
        raise typer.Exit(2) from None
    except KeyboardInterrupt:
        print("interrupted; the next run continues from the last complete stage", file=sys.stderr)
        raise typer.Exit(130) from None


@app.command()
def run(
    config: Annotated[Path, typer.Argument(help="Run config (YAML).")],
    until: Annotated[str | None, typer.Option(help="Run the stages up to and including STAGE.")] = None,
    only: Annotated[str | None, typer.Option(help="Run only STAGE (its inputs must exist).")] = None,
    force: Annotated[
        str | None,
        typer.Option(
            "--force",
            flag_value="all",
            metavar="[STAGE]",
            help="Rerun STAGE (or, without a value, every stage) even if cached.",
        ),
    ] = None,
    dry_run: Annotated[bool, typer.Option("--dry-run", help="Show what would run and why; write nothing.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="Print warnings and errors only.")] = False,
    debug: Debug = False,
) -> None:
    """Run a pipeline config: every stage whose inputs, params or code changed since the last run."""

    def go() -> None:
        from svgpipe.config import load_config
        from svgpipe.pipeline.progress import Reporter
        from svgpipe.pipeline.runner import Runner

        cfg = load_config(config)
        Runner(cfg, Reporter(quiet=quiet)).run(until=until, only=only, force=force, dry_run=dry_run)

    _guard(debug, go)


@app.command()
def inspect(
    run_dir: Annotated[Path, typer.Argument(help="A run's output folder (holding manifest.json).")],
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
        import svgpipe.stages  # noqa: F401
        from svgpipe.pipeline.registry import REGISTRY

        width = max((len(n) for n in REGISTRY), default=0)
        for name, stage in REGISTRY.items():
            print(f"{name:<{width}}  {stage.doc}")

    _guard(debug, go)


def main() -> None:
    """Console-script entry point."""
    app()


if __name__ == "__main__":
    main()
