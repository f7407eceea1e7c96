"""The coupled ROM with the apparent-mass terms h'''/b and theta''' (term registry ``APPARENT_MASS``).

Reference numbers: the potential-flow truth of :mod:`svgpipe.synth.potential` (its own solve_ivp integration, the
load/acceleration loop solved there independently) written as a gust model over the library's terms, with the truth's
own Wagner (R.T. Jones) and Kuessner (3-term) functions; the ROM must reproduce its loads and motion for the free,
prescribed and clamped wing. With tau = b / u_inf and eta the lift-slope factor::

    dC_L' = eta 2 pi (z_W'(theta) - tau z_W'(h'/b) + tau/2 z_W'(theta') + z_K') + pi tau theta'' - pi tau^2 h'''/b
    dC_M' = eta pi/2 (the same bracket)                                      - pi/4 tau theta'' - pi/16 tau^2 theta'''
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from svgpipe.ident.sindy.integral_form import integral_features, integrated_inputs
from svgpipe.ident.sindy.library import eq13_inputs
from svgpipe.ident.sindy.simulator import CoupledRomSimulator, EvalCase
from svgpipe.models.gust_file import GustModelFile, gust_model_to_dict
from svgpipe.models.loaded import load_model
from svgpipe.physics.gust import OneMinusCosGust
from svgpipe.physics.indicial import KUESSNER_3TERM, WAGNER_JONES
from svgpipe.physics.reference import Reference
from svgpipe.physics.rom import coupled_rom, coupled_rom_reference
from svgpipe.physics.rom_linear import linear_rom_response
from svgpipe.physics.rom_types import CaseForcing, CoupledRom, GustModel
from svgpipe.physics.structure import PAPER_STRUCTURE
from svgpipe.physics.terms import BASE_INPUTS, DEFAULT_INPUTS
from svgpipe.synth.potential import PotentialFlowModel, potential_rom

REF = Reference(chord=3.54, span=0.708, u_inf=70.0, rho=1.225)
TAU = REF.b / REF.u_inf
ETA = 0.9
TERMS = ("zW_dot_theta", "zW_dot_hdot_b", "zW_dot_theta_dot", "zK_dot_ug_uinf", "theta_ddot", "h_dddot_b",
         "theta_dddot")
_G = ETA * 2 * np.pi
COEF = np.array([[_G, -_G * TAU, _G * TAU / 2, _G, np.pi * TAU, -np.pi * TAU**2, 0.0],
                 [_G / 4, -_G * TAU / 4, _G * TAU / 8, _G / 4, -np.pi / 4 * TAU, 0.0, -np.pi / 16 * TAU**2]])
"""synth.potential's truth (eta = 0.9, a = 0, C_M about mid-chord) as a gust model over TERMS (module docstring)."""
T = np.arange(0.0, 0.6, 1e-3)


def _gust(k: float, sign: int = 1) -> CaseForcing:
    gust = OneMinusCosGust(sign * 7.62, np.pi * REF.b / k, 0.05, REF.u_inf)
    return CaseForcing(T, *gust.velocity(T), gust=gust)


CASES = [_gust(0.2), _gust(1.0, -1), _gust(2.0)]


def _rom(mode: str) -> CoupledRom:
    return CoupledRom(PAPER_STRUCTURE, REF, wagner=WAGNER_JONES, kuessner=KUESSNER_3TERM, mode=mode)  # type: ignore


def _truth(mode: str, cases=CASES):
    return potential_rom(PotentialFlowModel(), cases, structure=PAPER_STRUCTURE, ref=REF, mode=mode)  # type: ignore


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.nanmax(np.abs(a - b)) / np.nanmax(np.abs(b)))


def test_the_apparent_mass_inputs_are_registered_but_not_in_the_default_library() -> None:
    assert {"h_dddot_b", "theta_dddot"} <= set(BASE_INPUTS)
    assert not {"h_dddot_b", "theta_dddot"} & set(DEFAULT_INPUTS)
    assert DEFAULT_INPUTS == BASE_INPUTS[:8]


