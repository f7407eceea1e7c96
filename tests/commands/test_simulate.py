import dataclasses
import json

import numpy as np
import pandas as pd
import pytest
from scipy.signal import lsim

from svgpipe.commands.simulate import run_simulate, write_table
from svgpipe.errors import InputError, SvgpipeError
from svgpipe.models.gust_file import save_gust_model
from svgpipe.models.simulate import simulate_gust
from svgpipe.physics.gust import gust_1cos, gust_H_from_k
from svgpipe.physics.indicial import kuessner_filter
from svgpipe.synth.paper_models import paper_eq14_model

COLUMNS = ["t", "dCL", "dCM", "h", "theta", "h_dot", "theta_dot", "h_ddot", "theta_ddot"]


def test_defaults_and_columns():
    model = paper_eq14_model()
    df = simulate_gust(model, k=0.4, sign=1)
    assert list(df.columns) == COLUMNS
    H = gust_H_from_k(0.4, model.reference)
    assert df.t.iloc[-1] == pytest.approx(2 * H / 70.0 + 1.0, abs=1e-3)
    assert df.t.diff().iloc[1:].max() == pytest.approx(1e-3)
    assert df.isna().sum().sum() == 0
    short = simulate_gust(model, k=2.0, sign=1)  # 2H/u = 79 ms: dt refined to 200 steps per gust
    assert short.t.iloc[1] == pytest.approx(2 * gust_H_from_k(2.0, model.reference) / 70.0 / 200)


def test_clamped_model_equals_kuessner_closed_form():
    model = dataclasses.replace(paper_eq14_model(), mode="clamped")
    df = simulate_gust(model, k=1.0, sign=-1, gust_t0=0.1, duration=0.6, dt=1e-3)
    ref = model.reference
    # the simulation integrates the continuous gust exactly; the closed form's Kuessner filter takes its input
    # linear between samples, so it is evaluated on a 50x finer grid (FOH error ~ (dt/50)^2) and sampled
    fine = np.arange(0, 50 * (len(df) - 1) + 1) * (1e-3 / 50)
    ug, _ = gust_1cos(fine, amplitude=-7.62, H=gust_H_from_k(1.0, ref), t0=0.1, ref=ref)
    zK, _ = kuessner_filter(fine, ug / ref.u_inf, ref)
    np.testing.assert_allclose(df.dCL, 6.21 * zK[::50], rtol=0, atol=1e-7 * np.max(np.abs(df.dCL)))
    assert df.dCL.min() < -0.2 and np.all(df.h == 0)


def test_sign_symmetry_up_to_nonlinearity():
    model = paper_eq14_model()
    up = simulate_gust(model, k=0.6, sign=1)
    down = simulate_gust(model, k=0.6, sign=-1)
    assert np.max(np.abs(up.dCL + down.dCL)) < 1e-3 * np.max(np.abs(up.dCL))
    assert up.dCL.max() > 0.1


def test_bad_arguments():
    with pytest.raises(ValueError, match="sign"):
        simulate_gust(paper_eq14_model(), k=0.4, sign=0)
    with pytest.raises(ValueError, match="prescribed"):
        simulate_gust(dataclasses.replace(paper_eq14_model(), mode="prescribed"), k=0.4, sign=1)


@pytest.mark.parametrize("ext", [".csv", ".parquet"])
def test_write_table_round_trip(tmp_path, ext):
    df = pd.DataFrame({"t": [0.0, 0.001], "dCL": [0.0, 1.5e-7]})
    path = tmp_path / f"out{ext}"
    write_table(df, path)
    back = pd.read_csv(path) if ext == ".csv" else pd.read_parquet(path)
    pd.testing.assert_frame_equal(back, df)
    assert not list(tmp_path.glob("*.tmp"))


def test_write_table_bad_extension(tmp_path):
    with pytest.raises(InputError, match="unsupported output extension"):
        write_table(pd.DataFrame({"t": [0.0]}), tmp_path / "out.xlsx")


def lpv_file(tmp_path):
    """A 1-state LPV model: dCL_svg = -0.2 * (first-order lag of p), dCM_svg = 0."""
    doc = {"schema": "svgpipe.lpv/1", "A0": [[-20.0]], "A1": [[0.0]], "B0": [[20.0]], "B1": [[0.0]],
           "C0": [[-0.2], [0.0]], "C1": [[0.0], [0.0]], "D0": [[0.0], [0.0]], "D1": [[0.0], [0.0]]}
    path = tmp_path / "lpv.json"
    path.write_text(json.dumps(doc))
    return path


def test_run_simulate_gust_only_writes_table(tmp_path):
    model_path = tmp_path / "m.json"
    save_gust_model(paper_eq14_model(), model_path)
    out = tmp_path / "sim.parquet"
    df = run_simulate(model_path, gust_k=0.4, sign=-1, out=out)
    pd.testing.assert_frame_equal(pd.read_parquet(out), df)
    pd.testing.assert_frame_equal(df, simulate_gust(paper_eq14_model(), k=0.4, sign=-1))


def test_run_simulate_with_lpv_adds_loads(tmp_path):
    """Clamped model, no gust: dCL = the LPV output, i.e. -0.2 * lag(z_K(theta_svg)) -- via lsim."""
    model_path = tmp_path / "m.json"
    save_gust_model(dataclasses.replace(paper_eq14_model(), mode="clamped"), model_path)
    df = run_simulate(model_path, lpv=lpv_file(tmp_path), svg="step", dt=1e-3)
    t = df.t.to_numpy()
    assert t[-1] == pytest.approx(2.0)
    p, _ = kuessner_filter(t, df.theta_svg.to_numpy(), paper_eq14_model().reference)
    _, y, _ = lsim(([[-20.0]], [[20.0]], [[-0.2]], [[0.0]]), p, t)
    np.testing.assert_allclose(df.dCL, y, atol=1e-9)
    assert df.dCL.min() < -0.05 and np.all(df.dCM == 0)


