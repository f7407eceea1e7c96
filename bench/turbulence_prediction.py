"""The identified gust model on continuous turbulence it was not fitted on (it was fitted on 1-cos gusts only):
``python -m bench.turbulence_prediction RUN_DIR`` (by hand, ~10 s).

The run's min-AIC gust model and the dataset's truth (``data/demo/truth.json``), both free wings through the coupled
ROM, SVG flush, driven by the same von Karman and Dryden records (MIL-F-8785C low altitude, L_w = 150 m, moderate
and severe, seeds 0-2, 30 s). Prints the NRMSE of dC_L, dC_M, h and theta against the truth and draws
``docs/figures/turbulence_prediction.png`` (5 s of the severe von Karman record).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from svgpipe.control.disturbance import TurbulenceSpec
from svgpipe.models.gust_file import load_gust_model
from svgpipe.models.simulate import simulate_forcing
from svgpipe.physics.turbulence import turbulence_parameters
from svgpipe.synth.truth import resolve_truth

ROOT = Path(__file__).resolve().parent.parent
DT = 1e-3


def main() -> None:
    ap = argparse.ArgumentParser(prog="python -m bench.turbulence_prediction", description=__doc__.split("\n\n")[0])
    ap.add_argument("run", type=Path, nargs="?", default=ROOT / "runs/demo-control",
                    help="a run folder of the gust-svg-control pipeline (default: runs/demo-control)")
    run = ap.parse_args().run
    model = load_gust_model(run / "models/gust_min_aic.json")
    truth = resolve_truth(ROOT / "data/demo/truth.json").gust_model
    t = np.arange(int(30.0 / DT) + 1) * DT
    shown = None
    for spectrum in ("von-karman", "dryden"):
        for intensity in ("moderate", "severe"):
            sigma, length = turbulence_parameters(intensity, altitude=150.0)
            errs = []
            for seed in range(3):
                spec = TurbulenceSpec(spectrum, sigma, length, 30.0, seed)
                u, du = spec.signal(t, model.reference)
                a = simulate_forcing(model, t, u, du, None)
                b = simulate_forcing(truth, t, u, du, None)
                errs.append([float(np.sqrt(np.mean((a[k] - b[k]) ** 2) / np.mean(b[k] ** 2)))
                             for k in ("dCL", "dCM", "h", "theta")])
                if spectrum == "von-karman" and intensity == "severe" and seed == 0:
                    shown = (u, a, b)
            e = np.mean(errs, axis=0)
            print(f"{spectrum:10s} {intensity:8s} sigma {sigma:.2f} m/s: NRMSE dCL {100 * e[0]:.2f} %, "
                  f"dCM {100 * e[1]:.2f} %, h {100 * e[2]:.2f} %, theta {100 * e[3]:.2f} % (mean of 3 seeds)")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    u, a, b = shown
    sel = (t >= 10) & (t < 15)
    fig, axes = plt.subplots(3, 1, figsize=(8, 6), sharex=True)
    axes[0].plot(t[sel], u[sel], color="k", lw=0.8)
    axes[0].set_ylabel("u_g [m/s]")
    for ax, k in zip(axes[1:], ("dCL", "dCM"), strict=True):
        ax.plot(t[sel], b[k][sel], color="k", lw=1.2, label="truth")
        ax.plot(t[sel], a[k][sel], color="#1f6fb4", lw=1.0, ls="--", label="identified (min AIC)")
        ax.set_ylabel(k)
    axes[1].legend(fontsize=8)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle("identified gust model vs truth in severe von Karman turbulence (not in the training data)",
                 fontsize=9)
    fig.tight_layout()
    out = ROOT / "docs/figures/turbulence_prediction.png"
    fig.savefig(out, dpi=90)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
