"""Why a robustness run's peak |dC_L| can exceed the open loop's by a hair (issue 28): ``python -m bench.turbulence_peak
RUN_DIR CASE SEED [--variant no-preview|perfect] [--duration 60] [--dt 0.005] [--eps 1e-5]``.

Flies the robustness study's record (demo truth changed by ``CASE``, severe von Karman, ``SEED``) open loop and with
the MPC, and splits the closed loop's dC_L at its scored peak into the SVG's own load (the plant's SVG model along
the commanded angles) and the rest (gust, motion). Prints the peak's sign and time, the largest SVG angle in the
0.3 s before it, when the SVG was last deployed by more than 1e-3 rad and 1e-7 rad, and the excess over the open
loop's peak against the SVG's residual load there. ``--eps``: OSQP's tolerances (1e-5 default; 1e-8 tells a solver
tolerance from a real effect).
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import numpy as np

from bench.turbulence_study import plants
from svgpipe.control.build import svg_subsystem
from svgpipe.control.campaign import make_controller
from svgpipe.control.closed_loop import simulate_closed_loop
from svgpipe.control.disturbance import TurbulenceSpec
from svgpipe.control.plant import CoupledPlant
from svgpipe.control.robustness import PERTURBATIONS, perturbed
from svgpipe.models.controller_file import ControllerSettings, PreviewSettings, SolverSettings
from svgpipe.models.gust_file import load_gust_model
from svgpipe.models.lpv_file import load_lpv_model
from svgpipe.physics.turbulence import turbulence_parameters


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("case", choices=[p.name for p in PERTURBATIONS])
    ap.add_argument("seed", type=int)
    ap.add_argument("--variant", choices=["no-preview", "perfect"], default="no-preview")
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--dt", type=float, default=0.005)
    ap.add_argument("--eps", type=float, default=1e-5)
    a = ap.parse_args()
    gust = load_gust_model(a.run_dir / "models/gust_min_aic.json")
    svg = svg_subsystem(load_lpv_model(a.run_dir / "models/svg_lpv_min_aic.json"))
    pg, ps, noise = perturbed(*plants()["demo-truth"], next(p for p in PERTURBATIONS if p.name == a.case))
    s = ControllerSettings(dt=a.dt, solver=SolverSettings(a.eps, a.eps, 400 if a.eps >= 1e-5 else 20000))
    if a.variant == "no-preview":
        s = replace(s.with_preview(0.0), preview=PreviewSettings())
    sigma, length = turbulence_parameters("severe", altitude=150.0)
    spec = TurbulenceSpec("von-karman", sigma, length, a.duration, a.seed, name="severe")
    plant = CoupledPlant(pg, ps, s.dt)
    runs = []
    for name in ("open-loop", "mpc"):
        ctrl, _ = make_controller(name, s, (gust, svg), (pg, ps))
        runs.append(simulate_closed_loop(ctrl, plant, spec, None if noise is None else (noise, a.seed)))
    ol, cl = runs
    scored = ol.t >= spec.warmup
    i0 = int(np.argmax(np.abs(ol.signals["dCL"]) * scored))
    i1 = int(np.argmax(np.abs(cl.signals["dCL"]) * scored))
    svg_load = ps.batch_loads(cl.t, cl.theta_svg)[:, 0]
    peak0, peak1 = abs(ol.signals["dCL"][i0]), abs(cl.signals["dCL"][i1])
    before = (cl.t > cl.t[i1] - 0.3) & (cl.t <= cl.t[i1])
    print(f"{a.case} seed {a.seed} {a.variant} (eps {a.eps:g}): peak ratio {peak1 / peak0:.9f}")
    print(f"  open loop's peak dC_L {ol.signals['dCL'][i0]:+.5f} at {ol.t[i0]:.3f} s; closed loop's "
          f"{cl.signals['dCL'][i1]:+.5f} at {cl.t[i1]:.3f} s")
    print(f"  largest SVG angle in the 0.3 s before: {cl.theta_svg[before].max():.3e} rad")
    for level in (1e-3, 1e-7):
        on = np.nonzero(cl.theta_svg[:i1] > level)[0]
        print(f"  last SVG angle > {level:g} rad before the peak: "
              + (f"{cl.t[on[-1]]:.3f} s" if len(on) else "never"))
    rest = cl.signals["dCL"][i1] - svg_load[i1] - ol.signals["dCL"][i1]
    print(f"  at the closed loop's peak: SVG's own dC_L {svg_load[i1]:+.3e}, the rest minus open loop's {rest:+.3e}; "
          f"excess over the open loop's peak {peak1 - peak0:+.3e}")


if __name__ == "__main__":
    main()