def test_run_simulate_user_errors(tmp_path):
    model_path = tmp_path / "m.json"
    save_gust_model(paper_eq14_model(), model_path)
    with pytest.raises(SvgpipeError, match="nothing to simulate"):
        run_simulate(model_path)
    with pytest.raises(SvgpipeError, match="go together"):
        run_simulate(model_path, gust_k=0.4, svg="step")
    with pytest.raises(InputError, match="neither a schedule name"):
        run_simulate(model_path, gust_k=0.4, lpv=lpv_file(tmp_path), svg="nope")
    bad = tmp_path / "sched.csv"
    bad.write_text("t,theta_svg\n0,0\n0.1,abc\n")
    with pytest.raises(InputError) as exc:
        run_simulate(model_path, gust_k=0.4, lpv=lpv_file(tmp_path), svg=str(bad))
    assert exc.value.line == 3 and exc.value.column == "theta_svg"
    with pytest.raises(InputError, match="LPV model"):
        run_simulate(model_path, gust_k=0.4, lpv=model_path, svg="step")


def test_prescribed_model_needs_and_uses_a_measured_motion(tmp_path):
    """A model identified with prescribed motion is driven by a motion CSV; the loads equal the
    prescribed-mode ROM fed with the exact motion and its exact derivatives (Savitzky-Golay error only)."""
    from svgpipe.physics.rom import coupled_rom
    from svgpipe.physics.rom_types import CaseForcing

    model = dataclasses.replace(paper_eq14_model(), mode="prescribed")
    path = tmp_path / "prescribed.json"
    save_gust_model(model, path)
    with pytest.raises(InputError, match="needs --motion"):
        run_simulate(path, gust_k=0.4)
    t = np.arange(0.0, 1.5, 1e-3)
    w_h, w_t, a_h, a_t = 8.0, 13.0, 0.05, 0.02
    exact = {"h": a_h * np.sin(w_h * t), "h_dot": a_h * w_h * np.cos(w_h * t),
             "h_ddot": -a_h * w_h**2 * np.sin(w_h * t), "theta": a_t * np.sin(w_t * t),
             "theta_dot": a_t * w_t * np.cos(w_t * t), "theta_ddot": -a_t * w_t**2 * np.sin(w_t * t)}
    csv = tmp_path / "motion.csv"
    pd.DataFrame({"t": t, "h": exact["h"], "theta": exact["theta"]}).to_csv(csv, index=False)
    df = run_simulate(path, gust_k=0.4, motion=csv)
    ref = model.reference
    ug, ugd = gust_1cos(t, amplitude=7.62, H=gust_H_from_k(0.4, ref), t0=0.0, ref=ref)
    res = coupled_rom(model.model.terms, model.model.coefficients[None], [CaseForcing(t, ug, ugd, motion=exact)],
                      structure=model.structure, ref=ref, mode="prescribed")
    peak = np.abs(res.dCL[0, 0]).max()
    assert np.abs(df["dCL"].to_numpy() - res.dCL[0, 0]).max() < 1e-4 * peak
    np.testing.assert_allclose(df["h"], exact["h"], atol=1e-12)
    free = tmp_path / "free.json"
    save_gust_model(paper_eq14_model(), free)
    with pytest.raises(SvgpipeError, match="--motion is for models in mode 'prescribed'"):
        run_simulate(free, gust_k=0.4, motion=csv)


def test_run_simulate_with_a_heave_scheduled_lpv_flies_to_the_fixed_point(tmp_path):
    """--lpv with a model scheduled by z_K(theta_SVG) and the heave h (the heave-coupled truth), free wing: the
    output is the fixed point -- the LPV loads recomputed here from the output's own heave, flown once through
    the ROM (simulate_forcing), give the output back (1e-9) -- and not the flight with the loads of a still
    wing (off by more than 1e-4)."""
    from svgpipe.models.lpv_file import LpvModelFile, Scheduling, lpv_model_to_dict
    from svgpipe.models.simulate import simulate_forcing
    from svgpipe.physics.lpv import simulate_lpv
    from svgpipe.synth.svg_truth import heave_coupled_svg_truth

    svg = heave_coupled_svg_truth()
    lpv_path = tmp_path / "lpv_h.json"
    sch = Scheduling(signals=(("z_K(theta_svg)", "rad"), ("h", "m")), input=("z_K(theta_svg)", "rad"))
    lpv_path.write_text(json.dumps(lpv_model_to_dict(LpvModelFile(svg.model, scheduling=sch))))
    model_path = tmp_path / "m.json"
    save_gust_model(paper_eq14_model(), model_path)
    df = run_simulate(model_path, lpv=lpv_path, svg="step", dt=2e-3)
    t, theta = df.t.to_numpy(), df.theta_svg.to_numpy()
    p, _ = kuessner_filter(t, theta, paper_eq14_model().reference)
    zeros = np.zeros_like(t)

    def flight(h):
        y, _ = simulate_lpv(svg.model, t, np.column_stack([p, h]), p)
        return simulate_forcing(paper_eq14_model(), t, zeros, zeros, y)

    again = flight(df.h.to_numpy())
    np.testing.assert_allclose(again[["dCL", "dCM", "h"]].to_numpy(), df[["dCL", "dCM", "h"]].to_numpy(), rtol=0,
                               atol=1e-9)
    still = flight(zeros)
    assert np.max(np.abs(still.dCL.to_numpy() - df.dCL.to_numpy())) > 1e-4
    assert np.ptp(df.h) > 0.01
