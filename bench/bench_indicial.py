"""Benchmark: what ``library.indicial: fit`` costs against the fixed functions, and against its previous path.

Dataset: a clamped wing whose loads follow a 3-term Kuessner function outside the library (amplitudes 0.30,
0.42, 0.28; rates 0.035, 0.22, 1.6; psi(0) = 0) with the steady lift slope 2 pi x 0.98, written as a gust-model
truth and synthesized with Fluent warts (8 gust cases k = 0.1 ... 2, dt 2 ms; ``bench_accuracy``'s design),
run through the gust pipeline (up to sindy-grid) on ``bench_accuracy``'s 9 x 9 x 3 grid three times in one process:

* ``indicial: fixed`` (the baseline time);
* ``indicial: fit`` today: variable projection on the integral-form equation error with the exact Jacobian
  (:mod:`svgpipe.ident.sindy.indicial_varpro`);
* ``indicial: fit`` with the previous implementation (``bench/legacy_indicial_fit.py``: the outer problem on
  the coupled-ROM simulation error, finite-difference Jacobian) patched into the stage.

Figures: the sindy-grid stage's wall time of each; ``indicial_fit_vs_fixed`` (ratio fixed / fit, goal >= 0.5,
i.e. fit within 2x), ``indicial_fit_vs_legacy`` (legacy / today), and the steady gain's error of both fits;
and ``indicial_fit_vs_fixed_free``: issue 26's free-wing truth (3-term Wagner and Kuessner functions of our own,
``tests/test_end_to_end_indicial_fit.py``), fit against fixed (no previous path: it takes minutes there), with the
errors of the pitch and gust lift slopes.
Run: ``python -m bench indicial``.
"""

from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

import svgpipe.stages.sindy_grid as sindy_grid_stage
from bench import legacy_indicial_fit
from bench.bench_accuracy import GRID, ROOT, bench_design, held_out_nrmse
from bench.results import record
from svgpipe.config import load_config
from svgpipe.models.gust_file import GustModelFile, gust_model_to_dict
from svgpipe.physics.indicial import IndicialFunction
from svgpipe.physics.rom_types import GustModel
from svgpipe.pipeline.progress import Reporter
from svgpipe.pipeline.runner import Runner
from svgpipe.synth.generate import synthesize

K_OUTSIDE = IndicialFunction("k_outside", (0.30, 0.42, 0.28), (0.035, 0.22, 1.6))
GAIN = 0.98 * 2 * np.pi


def truth_file(path: Path) -> Path:
    gm = GustModelFile(GustModel(("zK_dot_ug_uinf",), np.array([[GAIN], [GAIN / 4]])), kuessner=K_OUTSIDE,
                       mode="clamped")
    path.write_text(json.dumps(gust_model_to_dict(gm)))
    return path


def run(data: Path, out: Path, sections: dict) -> tuple[dict, dict]:
    """The gust pipeline on ``data`` up to sindy-grid; (manifest stages, min-AIC model file)."""
    truth = json.loads((data / "truth.json").read_text())
    cfg = {"pipeline": str(ROOT / "pipelines" / "gust.yaml"), "data": str(data), "output": str(out),
           "ingest": truth["ingest"], "steady": {"source": "steady-case"},
           "structure": {"mode": truth["structure_mode"]}, **sections}
    path = out.parent / f"{out.name}.yaml"
    path.write_text(yaml.safe_dump(cfg))
    Runner(load_config(path), Reporter(quiet=True)).run(until="sindy-grid")
    stages = json.loads((out / "manifest.json").read_text())["stages"]
    return stages, json.loads((out / "models" / "gust_min_aic.json").read_text())


def legacy_reselect(outcome: Any, library: dict, signals: dict, fit_cases: list, terms: list, ref: Any,
                    structure: Any, rom: dict, run_grid: Any, progress: Any = None) -> Any:
    """The previous step (it printed no progress), with the first grid pass on the classical functions the stage
    ran before it (today's stage runs none)."""
    from svgpipe.ident.sindy.library import features_of_cases
    from svgpipe.ident.sindy.simulator import CoupledRomSimulator

    if outcome is None:
        features = features_of_cases(signals, ref, terms, formulation=str(library.get("formulation", "derivative")))
        outcome = run_grid(features, CoupledRomSimulator(tuple(terms), structure, ref, rom))
    return legacy_indicial_fit.reselect_with_fitted_indicial(outcome, library, signals, fit_cases, terms, ref,
                                                             structure, rom, run_grid)


def gain_error(model: dict) -> float:
    coef = dict(zip(model["terms"], model["coefficients"][0], strict=True))
    return (coef.get("zK_dot_ug_uinf", 0.0) + coef.get("ug_dot_uinf", 0.0)) / GAIN - 1.0


def slope_error(model: dict, term: str) -> float:
    """Relative error of the free-wing truth's lift slope ``term`` (coefficient x phi(inf), phi(inf) = 1) in dC_L'."""
    return dict(zip(model["terms"], model["coefficients"][0], strict=True)).get(term, 0.0) / GAIN - 1.0


