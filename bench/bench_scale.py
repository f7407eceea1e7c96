"""Scale: a dataset 10x the demo (200 gust cases) through ``sindy-grid`` on each executor, ratios to ``local``.

Data: ``svgpipe synth`` of the paper's Eq. 14 (the ``synthesize`` API with a design of 100 reduced frequencies
k in [0.05, 2], log-spaced, both signs, front at 0.08 s, 0.5 s tail: about 10x the demo's samples), noise 5e-4;
the gust pipeline up to ``library`` once, then ``sindy-grid`` (a coarser grid than the demo's, 11 thresholds x 5
alphas per equation, and Eq. 11, to stay within the budget; each fold evaluates 26 cases) run
with ``executor: local``, ``processes:2`` and ``dask`` (a ``LocalCluster`` of 2 single-threaded workers), the
stage's wall time from the run manifest (process-pool and cluster start-up included: what a user waits for).
The three runs must select the same model (the executor never changes a result).

    .venv/bin/python -m bench.bench_scale
"""

from __future__ import annotations

import json
import tempfile
import textwrap
from pathlib import Path

import numpy as np

from bench.results import record
from svgpipe.config import load_config
from svgpipe.pipeline.progress import Reporter
from svgpipe.pipeline.runner import Runner
from svgpipe.synth.design import PAPER_GUST_AMPLITUDE, Design, GustCase, SteadyCase
from svgpipe.synth.generate import synthesize

ROOT = Path(__file__).resolve().parent.parent
N_K = 100  # reduced frequencies; x 2 signs = 200 gust cases
EXECUTORS = ("local", "processes:2", "dask")
CONFIG = """\
pipeline: {pipeline}
data: {data}
output: {output}
executor: {executor}
ingest:
  columns: {{CL: cl, CM: cm, h: heave, theta: pitch, theta_svg: svg-angle}}
  units: {{h: m, theta: rad, theta_svg: deg}}
steady: {{source: steady-case}}
sindy-grid:
  threshold: {{logspace: [-4, 1, 11]}}
  alpha: {{logspace: [-8, 0, 5]}}
  criterion: eq11
"""


def design() -> Design:
    ks = np.logspace(np.log10(0.05), np.log10(2.0), N_K)
    gust = tuple(GustCase(f"gust_{i:03d}_{'pos' if s > 0 else 'neg'}", float(k), s, PAPER_GUST_AMPLITUDE, 0.08, 0.5)
                 for i, k in enumerate(ks) for s in (1, -1))
    return Design("scale", gust, (), (SteadyCase("steady", 0.5),))


def run(tmp: Path, executor: str, **kwargs: object) -> dict:
    path = tmp / f"config-{executor.replace(':', '-')}.yaml"
    path.write_text(textwrap.dedent(CONFIG.format(pipeline=ROOT / "svgpipe" / "pipelines" / "gust.yaml",
                                                  data=tmp / "data", output=tmp / "run", executor=executor)))
    Runner(load_config(path), Reporter(quiet=True)).run(**kwargs)
    return json.loads((tmp / "run" / "manifest.json").read_text())


def main() -> None:
    with tempfile.TemporaryDirectory(prefix="bench_scale_") as name:
        tmp = Path(name)
        summary = synthesize("paper-eq14", tmp / "data", noise=5e-4, dt=1e-3, design=design())
        run(tmp, "local", until="library")
        times, models = {}, {}
        for executor in EXECUTORS:
            manifest = run(tmp, executor, only="sindy-grid", force_stages=["sindy-grid"])
            times[executor] = manifest["stages"]["sindy-grid"]["wall_time_s"]
            m = json.loads((tmp / "run" / "models" / "gust_min_aic.json").read_text())
            models[executor] = m["coefficients"]
        notes = manifest["stages"]["sindy-grid"]["notes"]
    same = all(models[e] == models["local"] for e in EXECUTORS)
    note = (f"{len(summary.case_ids) - 1} gust cases, {summary.n_rows} rows (the demo: 16 cases); distinct models "
            f"per fold {notes.get('distinct_models_per_fold')}, simulated nonlinearly "
            f"{notes.get('models_simulated_nonlinearly_per_fold')}; same model on every executor: {same}")
    for executor in EXECUTORS[1:]:
        record(f"scale.sindy_grid_200_cases_{executor.split(':')[0]}", times[executor], "s",
               baseline=times["local"], baseline_name="executor: local", note=f"executor: {executor}; {note}")
    record("scale.same_model_on_every_executor", float(same), "bool", note=note)


if __name__ == "__main__":
    main()
