"""``svgpipe report RUN_DIR``: render a run's report again, through the runner, from the artifacts on disk.

The report stage reruns with the run's own config (named in its manifest), so its outputs are recorded in the
manifest like any stage's and the next ``svgpipe run`` finds it cached; nothing else is recomputed.
"""

from __future__ import annotations

from pathlib import Path

from svgpipe.config import load_config
from svgpipe.errors import InputError
from svgpipe.pipeline.manifest import load_manifest
from svgpipe.pipeline.progress import Reporter
from svgpipe.pipeline.runner import Runner

REPORT_STAGE = "report"


def rerender_report(run_dir: str | Path, *, quiet: bool = True) -> Path:
    """Rerun the ``report`` stage of the run in ``run_dir``; returns ``report/index.html``."""
    run = Path(run_dir)
    if not (run / "manifest.json").is_file():
        raise InputError("not a svgpipe run directory (no manifest.json): run the pipeline first "
                         "(svgpipe run CONFIG)", file=run)
    config = load_manifest(run).get("config")
    if not config or not Path(config).is_file():
        raise InputError(f"the run's config ({config or 'not recorded'}) is not there any more: give it to "
                         "`svgpipe run CONFIG --only report`", file=run / "manifest.json", key="config")
    spec = load_config(config)
    if spec.output_dir.resolve() != run.resolve():
        raise InputError(f"the run's config now writes to {spec.output_dir}, not to this run directory: use "
                         "`svgpipe run CONFIG --only report`", file=config, key="output")
    if REPORT_STAGE not in spec.pipeline.stage_names:
        raise InputError(f"pipeline '{spec.pipeline.name}' has no report stage", file=config, key="pipeline")
    Runner(spec, Reporter(quiet=quiet)).run(only=REPORT_STAGE, force_stages=[REPORT_STAGE])
    return run / "report" / "index.html"
