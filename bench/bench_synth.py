"""How long `svgpipe synth` takes for the full design at dt = 1 ms, and what the batched ROM saves.

Run from the repo root: ``.venv/bin/python -m bench.bench_synth``.

- ``synth_paper_eq14_full``: wall time of :func:`synthesize` (paper-eq14, full design, warts, noise),
  compared with the naive way of simulating the same cases: one ``solve_ivp`` call per case
  (:func:`coupled_rom_reference`), timed on a subset of cases and extrapolated by sample count
  (the record's note says which), plus the file writing time measured in our run.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from bench.results import record
from svgpipe.physics.rom import coupled_rom_reference
from svgpipe.synth.design import paper_design
from svgpipe.synth.generate import synthesize
from svgpipe.synth.truth import _forcing, resolve_truth, simulate_cases

DT = 1e-3
N_NAIVE = 2  # cases timed with the naive path (extrapolated to all by sample count)


def main() -> None:
    design = paper_design()
    truth = resolve_truth("paper-eq14")
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        s = synthesize("paper-eq14", Path(tmp) / "ds", dt=DT, warts=True, noise=5e-4)
        ours = time.perf_counter() - t0
        t1 = time.perf_counter()
        sigs = simulate_cases(truth, design.cases, DT)
        sim_time = time.perf_counter() - t1
    write_time = ours - sim_time

    gm = truth.gust_model
    assert gm is not None
    active = [c for c in design.cases if c.case_id != "steady"]
    # the naive path is timed on the shortest cases (its cost per sample is about the same on every case) and
    # extrapolated by sample count: within the module's budget
    pick = sorted(active, key=lambda c: c.duration(truth.reference.b, truth.reference.u_inf))[:N_NAIVE]
    n_pick = n_all = 0
    dev = 0.0
    t2 = time.perf_counter()
    for case in pick:
        f, _ = _forcing(truth, case, DT)
        r = coupled_rom_reference(gm.model.terms, gm.model.coefficients[None], [f], structure=gm.structure,
                                  ref=gm.reference, wagner=gm.wagner, kuessner=gm.kuessner, mode=gm.mode)
        sig = sigs[design.cases.index(case)]
        dev = max(dev, float(np.max(np.abs(r.dCL[0, 0] - sig.dCL))), float(np.max(np.abs(r.dCM[0, 0] - sig.dCM))))
        n_pick += len(f.t)
    naive_pick = time.perf_counter() - t2
    n_all = sum(len(sg.t) for sg, c in zip(sigs, design.cases, strict=True) if c.case_id != "steady")
    naive = naive_pick * n_all / n_pick + write_time
    record("synth_paper_eq14_full", ours, "s", baseline=naive, baseline_name="solve_ivp per case",
           note=f"{len(s.case_ids)} cases, {s.n_rows} rows, dt=1 ms, warts+noise; naive timed on {N_NAIVE} cases "
                f"({n_pick} of {n_all} samples) and extrapolated, plus the same file writing; "
                f"max |dC| deviation batched vs solve_ivp {dev:.1e}")


if __name__ == "__main__":
    main()
