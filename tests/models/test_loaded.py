"""svgpipe.models.loaded: exported models used outside the pipeline.

Ground truth: the pipeline's own ROM path (the sindy-grid stage's ``case_forcing`` + ``coupled_rom``),
``coupled_rom(..., nonlinear_structure=False)`` through ``control.forced_response`` for the state-space
form, the paper's Table 3 eigenvalues, and closed-form LPV steady states.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import control
import numpy as np
import pandas as pd
import pytest

from svgpipe.errors import InputError
from svgpipe.models.gust_file import GustModelFile, dumps_gust_model
from svgpipe.models.loaded import LoadedGustModel, LoadedLpvModel, load_model
from svgpipe.models.statespace import linear_rom_statespace
from svgpipe.physics.gust import OneMinusCosGust, gust_1cos, gust_H_from_k
from svgpipe.physics.lpv import LpvModel, lpv_to_dict
from svgpipe.physics.rom import coupled_rom
from svgpipe.physics.rom_types import CaseForcing
from svgpipe.physics.rom_types import GustModel as RomGustModel
from svgpipe.physics.structure import system_matrix
from svgpipe.stages.common import case_forcing
from svgpipe.synth.paper_models import paper_eq14_model, paper_eq16_model
from svgpipe.synth.svg_truth import paper_like_svg_truth


def _write(tmp_path: Path, mf: GustModelFile, name: str = "gust_min_aic.json") -> Path:
    path = tmp_path / name
    path.write_text(dumps_gust_model(mf))
    return path


def _gust(mf: GustModelFile, k: float, sign: int, t: np.ndarray, t0: float) -> tuple[np.ndarray, np.ndarray]:
    return gust_1cos(t, amplitude=sign * 7.62, H=float(gust_H_from_k(k, mf.reference)), t0=t0, ref=mf.reference)


def test_simulate_matches_the_pipelines_own_simulation(tmp_path: Path) -> None:
    """load_model(...).simulate == the sindy-grid stage's ROM run (case_forcing + coupled_rom) on the same gust."""
    mf = paper_eq14_model()
    model = load_model(_write(tmp_path, mf))
    assert isinstance(model, LoadedGustModel) and model.kind == "gust"
    k, sign, t0, dt, duration = 0.4, -1, 0.05, 1e-3, 1.2
    sim = model.simulate(k=k, sign=sign, gust_t0=t0, dt=dt, duration=duration)
    # the pipeline: measured time series (t not starting at 0) -> case_forcing -> coupled_rom, free, nonlinear
    t = 3.0 + np.arange(len(sim)) * dt
    ug, ugd = _gust(mf, k, sign, t - 3.0, t0)
    rows = pd.DataFrame({"t": t, "u_g": ug, "u_g_dot": ugd})
    sampled = case_forcing(rows, mode="free")  # the measured gust, linear between its samples
    exact = dataclasses.replace(sampled, gust=OneMinusCosGust.from_k(k, sign, 7.62, t0, mf.reference))
    ref, ref_sampled = (coupled_rom(mf.model.terms, mf.model.coefficients, [f], structure=mf.structure,
                                    ref=mf.reference) for f in (exact, sampled))
    for col in ("dCL", "dCM", "h", "theta"):  # model.simulate integrates the known 1-cos gust exactly
        np.testing.assert_allclose(sim[col].to_numpy(), getattr(ref, col)[0, 0], rtol=0, atol=1e-12)
        peak = np.max(np.abs(sim[col]))  # and the samples' piecewise-linear gust is within 2e-4 of the peak
        assert 1e-9 * peak < np.max(np.abs(sim[col].to_numpy() - getattr(ref_sampled, col)[0, 0])) < 2e-4 * peak
    assert np.max(np.abs(sim["dCL"])) > 0.1  # a real response, not zeros


def test_equations_from_the_file(tmp_path: Path) -> None:
    model = load_model(_write(tmp_path, paper_eq14_model()))
    assert "dC_L' = -0.0992 h''/b + 6.21 z_K'(u_g/u_inf)" in model.equations()
    assert r"-0.0992 \frac{\ddot{h}}{b}" in model.equations("latex")
    with pytest.raises(ValueError):
        model.equations("pdf")


