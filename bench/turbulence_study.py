"""The full turbulence study of issue 28 (by hand; minutes to hours): ``python -m bench.turbulence_study RUN_DIR``.

Design models: the run's min-AIC gust model and LPV SVG model (``RUN_DIR/models``, e.g. ``runs/demo-control``).
Plants: ``demo-truth`` (``data/demo/truth.json``) and ``eq16-weak-svg`` (the paper's Eq. 16 model as the gust truth
with the paper-like SVG truth's loads scaled by 0.8: a plant of ours, farther from the design model).
Turbulence: von Karman, MIL-F-8785C low altitude (L_w = 150 m), moderate and severe (sigma_w 1.54, 2.31 m/s), seeds
0..4, ``--duration`` s (60). Controllers: open loop, LQR, MPC without preview, MPC with perfect 30 m preview and
behind a noisy, delayed, band-limited sensor (noise 0.5 m/s, 50 ms, 10 Hz). Robustness (``--robust``): the MPC on
the demo truth with structural frequencies and damping +-10 %, SVG gain +-20 % and measurement noise, severe.
Writes ``bench/turbulence_study.json`` and the figures ``docs/figures/turbulence_*.png``.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from svgpipe.control.build import svg_subsystem
from svgpipe.control.campaign import Campaign
from svgpipe.control.disturbance import TurbulenceSpec
from svgpipe.control.robustness import PERTURBATIONS, perturbed
from svgpipe.control.svg import SvgSubsystem
from svgpipe.control.turbulence_study import run_turbulence
from svgpipe.models.controller_file import ControllerSettings, PreviewSettings
from svgpipe.models.gust_file import load_gust_model
from svgpipe.models.lpv_file import load_lpv_model
from svgpipe.physics.turbulence import turbulence_parameters
from svgpipe.synth.paper_models import paper_eq16_model
from svgpipe.synth.svg_truth import paper_like_svg_truth
from svgpipe.synth.truth import SVG_SCHEDULING_FILTER, resolve_truth

ROOT = Path(__file__).resolve().parent.parent
SENSOR = PreviewSettings(noise_std=0.5, delay=0.05, bandwidth=10.0, seed=1)
KEYS = ("rms_dCL_ratio", "p999_dCL_ratio", "p999_dCL_up_ratio", "peak_dCM_ratio", "peak_dCL_ratio", "peak_dCL_up_ratio",
        "peak_dCL_down_ratio", "rms_dCM_ratio",
        "violations", "qp_failures",
        "step_time_median_us", "svg_travel_deg_per_s", "svg_rate_rms_deg_per_s", "exceedance_ratio_dCL")


def plants() -> dict:
    truth = resolve_truth(ROOT / "data/demo/truth.json")
    demo = (truth.gust_model, SvgSubsystem(truth.lpv, SVG_SCHEDULING_FILTER, truth.reference))
    weak = paper_like_svg_truth()
    weak = replace(weak, C0=0.8 * weak.C0, C1=0.8 * weak.C1, D0=0.8 * weak.D0, D1=0.8 * weak.D1)
    eq16 = paper_eq16_model()
    return {"demo-truth": demo, "eq16-weak-svg": (eq16, SvgSubsystem(weak, SVG_SCHEDULING_FILTER, eq16.reference))}


def rows_of(runs, **head) -> list[dict]:
    return [{**head, "controller": r.controller, "variant": r.metrics["variant"],
             **{k: r.metrics[k] for k in KEYS}} for r in runs]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--dt", type=float, default=1e-3)
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--seed-list", type=int, nargs="+", help="these seeds instead of 0 .. --seeds - 1")
    ap.add_argument("--robust", action="store_true")
    ap.add_argument("--plants", nargs="+", default=["demo-truth", "eq16-weak-svg"])
    ap.add_argument("--intensities", nargs="+", default=["moderate", "severe"])
    ap.add_argument("--cases", nargs="+", default=[p.name for p in PERTURBATIONS], help="robustness plant changes")
    ap.add_argument("--out", type=Path, default=ROOT / "bench/turbulence_study.json")
    a = ap.parse_args()
    seeds = a.seed_list if a.seed_list else list(range(a.seeds))
    gust = load_gust_model(a.run_dir / "models/gust_min_aic.json")
    svg = svg_subsystem(load_lpv_model(a.run_dir / "models/svg_lpv_min_aic.json"))
    s = ControllerSettings(dt=a.dt)
    rows, started = [], time.perf_counter()
    results = json.loads(a.out.read_text()) if a.out.exists() else {}
    part = "robustness" if a.robust else "turbulence"
    results.setdefault("settings", {})[part] = {"dt": a.dt, "duration": a.duration, "seeds": seeds,
                                               "run_dir": str(a.run_dir), "load_at_start": os.getloadavg()}

    def save() -> None:  # after every record: a study stopped half-way keeps what it ran
        results[part] = rows
        results["settings"][part]["wall_s"] = time.perf_counter() - started
        a.out.write_text(json.dumps(results, indent=1, default=lambda x: None if np.isnan(x) else x) + "\n")

    if not a.robust:
        for pname, (pg, ps) in plants().items():
            if pname not in a.plants:
                continue
            c = Campaign(s, gust, svg, pg, ps)
            for intensity in a.intensities:
                sigma, L = turbulence_parameters(intensity, altitude=150.0)
                for seed in seeds:
                    spec = TurbulenceSpec("von-karman", sigma, L, a.duration, seed, name=intensity)
                    rows += rows_of(run_turbulence(c, spec, (SENSOR,)), plant=pname, intensity=intensity, seed=seed,
                                    dt=a.dt)
                    print(f"{pname} {intensity} seed {seed}: {time.perf_counter() - started:.0f} s", flush=True)
                    save()
    else:
        truth = plants()["demo-truth"]
        sigma, L = turbulence_parameters("severe", altitude=150.0)
        for case in (p for p in PERTURBATIONS if p.name in a.cases):
            pg, ps, noise = perturbed(*truth, case)
            c = Campaign(s, gust, svg, pg, ps)
            for seed in seeds:
                spec = TurbulenceSpec("von-karman", sigma, L, a.duration, seed, name="severe")
                runs = run_turbulence(c, spec, (), controllers=("open-loop", "mpc"),
                                      noise=None if noise is None else (noise, seed))
                rows += rows_of(runs, case=case.name, seed=seed, dt=a.dt)
                print(f"robust {case.name} seed {seed}: {time.perf_counter() - started:.0f} s", flush=True)
                save()
    save()
    print(f"wrote {a.out} ({time.perf_counter() - started:.0f} s)")


if __name__ == "__main__":
    main()
