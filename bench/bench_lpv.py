"""LPV (Eq. 18) simulation and output-error fit on a demo-size SVG dataset.

Dataset: ``paper_like_svg_truth`` driven by the five ``SVG_SCHEDULES`` (2 s each, dt = 1 ms, p = u =
Kuessner-filtered theta_SVG). Figures:
- one LPV simulation of one case: ours (4th-order Magnus + own batched expm + prefix scan) vs solve_ivp
  (DOP853, rtol 1e-10, p and u interpolated linearly), with the deviation;
- the two kernels against their library / naive versions: batched expm vs scipy.linalg.expm on the stack,
  the prefix scan vs a Python loop;
- one residual evaluation of the fit (all cases; C, D by variable projection) vs the naive residual
  (solve_ivp per case);
- fit_lpv (2 states, leave-one-out on "fast_step") wall time and evaluations, held-out NRMSE of LPV and LTI;
- sweep_states over 1..4 states.

    .venv/bin/python -m bench.bench_lpv [--dt 1e-3] [--no-sweep]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import scipy.linalg
from scipy.integrate import solve_ivp

from bench.results import record
from svgpipe.ident.lpv_fit import fit_lpv, predict_lpv, single_threaded_blas, sweep_states, sweep_table
from svgpipe.physics.lpv import affine_recurrence, batched_expm, simulate_lpv
from svgpipe.synth.svg_truth import SVG_SCHEDULES, paper_like_svg_truth, svg_angle, synthetic_svg_case

HELD_OUT = "fast_step"


def _best_of(fn, repeat: int = 5) -> float:
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _solve_ivp_lpv(model, t, p, u):
    def rhs(tau, x):
        pk, uk = np.interp(tau, t, p), np.interp(tau, t, u)
        return (model.A0 + pk * model.A1) @ x + (model.B0[:, 0] + pk * model.B1[:, 0]) * uk

    sol = solve_ivp(rhs, (t[0], t[-1]), np.zeros(model.n_x), t_eval=t, method="DOP853", rtol=1e-10, atol=1e-13)
    x = sol.y.T
    return x @ model.C0.T + p[:, None] * (x @ model.C1.T) + u[:, None] @ model.D0.T + (p * u)[:, None] @ model.D1.T


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--dt", type=float, default=1e-3)
    ap.add_argument("--no-sweep", action="store_true")
    args, _ = ap.parse_known_args()

    truth = paper_like_svg_truth()
    t = np.arange(0.0, 2.0 + args.dt / 2, args.dt)
    cases = {name: synthetic_svg_case(truth, t, svg_angle(t, k)) for name, k in SVG_SCHEDULES.items()}
    n_cases, n_t = len(cases), len(t)
    desc = f"{n_cases} SVG cases x {n_t} samples (dt {args.dt * 1e3:g} ms)"
    _, p, u, _ = cases[HELD_OUT]

    with single_threaded_blas():
        # one simulation
        t_ours = _best_of(lambda: simulate_lpv(truth, t, p, u))
        t0 = time.perf_counter()
        y_ref = _solve_ivp_lpv(truth, t, p, u)
        t_ivp = time.perf_counter() - t0
        dev = float(np.max(np.abs(simulate_lpv(truth, t, p, u)[0] - y_ref)) / np.max(np.abs(y_ref)))
        record("lpv_simulate_one_case", t_ours * 1e3, "ms", baseline=t_ivp * 1e3, baseline_name="solve_ivp DOP853",
               note=f"{n_t} samples, 2 states; max deviation {dev:.1e} of peak vs solve_ivp rtol 1e-10")

        # kernels
        rng = np.random.default_rng(0)
        M = rng.normal(size=(n_t, 3, 3)) * 0.04
        t_expm = _best_of(lambda: batched_expm(M))
        t_scipy = _best_of(lambda: scipy.linalg.expm(M), repeat=2)
        record("lpv_batched_expm", t_expm * 1e3, "ms", baseline=t_scipy * 1e3, baseline_name="scipy.linalg.expm",
               note=f"stack of {n_t} 3x3 matrices")
        Phi = np.eye(2) * 0.99 + 0.001 * rng.normal(size=(n_t, 2, 2))
        g = rng.normal(size=(n_t, 2))

        def loop():
            x = np.zeros((n_t + 1, 2))
            for k in range(n_t):
                x[k + 1] = Phi[k] @ x[k] + g[k]
            return x

        t_scan = _best_of(lambda: affine_recurrence(Phi, g, np.zeros(2)))
        t_loop = _best_of(loop, repeat=2)
        record("lpv_prefix_scan", t_scan * 1e3, "ms", baseline=t_loop * 1e3, baseline_name="python loop",
               note=f"x[k+1] = Phi[k] x[k] + g[k], {n_t} steps, 2 states")

        # one residual evaluation of the fit: all cases
        t_res = _best_of(lambda: [simulate_lpv(truth, *c[:3]) for c in cases.values()])
        t0 = time.perf_counter()
        for tt, pp, uu, _ in cases.values():
            _solve_ivp_lpv(truth, tt, pp, uu)
        t_res_ivp = time.perf_counter() - t0
        record("lpv_residual_all_cases", t_res * 1e3, "ms", baseline=t_res_ivp * 1e3,
               baseline_name="solve_ivp per case", note=desc)

    # the fit (fit_lpv limits BLAS threads itself)
    train = [c for name, c in cases.items() if name != HELD_OUT]
    t0 = time.perf_counter()
    lpv = fit_lpv(train, 2)
    t_fit = time.perf_counter() - t0
    t0 = time.perf_counter()
    lti = fit_lpv(train, 2, scheduled=False)
    t_fit_lti = time.perf_counter() - t0
    _, e_lpv = predict_lpv(lpv, [cases[HELD_OUT]])
    _, e_lti = predict_lpv(lti, [cases[HELD_OUT]])
    record("lpv_fit_2_states", t_fit, "s",
           note=f"{n_cases - 1} training cases x {n_t} samples, {lpv.n_function_evals} residual evaluations; "
                f"held-out '{HELD_OUT}' NRMSE dCL {e_lpv[0, 0]:.1e}, dCM {e_lpv[0, 1]:.1e}")
    record("lti_oe_fit_2_states", t_fit_lti, "s",
           note=f"best output-error LTI, held-out NRMSE dCL {e_lti[0, 0]:.3f}, dCM {e_lti[0, 1]:.3f}")
    if not args.no_sweep:
        t0 = time.perf_counter()
        fits = sweep_states(list(cases.values()), range(1, 5))
        t_sweep = time.perf_counter() - t0
        rows = sweep_table(fits)
        summary = ", ".join(f"n={r['n_states']}: nrmse {r['mean_nrmse']:.1e} dAIC {r['delta_aic']:.0f}" for r in rows)
        record("lpv_sweep_1_to_4_states", t_sweep, "s", note=f"all {n_cases} cases; {summary}")


if __name__ == "__main__":
    main()