@pytest.mark.parametrize("mf", [paper_eq14_model(), paper_eq16_model()], ids=["eq14", "eq16"])
def test_statespace_agrees_with_the_linearized_rom(mf: GustModelFile) -> None:
    """forced_response of to_statespace() == coupled_rom(nonlinear_structure=False) (both exact FOH)."""
    sys = linear_rom_statespace(mf)
    assert sys.input_labels == ["ug_uinf", "ug_dot_uinf"]
    assert sys.output_labels == ["dCL", "dCM", "h", "theta"]
    ref = mf.reference
    for k, sign in ((0.1, 1), (1.0, -1)):
        t = np.arange(0.0, 1.5, 1e-3)
        ug, ugd = _gust(mf, k, sign, t, 0.05)
        rom = coupled_rom(mf.model.terms, mf.model.coefficients, [CaseForcing(t, ug, ugd)], structure=mf.structure,
                          ref=ref, nonlinear_structure=False)
        y = control.forced_response(sys, t, np.vstack([ug / ref.u_inf, ugd / ref.u_inf])).outputs
        for i, col in enumerate(("dCL", "dCM", "h", "theta")):
            expected = getattr(rom, col)[0, 0]
            np.testing.assert_allclose(y[i], expected, rtol=0, atol=1e-9 * np.max(np.abs(expected)))


def test_statespace_structure_is_eq3_and_table3() -> None:
    """With no aerodynamics, the poles are the paper's Table 3 eigenvalues and the block is Eq. 3's A."""
    base = paper_eq14_model()
    mf = GustModelFile(RomGustModel(base.model.terms, np.zeros_like(base.model.coefficients)), base.reference,
                       base.structure)
    sys = linear_rom_statespace(mf)
    np.testing.assert_allclose(sys.A[:4, :4], system_matrix(mf.structure), rtol=1e-13, atol=1e-12)
    poles = np.sort_complex(np.linalg.eigvals(sys.A[:4, :4]))
    np.testing.assert_allclose(poles, np.sort_complex([-2.95 - 134j, -2.95 + 134j, -0.619 - 31.3j, -0.619 + 31.3j]),
                               rtol=1e-9)
    # loads force Eq. 1: dCL enters h''/b with q S / (m b) / (1 - x^2/r2)
    s, r = mf.structure, mf.reference
    np.testing.assert_allclose(sys.A[2, 4], r.q * r.S / (s.mass * r.b) / (1 - s.x_theta**2 / s.r2), rtol=1e-12)


@pytest.mark.parametrize("mode", ["clamped", "prescribed"])
def test_statespace_other_modes(mode: str) -> None:
    base = paper_eq16_model()
    mf = GustModelFile(base.model, base.reference, base.structure, mode=mode)
    sys = linear_rom_statespace(mf)
    ref = mf.reference
    t = np.arange(0.0, 0.8, 1e-3)
    ug, ugd = _gust(mf, 0.4, 1, t, 0.05)
    w = 2 * np.pi * 3.0
    motion = {"h": 0.01 * np.sin(w * t), "h_dot": 0.01 * w * np.cos(w * t), "h_ddot": -0.01 * w**2 * np.sin(w * t),
              "theta": 0.02 * np.sin(w * t), "theta_dot": 0.02 * w * np.cos(w * t),
              "theta_ddot": -0.02 * w**2 * np.sin(w * t)}
    case = CaseForcing(t, ug, ugd, motion=motion if mode == "prescribed" else None)
    rom = coupled_rom(mf.model.terms, mf.model.coefficients, [case], structure=mf.structure, ref=ref, mode=mode)
    u = [ug / ref.u_inf, ugd / ref.u_inf]
    if mode == "prescribed":
        b = ref.b
        u += [motion["theta"], motion["theta_dot"], motion["h_dot"] / b, motion["h_ddot"] / b, motion["theta_ddot"]]
    assert sys.ninputs == len(u) and sys.output_labels == ["dCL", "dCM"]
    y = control.forced_response(sys, t, np.vstack(u)).outputs
    for i, col in enumerate(("dCL", "dCM")):
        expected = getattr(rom, col)[0, 0]
        np.testing.assert_allclose(y[i], expected, rtol=0, atol=1e-9 * np.max(np.abs(expected)))


def test_statespace_refuses_nonlinear_models() -> None:
    base = paper_eq14_model()
    mf = GustModelFile(RomGustModel(("h_ddot_b", "dCL*theta_dot"), np.array([[1.0, 0.5], [0.0, 0.0]])),
                       base.reference, base.structure)
    with pytest.raises(ValueError, match="linear"):
        linear_rom_statespace(mf)


