"""Benchmark: what ``library.indicial: fit`` and ``differentiate.method: auto`` cost against the fixed case.

Two small synthetic datasets (8 gust cases, k = 0.1 ... 2 alternating in sign, 0.3 s tails, dt = 2 ms, Fluent
warts), each run through the gust pipeline (ingest ... sindy-grid) on a 9 x 9 x 3 grid (thresholds
logspace(-4, 0, 9) per equation, alphas 1e-8, 1e-5, 1e-2, both normalizations) with the default
formulation and criterion:

* a clamped wing whose loads follow the 3-term Kuessner function (the potential-flow truth of
  ``synth potential --structure clamped`` written as a gust-model truth): ``indicial: fixed`` against
  ``indicial: fit``. Figure: the sindy-grid stage's wall time, ratio fit / fixed (the fit is one
  variable-projection fit plus a second grid), and the held-out NRMSE of both;
* the paper's Eq. 14 truth on a free wing with noise 5e-4: ``differentiate.method: savitzky-golay`` (the
  old default) against ``auto``. Figure: differentiate + sindy-grid wall time, ratio auto / fixed (auto
  scores every candidate method on a small grid of its own).

Each figure's ``ratio`` in ``bench/results.json`` is baseline / value, i.e. fixed / fit: the fraction of
the fixed time (below 1: the option costs more). Run: ``.venv/bin/python -m bench.bench_accuracy`` (~1 min on
2 loaded cores).
"""

from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from bench.results import record
from svgpipe.config import load_config
from svgpipe.models.gust_file import GustModelFile, gust_model_to_dict
from svgpipe.physics.indicial import KUESSNER_3TERM
from svgpipe.physics.rom_types import GustModel
from svgpipe.pipeline.progress import Reporter
from svgpipe.pipeline.runner import Runner
from svgpipe.synth.design import Design, eight_case_design
from svgpipe.synth.generate import synthesize

ROOT = Path(__file__).resolve().parent.parent
HOLDOUT = ["gust_k0p6_pos", "gust_k1p5_neg"]
GRID = {"threshold": {"logspace": [-4, 0, 9]}, "alpha": {"values": [1e-8, 1e-5, 1e-2]}, "holdout": HOLDOUT}


def bench_design() -> Design:
    """8 gust cases, alternating signs, 0.3 s tails; a short steady case (:func:`eight_case_design`)."""
    return eight_case_design("bench-accuracy")


def clamped_kuessner_truth(path: Path) -> Path:
    """The potential-flow loads of a clamped section (eta 2 pi K[u_g/u_inf], eta pi/2 K[...], eta = 0.9,
    3-term Kuessner) as a gust-model truth file."""
    eta = 0.9
    gm = GustModelFile(GustModel(("zK_dot_ug_uinf",), np.array([[eta * 2 * np.pi], [eta * np.pi / 2]])),
                       kuessner=KUESSNER_3TERM, mode="clamped")
    path.write_text(json.dumps(gust_model_to_dict(gm)))
    return path


def run(data: Path, out: Path, sections: dict) -> tuple[dict, dict]:
    """The gust pipeline on ``data`` with ``sections``; (manifest stages, min-AIC model file)."""
    truth = json.loads((data / "truth.json").read_text())
    cfg = {"pipeline": str(ROOT / "pipelines" / "gust.yaml"), "data": str(data), "output": str(out),
           "ingest": truth["ingest"], "steady": {"source": "steady-case"},
           "structure": {"mode": truth["structure_mode"]}, **sections}
    path = out.parent / f"{out.name}.yaml"
    path.write_text(yaml.safe_dump(cfg))
    Runner(load_config(path), Reporter(quiet=True)).run()
    stages = json.loads((out / "manifest.json").read_text())["stages"]
    return stages, json.loads((out / "models" / "gust_min_aic.json").read_text())


def held_out_nrmse(model: dict) -> float:
    errors = model["metadata"]["per_case_nrmse"]
    return max(max(v["dCL"], v["dCM"]) for v in errors.values() if v["held_out"])


def main() -> None:
    with tempfile.TemporaryDirectory(prefix="bench-accuracy-") as tmp:
        base = Path(tmp)
        design = bench_design()
        clamped = base / "clamped"
        synthesize(clamped_kuessner_truth(base / "truth.json"), clamped, warts=True, dt=2e-3, design=design,
                   structure="clamped")
        t0 = time.perf_counter()
        fixed, m_fixed = run(clamped, base / "fixed", {"sindy-grid": GRID})
        fit, m_fit = run(clamped, base / "fit", {"sindy-grid": GRID, "library": {"indicial": "fit"}})
        t_fixed, t_fit = fixed["sindy-grid"]["wall_time_s"], fit["sindy-grid"]["wall_time_s"]
        note = fit["sindy-grid"]["notes"].get("indicial_fit", {})
        record("accuracy_grid_indicial_fit", t_fit, "s", baseline=t_fixed, baseline_name="indicial fixed",
               note=f"sindy-grid stage, clamped 3-term-Kuessner truth, {len(design.gust)} gust cases, dt 2 ms; "
                    f"fit {t_fit / t_fixed:.2f}x the fixed time ({note.get('nfev')} residual evaluations); "
                    f"held-out NRMSE fixed {held_out_nrmse(m_fixed):.2e}, fit {held_out_nrmse(m_fit):.2e}")

        free = base / "free"
        synthesize("paper-eq14", free, warts=True, noise=5e-4, dt=2e-3, design=design)
        sg, m_sg = run(free, base / "sg", {"sindy-grid": GRID, "differentiate": {"method": "savitzky-golay"}})
        auto, m_auto = run(free, base / "auto", {"sindy-grid": GRID,
                                                 "differentiate": {"method": "auto", "auto": {"exclude": HOLDOUT}}})

        def cost(stages: dict) -> float:
            return stages["differentiate"]["wall_time_s"] + stages["sindy-grid"]["wall_time_s"]

        chosen = auto["differentiate"]["notes"].get("derivative_method")
        n_scored = len(auto["differentiate"]["notes"].get("derivative_choice", {}))
        record("accuracy_grid_differentiate_auto", cost(auto), "s", baseline=cost(sg),
               baseline_name="savitzky-golay(11, 3)",
               note=f"differentiate + sindy-grid, Eq. 14 truth with noise 5e-4; auto {cost(auto) / cost(sg):.2f}x "
                    f"({n_scored} candidates scored, chose {chosen}); held-out NRMSE SG {held_out_nrmse(m_sg):.2e}, "
                    f"auto {held_out_nrmse(m_auto):.2e}")
        print(f"   (total {time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
