"""Tables (markdown, printed) and figures (``docs/figures/turbulence_study_dt<ms>ms.png`` per controller period,
``robustness.png``) of the turbulence study's JSON (``bench/turbulence_study.py``; a row without ``dt`` is at 5 ms,
the rate of the study before rows carried it): ``python -m bench.turbulence_figures STUDY.json [ROBUST.json]``.
Also checks issue 28's done-when seed by seed and prints what holds."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
ORDER = (("lqr", ""), ("mpc", "no-preview"), ("mpc", "perfect"), ("mpc", "noise0.5-delay0.05-bw10"))
NAMES = {("lqr", ""): "LQR (no preview)", ("mpc", "no-preview"): "MPC, no preview",
         ("mpc", "perfect"): "MPC, perfect 30 m", ("mpc", "noise0.5-delay0.05-bw10"): "MPC, sensor 0.5 m/s 50 ms 10 Hz"}


def fmt(v: list[float]) -> str:
    return f"{np.mean(v):.3f} [{np.min(v):.3f}, {np.max(v):.3f}]"


DEFAULT_DT = 0.005
"""s: the controller period of a row without ``dt``"""


def dt_of(r: dict) -> float:
    return float(r.get("dt") or DEFAULT_DT)


def study(rows: list[dict]) -> None:
    for dt in sorted({dt_of(r) for r in rows}):
        print(f"\n### dt {dt * 1e3:g} ms\n")
        study_at(dt, [r for r in rows if dt_of(r) == dt])


def study_at(dt: float, rows: list[dict]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = sorted({(r["plant"], r["intensity"]) for r in rows})
    print("| plant | intensity | controller | seeds | RMS dCL | 99.9 % abs dCL | 99.9 % dCL (up) | peak abs dCL | "
          "RMS dCM |")
    print("|---|---|---|---|---|---|---|---|---|")
    fig, axes = plt.subplots(1, len(groups), figsize=(3.2 * len(groups), 3.4), sharey=True)
    for ax, (plant, intensity) in zip(np.atleast_1d(axes), groups, strict=True):
        sel = [r for r in rows if r["plant"] == plant and r["intensity"] == intensity]
        for i, key in enumerate(ORDER):
            rs = [r for r in sel if (r["controller"], r["variant"]) == key]
            if not rs:
                continue
            vals = {k: [r[k] for r in rs] for k in ("rms_dCL_ratio", "p999_dCL_ratio", "p999_dCL_up_ratio",
                                                   "peak_dCL_ratio", "rms_dCM_ratio")}
            print(f"| {plant} | {intensity} | {NAMES[key]} | {len(rs)} | " + " | ".join(fmt(v) for v in vals.values())
                  + " |")
            for j, k in enumerate(("rms_dCL_ratio", "p999_dCL_up_ratio")):
                v = vals[k]
                ax.bar(i + 0.4 * j, np.mean(v), 0.38, color=("#1f6fb4", "#e67e22")[j],
                       label=("RMS dC_L", "99.9 % dC_L (up)")[j] if i == 0 else None)
                ax.errorbar(i + 0.4 * j, np.mean(v), yerr=[[np.mean(v) - min(v)], [max(v) - np.mean(v)]],
                            color="k", lw=0.8)
        ax.set_xticks(np.arange(len(ORDER)) + 0.2, [NAMES[k] for k in ORDER], rotation=45, ha="right", fontsize=6)
        ax.set_title(f"{plant}, {intensity}, dt {dt * 1e3:g} ms", fontsize=8)
        ax.axhline(1.0, color="gray", lw=0.6)
    np.atleast_1d(axes)[0].set_ylabel("ratio to open loop (mean, range over seeds)")
    np.atleast_1d(axes)[0].legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(ROOT / f"docs/figures/turbulence_study_dt{dt * 1e3:g}ms.png", dpi=90)
    plt.close(fig)
    checks(rows)


def checks(rows: list[dict]) -> None:
    records = sorted({(r["plant"], r["intensity"], r["seed"]) for r in rows})
    ok = {"rms<=lqr": 0, "p999>lqr(abs)": 0, "p999_up<lqr": 0, "sensed between": 0, "sensed up between": 0,
          "sensed never worse than no preview": 0, "no violation/failure": 0, "median step < 1 ms": 0}
    for rec in records:
        by = {(r["controller"], r["variant"]): r for r in rows if (r["plant"], r["intensity"], r["seed"]) == rec}
        p, lqr, none, sensed = by[ORDER[2]], by[ORDER[0]], by[ORDER[1]], by[ORDER[3]]
        ok["rms<=lqr"] += p["rms_dCL_ratio"] <= lqr["rms_dCL_ratio"]
        ok["p999>lqr(abs)"] += p["p999_dCL_ratio"] < lqr["p999_dCL_ratio"]
        ok["p999_up<lqr"] += p["p999_dCL_up_ratio"] < lqr["p999_dCL_up_ratio"]
        ok["sensed between"] += p["rms_dCL_ratio"] - 1e-3 <= sensed["rms_dCL_ratio"] <= none["rms_dCL_ratio"] + 1e-3
        ok["sensed up between"] += (p["p999_dCL_up_ratio"] - 1e-3 <= sensed["p999_dCL_up_ratio"]
                                    <= none["p999_dCL_up_ratio"] + 1e-3)
        ok["sensed never worse than no preview"] += (
            sensed["rms_dCL_ratio"] <= none["rms_dCL_ratio"] + 1e-3
            and sensed["p999_dCL_up_ratio"] <= none["p999_dCL_up_ratio"] + 1e-3)
        ok["no violation/failure"] += all(r["violations"] == 0 and r["qp_failures"] == 0 for r in by.values())
        ok["median step < 1 ms"] += all(r["step_time_median_us"] < 1000 for k, r in by.items() if k[0] == "mpc")
    print(f"\ndone-when over {len(records)} records: " + ", ".join(f"{k}: {v}/{len(records)}" for k, v in ok.items()))


def robust(rows: list[dict]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cases = list(dict.fromkeys(r["case"] for r in rows))
    print("\n| plant change | MPC | seeds | RMS dCL (worst [best]) | peak abs dCL (worst [best]) | "
          "99.9 % dCL up (worst) | peak dCL up (worst) | peak dCL down (worst) | violations, QP failures |")
    print("|---|---|---|---|---|---|---|---|---|")

    def worst(rs: list[dict], key: str) -> str:  # rows before stop 36 lack the signed peaks
        v = [r[key] for r in rs if key in r]
        return "n/a" if not v else f"{max(v):.4f}" + ("" if len(v) == len(rs) else f" ({len(v)} seeds)")

    fig, ax = plt.subplots(figsize=(8, 3.4))
    worst_any = []
    for i, case in enumerate(cases):
        for j, variant in enumerate(("no-preview", "perfect")):
            rs = [r for r in rows if r["case"] == case and r["controller"] == "mpc" and r["variant"] == variant]
            rms, peak = [r["rms_dCL_ratio"] for r in rs], [r["peak_dCL_ratio"] for r in rs]
            up = [r["p999_dCL_up_ratio"] for r in rs]
            bad = sum(r["violations"] + r["qp_failures"] for r in rs)
            worst_any.append((max(rms), max(peak), case, variant))
            print(f"| {case} | {variant} | {len(rs)} | {max(rms):.3f} [{min(rms):.3f}] | {max(peak):.4f} "
                  f"[{min(peak):.3f}] | {max(up):.3f} | {worst(rs, 'peak_dCL_up_ratio')} | "
                  f"{worst(rs, 'peak_dCL_down_ratio')} | {bad} |")
            x = i + 0.4 * j
            ax.plot([x, x], [min(rms), max(rms)], color=("#8e44ad", "#1f6fb4")[j], lw=3, marker="_", ms=9)
            ax.plot([x], [max(peak)], marker="v", color=("#8e44ad", "#1f6fb4")[j], ls="none",
                    label=(f"peak |dC_L|, worst ({variant})" if i == 0 else None))
    ax.axhline(1.0, color="gray", lw=0.6)
    ax.set_xticks(np.arange(len(cases)) + 0.2, cases, rotation=45, ha="right", fontsize=7)
    ax.set_ylabel("ratio to open loop (bar: RMS dC_L range)")
    ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(ROOT / "docs/figures/robustness.png", dpi=90)
    seeds = [r for r in rows if r["controller"] == "mpc"]
    print(f"\nrobustness: max RMS ratio {max(r['rms_dCL_ratio'] for r in seeds):.6f}, max peak ratio "
          f"{max(r['peak_dCL_ratio'] for r in seeds):.6f} over {len(seeds)} MPC runs; not worse than open loop "
          f"(ratio <= 1) on both: {sum(r['rms_dCL_ratio'] <= 1 and r['peak_dCL_ratio'] <= 1 for r in seeds)}, "
          f"within 1e-5: {sum(r['rms_dCL_ratio'] <= 1 + 1e-5 and r['peak_dCL_ratio'] <= 1 + 1e-5 for r in seeds)}")
    signed = [r for r in seeds if "peak_dCL_up_ratio" in r]
    if signed:
        print(f"robustness: upward peak ratio max {max(r['peak_dCL_up_ratio'] for r in signed):.4f}, downward peak "
              f"ratio max {max(r['peak_dCL_down_ratio'] for r in signed):.6f} over the {len(signed)} MPC runs that "
              f"carry them; downward above 1 + 1e-5 on {sum(r['peak_dCL_down_ratio'] > 1 + 1e-5 for r in signed)}")
    below = sum(r["rms_dCL_ratio"] < 1 and r["peak_dCL_ratio"] < 1 for r in seeds)
    print(f"\nrobustness: {below}/{len(seeds)} MPC runs (plant change x seed x preview) below open loop on both RMS "
          f"and peak |dC_L|; violations + QP failures {sum(r['violations'] + r['qp_failures'] for r in seeds)}")
    print(f"robustness: worst RMS ratio {max(w[0] for w in worst_any):.3f}, worst peak ratio "
          f"{max(w[1] for w in worst_any):.3f} ({max(worst_any, key=lambda w: w[1])[2:]})")


def main() -> None:
    ap = argparse.ArgumentParser(prog="python -m bench.turbulence_figures", description=__doc__.split("\n\n")[0])
    ap.add_argument("study", type=Path, help="the turbulence study's JSON (bench/turbulence_study.json)")
    ap.add_argument("robust", type=Path, nargs="?", help="the robustness study's JSON (default: the study's own)")
    args = ap.parse_args()
    data = json.loads(args.study.read_text())
    if "turbulence" in data:
        study(data["turbulence"])
    rob = json.loads(args.robust.read_text()) if args.robust is not None else data
    if "robustness" in rob:
        robust(rob["robustness"])


if __name__ == "__main__":
    main()