def _lpv_file(tmp_path: Path, model: LpvModel) -> Path:
    path = tmp_path / "svg_lpv_min_aic.json"
    path.write_text(json.dumps({"schema": "svgpipe.lpv/1", **lpv_to_dict(model), "n_states": model.n_x,
                                "scheduling": {"definition": "kuessner(theta_svg)", "units": "rad"},
                                "metrics": {"aic": -3.0}}))
    return path


def test_lpv_frozen_statespace_and_steady_state(tmp_path: Path) -> None:
    truth = paper_like_svg_truth()
    model = load_model(_lpv_file(tmp_path, truth))
    assert isinstance(model, LoadedLpvModel) and model.kind == "lpv"
    p = 0.5
    sys = model.to_statespace(p)
    np.testing.assert_allclose(np.sort_complex(sys.poles()),
                               np.sort_complex(np.linalg.eigvals(truth.A0 + p * truth.A1)), rtol=1e-12)
    # a step of theta_SVG to p, held: p -> p (Kuessner psi -> 1), y -> frozen DC gain at p times p
    t = np.arange(0.0, 12.0, 2e-3)
    sim = model.simulate(t, np.full_like(t, np.rad2deg(p)), degrees=True)
    A, B = truth.A0 + p * truth.A1, truth.B0 + p * truth.B1
    C, D = truth.C0 + p * truth.C1, truth.D0 + p * truth.D1
    y_inf = (D - C @ np.linalg.solve(A, B))[:, 0] * p
    np.testing.assert_allclose(sim[["dCL", "dCM"]].to_numpy()[-1], y_inf, rtol=1e-6)
    np.testing.assert_allclose(np.asarray(control.dcgain(sys)).ravel() * p, y_inf, rtol=1e-10)
    assert sim["p"].iloc[0] == 0.0 and sim["p"].iloc[-1] == pytest.approx(p, rel=1e-9)
    assert "A_LTI =" in model.equations() and r"\mathbf{A}_{\text{LPV}}" in model.equations("latex")


def test_lpv_lti_simulation_matches_forced_response(tmp_path: Path) -> None:
    """With the scheduling matrices zero, simulate == forced_response of the frozen system driven by p."""
    truth = paper_like_svg_truth()
    lti = LpvModel.from_lti(truth.A0, truth.B0, truth.C0, truth.D0)
    model = load_model(_lpv_file(tmp_path, lti))
    t = np.arange(0.0, 1.0, 1e-3)
    theta = np.deg2rad(60.0) * np.clip((t - 0.1) / 0.2, 0.0, 1.0)
    sim = model.simulate(t, theta)
    y = control.forced_response(model.to_statespace(0.0), t, sim["p"].to_numpy()).outputs
    np.testing.assert_allclose(sim[["dCL", "dCM"]].to_numpy().T, y, rtol=0, atol=1e-7)