@pytest.mark.parametrize("outputs", [("dCL", "dCM", "theta", "h", "h_ddot", "theta_ddot")])
def test_free_wing_reproduces_the_potential_flow_truth(outputs) -> None:
    """Eq. 1 with loads that depend on the accelerations: the loop solved exactly, loads to 1e-6 of the peak (the
    rest is synth.potential's cubic interpolation of the gust); without the apparent-mass terms 100x off or worse."""
    truth = _truth("free")
    ours = coupled_rom(TERMS, COEF, CASES, _rom("free"))
    for o in outputs:  # the accelerations carry the truth's interpolation error most: 1.6e-6 for theta''
        assert _rel(getattr(ours, o)[0], getattr(truth, o)[0]) < (3e-6 if o.endswith("ddot") else 1e-6), o
    without = COEF.copy()
    without[:, 5:] = 0.0
    bad = coupled_rom(TERMS, without, CASES, _rom("free"))
    assert _rel(bad.dCL[0], truth.dCL[0]) > 1e-4
    assert _rel(bad.h_ddot[0], truth.h_ddot[0]) > 1e-4
    ref = coupled_rom_reference(TERMS, COEF, CASES, _rom("free"), stack_cases=True)
    assert _rel(ref.dCL[0], truth.dCL[0]) < 1e-6 and _rel(ref.dCM[0], truth.dCM[0]) < 1e-6


def test_prescribed_wing_reproduces_the_potential_flow_truth() -> None:
    """The free truth's motion prescribed: the accelerations are known inputs, the loads their feed-through."""
    free = _truth("free")
    cases = [CaseForcing(c.t, c.u_g, c.u_g_dot, gust=c.gust,
                         motion={k: getattr(free, k)[0, i] for k in ("h", "theta", "h_dot", "theta_dot", "h_ddot",
                                                                      "theta_ddot")})
             for i, c in enumerate(CASES)]
    truth = _truth("prescribed", cases)
    ours = coupled_rom(TERMS, COEF, cases, _rom("prescribed"))
    # 2e-5: the ROM holds the sampled motion linear between samples, synth.potential interpolates it cubically
    # (the Wagner filters' inputs); the apparent-mass part itself is exact (below)
    assert _rel(ours.dCL[0], truth.dCL[0]) < 5e-5 and _rel(ours.dCM[0], truth.dCM[0]) < 5e-5
    lin = linear_rom_response(TERMS, COEF, cases, _rom("prescribed"))
    assert _rel(lin.dCL[0], ours.dCL[0]) < 1e-12 and _rel(lin.dCM[0], ours.dCM[0]) < 1e-12
    # the prescribed h''/b feeds through: the apparent-mass part is what the no-apparent-mass model misses
    without = COEF.copy()
    without[:, 5:] = 0.0
    bad = coupled_rom(TERMS, without, cases, _rom("prescribed"))
    am = -np.pi * TAU**2 * free.h_ddot[0] / REF.b
    np.testing.assert_allclose(ours.dCL[0] - bad.dCL[0], am, atol=1e-12 * np.abs(am).max())


@pytest.mark.parametrize("load, acc", [(0, 5), (0, 6), (1, 5), (1, 6)])
def test_each_apparent_mass_coefficient_feeds_its_acceleration_into_its_load(load: int, acc: int) -> None:
    """Prescribed motion: adding c to one apparent-mass coefficient (the jerk h'''/b or theta''' in dC_L' or dC_M')
    adds c times that acceleration (h''/b or theta'') to that load and nothing to the other (COEF has no load
    feedback): every entry of the 2 x 2 feed-through, the cross ones included (issue 33, blind set 3 mutant 08)."""
    free = _truth("free", CASES[:1])
    motion = {k: getattr(free, k)[0, 0] for k in ("h", "theta", "h_dot", "theta_dot", "h_ddot", "theta_ddot")}
    case = CaseForcing(CASES[0].t, CASES[0].u_g, CASES[0].u_g_dot, gust=CASES[0].gust, motion=motion)
    c = 1e-3
    bumped = COEF.copy()
    bumped[load, acc] += c
    base = coupled_rom(TERMS, COEF, [case], _rom("prescribed"))
    ours = coupled_rom(TERMS, bumped, [case], _rom("prescribed"))
    fed = motion["h_ddot"] / REF.b if TERMS[acc] == "h_dddot_b" else motion["theta_ddot"]
    name, other = ("dCL", "dCM")[load], ("dCL", "dCM")[1 - load]
    got = getattr(ours, name)[0, 0] - getattr(base, name)[0, 0]
    np.testing.assert_allclose(got, c * fed, rtol=0, atol=1e-9 * c * np.abs(fed).max())
    np.testing.assert_allclose(getattr(ours, other)[0, 0], getattr(base, other)[0, 0], rtol=0, atol=1e-15)