def main() -> None:
    with tempfile.TemporaryDirectory(prefix="bench-indicial-") as tmp:
        base = Path(tmp)
        data = base / "data"
        synthesize(truth_file(base / "truth.json"), data, warts=True, dt=2e-3, design=bench_design(),
                   structure="clamped")
        fit = {"sindy-grid": GRID, "library": {"indicial": "fit"}}
        fixed, m_fixed = run(data, base / "fixed", {"sindy-grid": GRID})
        today, m_today = run(data, base / "fit", fit)
        current = sindy_grid_stage.reselect_with_fitted_indicial
        sindy_grid_stage.reselect_with_fitted_indicial = legacy_reselect
        try:
            start = time.perf_counter()
            legacy, m_legacy = run(data, base / "legacy", fit)
            print(f"   legacy run {time.perf_counter() - start:.1f} s")
        finally:
            sindy_grid_stage.reselect_with_fitted_indicial = current
        t_fixed, t_fit, t_old = (s["sindy-grid"]["wall_time_s"] for s in (fixed, today, legacy))
        note = today["sindy-grid"]["notes"].get("indicial_fit", {})
        old_note = legacy["sindy-grid"]["notes"].get("indicial_fit", {})
        common = "sindy-grid stage, clamped wing, 3-term Kuessner truth outside the library, 8 gust cases, dt 2 ms"
        record("indicial_fit_vs_fixed", t_fit, "s", baseline=t_fixed, baseline_name="indicial fixed",
               note=f"{common}; fit {t_fit / t_fixed:.2f}x the fixed time ({note.get('nfev')} residual evaluations, "
                    f"{note.get('jacobian')} Jacobian); held-out NRMSE fixed {held_out_nrmse(m_fixed):.2e}, "
                    f"fit {held_out_nrmse(m_today):.2e}; steady gain error {gain_error(m_today):+.2%}")
        record("indicial_fit_vs_legacy", t_fit, "s", baseline=t_old, baseline_name="fit at 456c6e4",
               note=f"{common}; today {t_fit:.2f} s, previous path {t_old:.2f} s ({old_note.get('nfev')} "
                    f"simulation-error evaluations, finite differences), {t_old / t_fixed:.2f}x the fixed time; "
                    f"steady gain error today {gain_error(m_today):+.2%}, previous {gain_error(m_legacy):+.2%}")

        free = base / "free"
        synthesize(free_truth_file(base / "free_truth.json"), free, warts=True, dt=2e-3, design=bench_design())
        f_fixed, _ = run(free, base / "free_fixed", {"sindy-grid": GRID})
        f_fit, m_free = run(free, base / "free_fit", fit)
        t_ffixed, t_ffit = f_fixed["sindy-grid"]["wall_time_s"], f_fit["sindy-grid"]["wall_time_s"]
        f_note = f_fit["sindy-grid"]["notes"].get("indicial_fit", {})
        n_terms = [sum(c != 0.0 for c in row) for row in m_free["coefficients"]]
        n_rounds = len(f_note.get("rounds", []))
        record("indicial_fit_vs_fixed_free", t_ffit, "s", baseline=t_ffixed, baseline_name="indicial fixed",
               note=f"sindy-grid stage, free wing, 3-term Wagner and Kuessner truth outside the library (3 + 3 "
                    f"terms), 8 gust cases; fit {t_ffit / t_ffixed:.2f}x the fixed time ({n_rounds} "
                    f"rounds of fit and grid, {f_note.get('nfev')} residual evaluations); selected {n_terms[0]} + "
                    f"{n_terms[1]} terms, held-out NRMSE {held_out_nrmse(m_free):.2e}; steady gains' errors: pitch "
                    f"lift slope (z_W'(theta)) {slope_error(m_free, 'zW_dot_theta'):+.2%}, gust "
                    f"{slope_error(m_free, 'zK_dot_ug_uinf'):+.2%}")


def free_truth_file(path: Path) -> Path:
    """Issue 26's free-wing truth of ``tests/test_end_to_end_indicial_fit.py``: dC_L' = g (z_W'(theta) - (b/u_inf)
    z_W'(h'/b) + z_K'), dC_M' = dC_L' / 4, g = 2 pi x 0.98, over 3-term Wagner and Kuessner functions of our own."""
    from svgpipe.physics.terms import BASE_INPUTS

    wagner = IndicialFunction("w_outside", (0.09, 0.24, 0.17), (0.03, 0.21, 0.9))
    cl = {"zW_dot_theta": GAIN, "zW_dot_hdot_b": -GAIN * 1.77 / 70.0, "zK_dot_ug_uinf": GAIN}
    coef = np.array([[cl.get(t, 0.0) for t in BASE_INPUTS], [0.25 * cl.get(t, 0.0) for t in BASE_INPUTS]])
    gm = GustModelFile(GustModel(BASE_INPUTS, coef), wagner=wagner, kuessner=K_OUTSIDE)
    path.write_text(json.dumps(gust_model_to_dict(gm)))
    return path


if __name__ == "__main__":
    main()