def test_bad_files(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text('{"schema": "svgpipe.sindyc/1",\n "states": }')
    with pytest.raises(InputError) as exc:
        load_model(bad)
    assert exc.value.line == 2
    other = tmp_path / "other.json"
    other.write_text('{"schema": "foo/1"}')
    with pytest.raises(InputError, match="unknown schema"):
        load_model(other)
    with pytest.raises(InputError, match="cannot read"):
        load_model(tmp_path / "missing.json")
    lpv = tmp_path / "lpv.json"
    lpv.write_text('{"schema": "svgpipe.lpv/1", "A0": [[1]]}')
    with pytest.raises(InputError, match="missing key"):
        load_model(lpv)


def _multi_file(tmp_path: Path, svg, signals, input_) -> Path:
    from svgpipe.models.lpv_file import LpvModelFile, Scheduling, lpv_model_to_dict

    path = tmp_path / "svg_lpv_multi.json"
    doc = lpv_model_to_dict(LpvModelFile(svg.model, scheduling=Scheduling(signals=signals, input=input_)))
    path.write_text(json.dumps(doc))
    return path


def test_lpv_model_scheduled_by_the_heave_needs_it_and_uses_it(tmp_path: Path) -> None:
    """A model scheduled by z_K(theta_SVG) (rad) and the heave h (m): its signals, input and units come from the
    file; simulate without h is refused naming h and the coupled alternative; with h it is Eq. 18 with
    P = (p, h), u = p built here from the angle (p = kuessner_filter, the file's filter) and the given h."""
    from svgpipe.physics.indicial import kuessner_filter
    from svgpipe.physics.lpv import simulate_lpv
    from svgpipe.synth.svg_truth import heave_coupled_svg_truth

    svg = heave_coupled_svg_truth()
    model = load_model(_multi_file(tmp_path, svg, (("z_K(theta_svg)", "rad"), ("h", "m")), ("z_K(theta_svg)", "rad")))
    assert isinstance(model, LoadedLpvModel)
    assert model.signals == ("z_K(theta_svg)", "h") and model.input == "z_K(theta_svg)" and model.needs_motion
    assert model.units == {"z_K(theta_svg)": "rad", "h": "m"}
    t = np.arange(0.0, 1.0, 1e-3)
    theta = np.deg2rad(60.0) * np.clip((t - 0.1) / 0.2, 0.0, 1.0)
    with pytest.raises(ValueError, match=r"scheduled by the wing's h \(m\).*svgpipe simulate"):
        model.simulate(t, theta)
    h = -0.05 * np.sin(7.0 * t) ** 2
    sim = model.simulate(t, theta, h=h)
    p, _ = kuessner_filter(t, theta, model.reference)
    y, _ = simulate_lpv(svg.model, t, np.column_stack([p, h]), p)
    np.testing.assert_allclose(sim[["dCL", "dCM"]].to_numpy(), y, rtol=0, atol=1e-14)
    np.testing.assert_allclose(sim[["p1", "p2", "u"]].to_numpy(), np.column_stack([p, h, p]), rtol=0, atol=1e-15)
    assert "h A2" in model.equations() and "p2 = h [m]" in model.equations()


def test_lpv_frozen_statespace_takes_one_value_per_signal(tmp_path: Path) -> None:
    """to_statespace: a mapping by name or a sequence in matrix order, each signal in its unit; the poles are
    those of A0 + p1 A1 + p2 A2; a wrong count or an unknown name is a ValueError naming the signals."""
    from svgpipe.synth.svg_truth import heave_coupled_svg_truth

    svg = heave_coupled_svg_truth()
    model = load_model(_multi_file(tmp_path, svg, (("z_K(theta_svg)", "rad"), ("h", "m")), ("z_K(theta_svg)", "rad")))
    m = svg.model
    expected = np.sort_complex(np.linalg.eigvals(m.A0 + 0.5 * m.Ap[0] - 0.05 * m.Ap[1]))
    for p in ({"h": -0.05, "z_K(theta_svg)": 0.5}, [0.5, -0.05], (0.5, -0.05)):
        np.testing.assert_allclose(np.sort_complex(model.to_statespace(p).poles()), expected, rtol=1e-12)
    with pytest.raises(ValueError, match=r"2 values of p.*z_K\(theta_svg\) \[rad\], h \[m\]"):
        model.to_statespace(0.5)
    with pytest.raises(ValueError, match="one value per scheduling signal"):
        model.to_statespace({"z_K(theta_svg)": 0.5, "theta": 0.1})


def test_lpv_model_scheduled_by_the_angle_itself(tmp_path: Path) -> None:
    """One signal that is not the input (p = theta_SVG, u = z_K(theta_SVG)): columns p1 and u, Eq. 18 with them."""
    from svgpipe.physics.indicial import kuessner_filter
    from svgpipe.physics.lpv import simulate_lpv
    from svgpipe.synth.svg_truth import angle_scheduled_svg_truth

    svg = angle_scheduled_svg_truth()
    model = load_model(_multi_file(tmp_path, svg, (("theta_svg", "rad"),), ("z_K(theta_svg)", "rad")))
    assert not model.needs_motion
    t = np.arange(0.0, 1.0, 1e-3)
    theta = np.deg2rad(45.0) * np.clip((t - 0.1) / 0.05, 0.0, 1.0)
    sim = model.simulate(t, np.rad2deg(theta), degrees=True)
    p, _ = kuessner_filter(t, theta, model.reference)
    y, _ = simulate_lpv(svg.model, t, theta, p)
    np.testing.assert_allclose(sim[["dCL", "dCM"]].to_numpy(), y, rtol=0, atol=1e-14)
    assert list(sim.columns) == ["t", "theta_svg", "p1", "u", "dCL", "dCM"]
    np.testing.assert_allclose(model.scheduling(t, theta), theta, rtol=0, atol=0)
