"""Study (not a timed benchmark): the selected gust model on the synthetic presets, per selection rule and formulation.

Each case synthesizes a preset (8 gust cases k = 0.1 ... 2 alternating in sign, 0.3 s tails; :func:`bench_design`)
and runs the gust pipeline (ingest ... sindy-grid) with the default settings except what the row sets. Per case it
prints the truth's support found exactly or not (spurious / missed terms per equation), the worst coefficient error
of the truth's terms, the selected model's largest pole real part and |lambda|, and, for the potential preset (no
exact truth in the library), the held-out NRMSE. The figures of README "Parsimony under model-form error" come from
it. Run: ``nice -n 10 .venv/bin/python -m bench.parsimony_study [--keep] [--settings=a,b] [filter ...] > rows.jsonl``
(~1 min per row and setting on 2 loaded cores), then ``--table rows.jsonl ...`` for the README's table (a
one-se-feedback cell not run is shown as the minimum's where that has no load feedback: the rule picks it then).
``integral/1se-fb/shared-alpha`` is the default with one alpha for both equations (``per_equation_alpha: false``, the
default before the per-equation alpha); ``integral/1se-fb/thr51`` is the default with 51 thresholds instead of 26
(a finer threshold axis; README "What the default still misses").
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

import yaml

from bench.bench_accuracy import HOLDOUT, bench_design
from svgpipe.config import load_config
from svgpipe.pipeline.progress import Reporter
from svgpipe.pipeline.runner import Runner
from svgpipe.synth.generate import synthesize

ROOT = Path(__file__).resolve().parent.parent

# (preset, structure, noise, seed, warts, dt)
MATRIX = [
    ("paper-eq14", "free", 0.0, 0, True, 1e-3),
    ("paper-eq14", "free", 0.0, 0, False, 1e-3),
    ("paper-eq14", "free", 5e-4, 0, True, 1e-3),
    ("paper-eq14", "free", 5e-4, 1, True, 1e-3),
    ("paper-eq14", "free", 5e-4, 3, True, 1e-3),
    ("paper-eq14", "free", 2e-3, 0, True, 1e-3),
    ("paper-eq14", "free", 0.0, 0, True, 5e-4),
    ("paper-eq14", "free", 0.0, 0, True, 2e-3),
    ("paper-eq14", "prescribed", 5e-4, 0, True, 1e-3),
    ("paper-eq14", "clamped", 0.0, 0, True, 1e-3),
    ("paper-eq16", "free", 0.0, 0, True, 1e-3),
    ("paper-eq16", "free", 5e-4, 0, True, 1e-3),
    ("paper-eq16", "free", 5e-4, 1, True, 1e-3),
    ("paper-eq16", "free", 2e-3, 0, True, 1e-3),
    ("paper-eq16", "clamped", 0.0, 0, True, 1e-3),
    ("potential", "free", 0.0, 0, True, 1e-3),
    ("potential", "free", 5e-4, 0, True, 1e-3),
    ("potential", "clamped", 0.0, 0, True, 1e-3),
    ("outside-library", "free", 0.0, 0, True, 1e-3),
    ("outside-library", "free", 5e-4, 0, True, 1e-3),
]
OUTSIDE = {"dCL": {"h_ddot_b": -0.0992, "zW_dot_hdot_b": -1.5, "zK_dot_ug_uinf": 6.21},
           "dCM": {"theta_dot": -0.02, "zW_dot_hdot_b": -0.0485, "zK_dot_ug_uinf": 1.64}}
"""The out-of-library truth: 3 terms per equation, its Wagner and Kuessner functions 3-term ones (the library has
Jones' 2-term Wagner and Sears-Sparks' 2-term Kuessner function)."""


def outside_library_truth(path: Path) -> Path:
    """:data:`OUTSIDE` as a gust-model truth file of a free wing, with 3-term indicial functions."""
    import numpy as np

    from svgpipe.ident.sindy.library import library_terms
    from svgpipe.models.gust_file import GustModelFile, gust_model_to_dict
    from svgpipe.physics.indicial import KUESSNER_3TERM, IndicialFunction
    from svgpipe.physics.rom_types import GustModel

    terms = tuple(library_terms())
    coef = np.array([[OUTSIDE[s].get(t, 0.0) for t in terms] for s in ("dCL", "dCM")])
    wagner = IndicialFunction("wagner_3term", (0.2, 0.2, 0.1), (0.03, 0.25, 1.5))  # phi(0+) = 1/2
    gm = GustModelFile(GustModel(terms, coef), wagner=wagner, kuessner=KUESSNER_3TERM, mode="free")
    path.write_text(json.dumps(gust_model_to_dict(gm)))
    return path
SETTINGS = {
    "derivative/min": {"library": {"formulation": "derivative"}, "sindy-grid": {"parsimony": "min"}},
    "derivative/1se": {"library": {"formulation": "derivative"}, "sindy-grid": {"parsimony": "one-se"}},
    "integral/min": {"library": {"formulation": "integral"}, "sindy-grid": {"parsimony": "min"}},
    "integral/1se": {"library": {"formulation": "integral"}, "sindy-grid": {"parsimony": "one-se"}},
    "derivative/1se-fb": {"library": {"formulation": "derivative"}, "sindy-grid": {"parsimony": "one-se-feedback"}},
    "integral/1se-fb": {"library": {"formulation": "integral"}, "sindy-grid": {"parsimony": "one-se-feedback"}},
    "integral/1se-fb/shared-alpha": {"library": {"formulation": "integral"},
                                     "sindy-grid": {"parsimony": "one-se-feedback", "per_equation_alpha": False}},
    "integral/1se-fb/thr51": {"library": {"formulation": "integral"},
                              "sindy-grid": {"parsimony": "one-se-feedback", "threshold": {"logspace": [-4, 1, 51]}}},
}
FIRST = ("derivative/min", "derivative/1se", "integral/min", "integral/1se")
"""The settings run without ``--settings=a,b``."""


def truth_terms(data: Path) -> dict[str, dict[str, float]] | None:
    truth = json.loads((data / "truth.json").read_text())
    gm = truth.get("gust_model")
    if not gm:
        return None
    return {s: {t: c for t, c in zip(gm["terms"], gm["coefficients"][i], strict=True) if c != 0}
            for i, s in enumerate(gm["states"])}


def compare(model: dict, truth: dict | None, mode: str) -> dict:
    found = {s: {t: c for t, c in zip(model["terms"], model["coefficients"][i], strict=True) if c != 0}
             for i, s in enumerate(model["states"])}
    adm = model["metadata"].get("admissibility", {})
    held = [max(v["dCL"], v["dCM"]) for v in model["metadata"]["per_case_nrmse"].values() if v["held_out"]]
    out = {"support": {s: sorted(f) for s, f in found.items()}, "growth": adm.get("growth_rate"),
           "fastest": adm.get("fastest_pole"), "held_out_nrmse": max(held) if held else None}
    if truth is None:
        return out
    if mode == "clamped":  # a clamped wing has no motion: the truth's motion terms are zero columns
        truth = {s: {t: c for t, c in f.items() if not any(m in t for m in ("h_", "theta", "hdot"))}
                 for s, f in truth.items()}
    extra = {s: sorted(set(found[s]) - set(truth[s])) for s in truth}
    missed = {s: sorted(set(truth[s]) - set(found[s])) for s in truth}
    errs = [abs(found[s][t] / c - 1) for s in truth for t, c in truth[s].items() if t in found[s]]
    out |= {"extra": extra, "missed": missed, "worst_rel_error": max(errs) if errs else None,
            "exact": not any(extra.values()) and not any(missed.values())}
    return out


def run_case(base: Path, row: tuple, settings: dict) -> dict:
    preset, mode, noise, seed, warts, dt = row
    name = f"{preset}-{mode}-n{noise:g}-s{seed}-w{int(warts)}-dt{dt:g}"
    data = base / name
    if preset == "outside-library":
        preset = str(outside_library_truth(base / "outside-library-truth.json"))
    if not data.exists():
        synthesize(preset, data, warts=warts, noise=noise, seed=seed, dt=dt, design=bench_design(), structure=mode)
    truth = json.loads((data / "truth.json").read_text())
    results = {}
    for label, sections in settings.items():
        out = base / f"{name}-{label.replace('/', '-')}"
        sg = {"holdout": HOLDOUT, **sections.get("sindy-grid", {})}
        cfg = {"pipeline": str(ROOT / "pipelines" / "gust.yaml"), "data": str(data), "output": str(out),
               "ingest": truth["ingest"], "steady": {"source": "steady-case"},
               "structure": {"mode": truth["structure_mode"]}, **sections, "sindy-grid": sg}
        path = out.parent / f"{out.name}.yaml"
        path.write_text(yaml.safe_dump(cfg))
        t0 = time.perf_counter()
        Runner(load_config(path), Reporter(quiet=True)).run()
        model = json.loads((out / "models" / "gust_min_aic.json").read_text())
        results[label] = compare(model, truth_terms(data), mode) | {"wall_s": round(time.perf_counter() - t0, 1)}
    return {"case": name, "results": results}


def main(argv: list[str]) -> None:
    filters = [a for a in argv if not a.startswith("--")]
    rows = [r for r in MATRIX if all(f in "-".join(map(str, r)) for f in filters)]
    keep = Path("/tmp/parsimony_study")
    keep.mkdir(exist_ok=True)
    base = keep if "--keep" in argv else Path(tempfile.mkdtemp(prefix="parsimony-"))
    chosen = next((a.split("=", 1)[1].split(",") for a in argv if a.startswith("--settings=")), FIRST)
    for row in rows:
        res = run_case(base, row, {k: SETTINGS[k] for k in chosen})
        print(json.dumps(res), flush=True)




def cell(v: dict) -> str:
    """One result as a README table cell."""
    eq = {"dCL": "L", "dCM": "M"}
    fb = [f"{t} in {eq[s]}" for s, ts in v["support"].items() for t in ts if t in ("dCL", "dCM")]
    if "exact" not in v:
        n = "+".join(str(len(ts)) for ts in v["support"].values())
        return f"{n} terms{', ' + ', '.join(fb) if fb else ''}; held-out {100 * v['held_out_nrmse']:.1f} %"
    if v["exact"]:
        return f"exact, {100 * v['worst_rel_error']:.2g} %"
    parts = [f"+{len(ts)} {eq[s]} ({', '.join(ts)})" for s, ts in v["extra"].items() if ts]
    parts += [f"-{len(ts)} {eq[s]} ({', '.join(ts)})" for s, ts in v["missed"].items() if ts]
    return ", ".join(parts)


def table(paths: list[str], labels: list[str]) -> str:
    """The README's markdown table from the study's JSON lines (``--table a.jsonl b.jsonl``)."""
    rows: dict[str, dict] = {}
    for p in paths:
        for line in Path(p).read_text().splitlines():
            r = json.loads(line)
            rows.setdefault(r["case"], {}).update(r["results"])
    out = ["| case | " + " | ".join(labels) + " |", "|---" * (len(labels) + 1) + "|"]
    def shown(res: dict, k: str) -> str:
        if k in res:
            return cell(res[k])
        base = k.replace("/1se-fb", "/min")
        if k.endswith("/1se-fb") and base in res and not any(
                t in ("dCL", "dCM") for ts in res[base]["support"].values() for t in ts):
            return f"= {base} (no load feedback in it)"  # the rule's pick is then the minimum itself
        return ""

    for case, res in rows.items():
        out.append(f"| {case} | " + " | ".join(shown(res, k) for k in labels) + " |")
    return "\n".join(out)


if __name__ == "__main__":
    if sys.argv[1:2] == ["--table"]:
        print(table(sys.argv[2:], ["integral/1se-fb", "integral/1se-fb/shared-alpha", "integral/min", "derivative/min",
                                   "integral/1se", "derivative/1se"]))
    else:
        main(sys.argv[1:])