def test_clamped_wing_reproduces_the_potential_flow_truth() -> None:
    truth = _truth("clamped")
    ours = coupled_rom(TERMS, COEF, CASES, _rom("clamped"))
    assert _rel(ours.dCL[0], truth.dCL[0]) < 1e-6 and _rel(ours.dCM[0], truth.dCM[0]) < 1e-6


def test_linear_response_matches_the_rom_with_the_structure_linearized() -> None:
    """The cheap screen (linear_rom_response: loads x Cx + u Du) equals the stepping engine to round-off."""
    rom = CoupledRom.of(_rom("free"), nonlinear_structure=False)
    coef = np.stack([COEF, 1.3 * COEF])
    lin = linear_rom_response(TERMS, coef, CASES, rom)
    step = coupled_rom(TERMS, coef, CASES, rom)
    assert _rel(lin.dCL, step.dCL) < 1e-12 and _rel(lin.dCM, step.dCM) < 1e-12


def test_load_model_simulate_equals_the_grid_simulator(tmp_path) -> None:
    """A model file with apparent-mass terms: ``load_model(...).simulate`` gives what the STLSQ grid scores."""
    path = tmp_path / "gust.json"
    gm = GustModelFile(GustModel(TERMS, COEF), reference=REF, structure=PAPER_STRUCTURE, wagner=WAGNER_JONES,
                       kuessner=KUESSNER_3TERM)
    path.write_text(json.dumps(gust_model_to_dict(gm)))
    df = load_model(path).simulate(k=0.5, sign=1, amplitude=7.62, gust_t0=0.05, duration=0.5, dt=1e-3)
    t = df["t"].to_numpy()
    gust = OneMinusCosGust(7.62, np.pi * REF.b / 0.5, 0.05, REF.u_inf)
    case = EvalCase("c", t, np.zeros((len(t), 2)), CaseForcing(t, *gust.velocity(t), gust=gust))
    sim = CoupledRomSimulator(TERMS, PAPER_STRUCTURE, REF, {"wagner": WAGNER_JONES, "kuessner": KUESSNER_3TERM})
    xhat, diverged = sim(COEF[None], [case])
    assert not diverged.any()
    np.testing.assert_allclose(df["dCL"].to_numpy(), xhat[0][0, :, 0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(df["dCM"].to_numpy(), xhat[0][0, :, 1], rtol=0, atol=1e-12)
    lin, _ = sim.linear(COEF[None], [case])  # the screen too (nonlinear Eq. 1 at a 7.6 m/s gust: close, not equal)
    assert _rel(lin[0][0, :, 0], xhat[0][0, :, 0]) < 1e-2


def test_integral_form_integrates_the_jerks_exactly_and_the_derivative_form_differentiates() -> None:
    t = np.arange(0.0, 0.3, 1e-3)
    w = 30.0
    sig = {"dCL": np.zeros_like(t), "dCM": np.zeros_like(t), "h_dot": np.sin(w * t), "h_ddot": w * np.cos(w * t),
           "theta": 1 - np.cos(w * t), "theta_dot": w * np.sin(w * t), "theta_ddot": w * w * np.cos(w * t),
           "u_g": np.zeros_like(t), "u_g_dot": np.zeros_like(t)}
    exact = integrated_inputs(t, sig, REF)
    np.testing.assert_allclose(exact["h_dddot_b"], (sig["h_ddot"] - sig["h_ddot"][0]) / REF.b, atol=1e-12)
    np.testing.assert_allclose(exact["theta_dddot"], sig["theta_ddot"] - sig["theta_ddot"][0], atol=1e-12)
    cols = integral_features(["h_dddot_b"], t, np.zeros((len(t), 1)), exact)
    np.testing.assert_allclose(cols[:, 0], exact["h_dddot_b"])
    deriv = eq13_inputs(t, sig, REF)
    jerk = -w**2 * np.sin(w * t) / REF.b
    np.testing.assert_allclose(deriv["h_dddot_b"][1:-1], jerk[1:-1], atol=2e-3 * np.abs(jerk).max())
    without = {k: v for k, v in sig.items() if k not in ("h_ddot", "theta_ddot")}
    assert "h_dddot_b" not in integrated_inputs(t, without, REF)  # not needed unless asked for
    with pytest.raises(ValueError, match="no exact integral"):
        integral_features(["h_dddot_b"], t, np.zeros((len(t), 1)), integrated_inputs(t, without, REF))


def test_apparent_mass_only_enters_linearly() -> None:
    with pytest.raises(ValueError, match="only linearly"):
        coupled_rom(("h_dddot_b*theta_dot",), np.ones((2, 1)), CASES[:1], _rom("free"))


def test_consumers_without_the_feed_through_refuse_apparent_mass_models() -> None:
    """The coupled system (to_iosystem / FMU) and the closed-loop plant read the loads as the states dCL, dCM: they
    refuse a model with non-zero apparent-mass coefficients by name instead of dropping them."""
    from svgpipe.control.plant import RomStepper
    from svgpipe.models.coupled import CoupledSystem

    gm = GustModelFile(GustModel(TERMS, COEF), reference=REF, structure=PAPER_STRUCTURE, wagner=WAGNER_JONES,
                       kuessner=KUESSNER_3TERM)
    with pytest.raises(ValueError, match="h_dddot_b, theta_dddot"):
        CoupledSystem(gm)
    with pytest.raises(ValueError, match="closed-loop plant"):
        RomStepper(gm, 1e-3)
    zero = COEF.copy()
    zero[:, 5:] = 0.0  # zero apparent-mass coefficients: nothing to refuse
    CoupledSystem(GustModelFile(GustModel(TERMS, zero), reference=REF, structure=PAPER_STRUCTURE))


def test_the_registry_checks_an_apparent_mass_signal() -> None:
    from dataclasses import replace

    from svgpipe.physics.term_registry import APPARENT_MASS, registered

    with pytest.raises(ValueError, match="apparent_mass must be"), registered(
            replace(APPARENT_MASS[0], name="bad_am", apparent_mass="h_dot")):
        pass


@pytest.mark.parametrize("mode", ["free", "prescribed"])
def test_statespace_export_has_the_feed_through(mode: str) -> None:
    """to_statespace: C and D carry the apparent-mass loads; its response (python-control, inputs linear between the
    samples) is the linear ROM's (linear_rom_response, the same hold) to round-off of the two discretizations."""
    import control

    from svgpipe.models.statespace import linear_rom_statespace

    gm = GustModelFile(GustModel(TERMS, COEF), reference=REF, structure=PAPER_STRUCTURE, wagner=WAGNER_JONES,
                       kuessner=KUESSNER_3TERM, mode=mode)
    ss = linear_rom_statespace(gm)
    free = _truth("free")
    case = CaseForcing(T, CASES[1].u_g, CASES[1].u_g_dot,
                       motion={k: getattr(free, k)[0, 1] for k in ("h", "theta", "h_dot", "theta_dot", "h_ddot",
                                                                    "theta_ddot")})
    signals = {"ug_uinf": case.u_g / REF.u_inf, "ug_dot_uinf": case.u_g_dot / REF.u_inf,
               "theta": case.motion["theta"], "theta_dot": case.motion["theta_dot"],
               "hdot_b": case.motion["h_dot"] / REF.b, "hddot_b": case.motion["h_ddot"] / REF.b,
               "theta_ddot": case.motion["theta_ddot"]}
    u = np.vstack([signals[name] for name in ss.input_labels])
    y = control.forced_response(ss, T, u).outputs
    lin = linear_rom_response(TERMS, COEF, [case], CoupledRom.of(_rom(mode), nonlinear_structure=False))
    assert _rel(y[0], lin.dCL[0, 0]) < 1e-9 and _rel(y[1], lin.dCM[0, 0]) < 1e-9
    without = linear_rom_statespace(GustModelFile(GustModel(TERMS[:5], COEF[:, :5]), reference=REF,
                                                  structure=PAPER_STRUCTURE, wagner=WAGNER_JONES,
                                                  kuessner=KUESSNER_3TERM, mode=mode))
    assert np.all(without.D == 0) and (mode == "free" or np.any(ss.D != 0))
