"""The term registry: one LibrarySignal is all a new library term needs.

Two test-only base signals are registered (``registered``) and followed through every place that reads the
registry, each against a known answer:

- ``test_hdot_b`` = h'/b (1/s), no exact integral (the integral form integrates it by quadrature);
- ``test_zmix`` = 2 z_W'(theta') - 0.5 u_g'/u_inf, a weighted sum of two built-in signals, with its exact integral
  2 z_W(theta') - 0.5 int u_g'/u_inf: a model ``dC' = c test_zmix`` must behave exactly as the built-in model
  ``dC' = 2c zW_dot_theta_dot - 0.5c ug_dot_uinf`` everywhere (library columns, integral form, ROM, linear part,
  state space, FMU C code), which is the answer the registered term is checked against.
"""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

import numpy as np
import pytest

from svgpipe.ident.sindy.library import case_features, eq13_inputs, library_terms, required_signals
from svgpipe.models.equations import gust_model_equations, term_latex, term_text
from svgpipe.models.gust_file import GustModelFile
from svgpipe.models.statespace import linear_rom_statespace
from svgpipe.physics.gust import gust_1cos, gust_H_from_k
from svgpipe.physics.reference import Reference
from svgpipe.physics.rom import coupled_rom
from svgpipe.physics.rom_equations import linearized_rom
from svgpipe.physics.rom_types import CaseForcing, GustModel
from svgpipe.physics.structure import PAPER_STRUCTURE
from svgpipe.physics.term_registry import (
    BUILTIN,
    LibrarySignal,
    library_signal,
    registered,
    running_integral,
    signal_names,
)
from svgpipe.physics.terms import SIGNALS, parse_term, term_name
from svgpipe.synth.paper_models import paper_eq14_model

REF = Reference()

HDOT_B = LibrarySignal(
    "test_hdot_b", "input", "1/s", "heave rate h'/b", "h'/b", r"\frac{\dot{h}}{b}",
    measured=lambda m: m["h_dot"] / m.ref.b, requires=("h_dot",), rom=lambda q: q["hdot_b"])
ZMIX = LibrarySignal(
    "test_zmix", "input", "rad/s^2", "2 z_W'(theta') - 0.5 u_g'/u_inf", "z_mix", r"z_{mix}",
    measured=lambda m: 2.0 * m.wagner_dot[:, 2] - 0.5 * m["u_g_dot"] / m.ref.u_inf,
    requires=("theta_dot", "theta_ddot", "u_g_dot"), rom=lambda q: 2.0 * q["zW_theta_dot"] - 0.5 * q["ug_dot_uinf"],
    integral=lambda m: 2.0 * m.wagner[:, 2] - 0.5 * m.running_integral(m["u_g_dot"] / m.ref.u_inf),
    integral_requires=("theta_dot", "u_g_dot"), integral_text="2 z_W(theta') - 0.5 int u_g'/u_inf")


def _signals(n: int = 1201, dt: float = 5e-4) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """A case with an analytic motion (heave and pitch sines) and a 1-cos gust, all derivatives exact."""
    t = np.arange(n) * dt
    w1, w2 = 2 * np.pi * 3.0, 2 * np.pi * 5.0
    h, th = 0.01 * np.sin(w1 * t), 0.02 * np.sin(w2 * t)
    ug, ugd = gust_1cos(t, amplitude=3.0, H=gust_H_from_k(0.3, REF), t0=0.0, ref=REF)
    sig = {"h": h, "h_dot": 0.01 * w1 * np.cos(w1 * t), "h_ddot": -0.01 * w1**2 * np.sin(w1 * t),
           "theta": th, "theta_dot": 0.02 * w2 * np.cos(w2 * t), "theta_ddot": -0.02 * w2**2 * np.sin(w2 * t),
           "u_g": ug, "u_g_dot": ugd, "dCL": 0.1 * np.sin(w1 * t), "dCM": 0.05 * np.sin(w2 * t)}
    sig["dCL_dot"], sig["dCM_dot"] = 0.1 * w1 * np.cos(w1 * t), 0.05 * w2 * np.cos(w2 * t)
    return t, sig


def test_builtin_registry_is_the_paper_library():
    """The built-in signals are the states of Eq. 12 and the Eq. 13 inputs, in the paper's order."""
    assert signal_names() == SIGNALS == tuple(s.name for s in BUILTIN)
    assert library_signal("zK_dot_ug_uinf").filters == ("wK",)
    assert library_signal("zW_dot_hdot_b").rom_weights() == {"zW_hdot_b": 1.0}
    assert library_signal("theta_dot").filters == ()
    with pytest.raises(ValueError, match="unknown library signal 'nope'"):
        library_signal("nope")


def test_registration_is_checked_and_temporary():
    with pytest.raises(ValueError, match="linear in the ROM quantities"):
        with registered(dataclasses.replace(HDOT_B, rom=lambda q: q["hdot_b"] ** 2)):
            pass
    with pytest.raises(ValueError, match="already registered"):
        with registered(dataclasses.replace(HDOT_B, name="theta_dot")):
            pass
    with pytest.raises(ValueError, match="unknown measured signals \\['h_dddot'\\]"):
        with registered(dataclasses.replace(HDOT_B, requires=("h_dddot",))):
            pass
    with pytest.raises(ValueError, match="kind must be 'state' or 'input'"):
        with registered(dataclasses.replace(HDOT_B, kind="output")):  # type: ignore[arg-type]
            pass
    with pytest.raises(ValueError, match="not an identifier"):
        with registered(dataclasses.replace(HDOT_B, name="h'/b")):
            pass
    with registered(HDOT_B):
        assert parse_term("test_hdot_b*dCL") == parse_term("dCL*test_hdot_b")
        assert term_name("test_hdot_b^2*theta_dot") == "theta_dot*test_hdot_b^2"  # the registry's order: new last
    with pytest.raises(ValueError, match="unknown signal 'test_hdot_b'"):
        parse_term("test_hdot_b")
    assert signal_names() == SIGNALS


def test_a_registered_term_enters_the_library_and_both_regression_forms():
    """Library building, the derivative form (the measured value) and the integral form (exact integral for zmix,
    quadrature for hdot_b), against the closed forms."""
    t, sig = _signals()
    with registered(HDOT_B, ZMIX):
        terms = library_terms()
        assert terms[-2:] == ("test_hdot_b", "test_zmix") and "dCL*test_hdot_b" in library_terms(degree=2)
        assert "h_dot" in required_signals()
        inputs = eq13_inputs(t, sig, REF)
        np.testing.assert_array_equal(inputs["test_hdot_b"], sig["h_dot"] / REF.b)
        np.testing.assert_allclose(inputs["test_zmix"], 2 * inputs["zW_dot_theta_dot"] - 0.5 * inputs["ug_dot_uinf"],
                                   rtol=0, atol=1e-12)
        theta, _ = case_features(t, sig, REF, ["test_hdot_b", "test_zmix", "zW_dot_theta_dot", "ug_dot_uinf"])
        np.testing.assert_array_equal(theta[:, 0], sig["h_dot"] / REF.b)
        integ, y = case_features(t, sig, REF, ["test_hdot_b", "test_zmix", "zW_dot_theta_dot", "ug_dot_uinf"],
                                 formulation="integral")
        np.testing.assert_array_equal(y[:, 0], sig["dCL"])
        # h'/b by quadrature: the running integral is (h - h0)/b to the trapezoidal error of a 3 Hz sine
        np.testing.assert_allclose(integ[:, 0], (sig["h"] - sig["h"][0]) / REF.b, rtol=0, atol=2e-6)
        np.testing.assert_allclose(integ[:, 0], running_integral(sig["h_dot"] / REF.b, t), rtol=0, atol=1e-15)
        # zmix exactly: the same weighted sum of the built-in exact integrals
        np.testing.assert_allclose(integ[:, 1], 2 * integ[:, 2] - 0.5 * integ[:, 3], rtol=0, atol=1e-14)


def _forcing(mode: str) -> CaseForcing:
    t, sig = _signals(n=801, dt=1e-3)
    motion = {k: sig[k] for k in ("h", "theta", "h_dot", "theta_dot", "h_ddot", "theta_ddot")}
    return CaseForcing(t, sig["u_g"], sig["u_g_dot"], motion=motion if mode == "prescribed" else None)


@pytest.mark.parametrize("mode", ["free", "prescribed", "clamped"])
def test_a_registered_term_in_the_coupled_rom_equals_its_builtin_form(mode):
    """Eq. 14 plus c0 test_zmix + c1 dCL*test_zmix (a degree-2 term, in the remainder) simulates as Eq. 14 with the
    built-in terms it stands for, in every mode (free: nonlinear Eq. 1, whose delta-acceleration reaches it through
    the Wagner feed-through phi0 theta''); the linear parts are equal too."""
    paper = paper_eq14_model().model
    c0, c1 = np.array([0.02, -0.01]), np.array([3.0, -1.0])
    with registered(ZMIX):
        terms_new = (*paper.terms, "test_zmix", "dCL*test_zmix")
        coef_new = np.column_stack([paper.coefficients, c0, c1])
        new = coupled_rom(terms_new, coef_new, [_forcing(mode)], structure=PAPER_STRUCTURE, ref=REF, mode=mode)
        A_new, B_new = linearized_rom(terms_new, coef_new, structure=PAPER_STRUCTURE, ref=REF, mode=mode)
    i, j = paper.terms.index("zW_dot_theta_dot"), paper.terms.index("ug_dot_uinf")
    coef_old = np.column_stack([paper.coefficients, 2 * c1, -0.5 * c1])
    coef_old[:, i] += 2 * c0
    coef_old[:, j] += -0.5 * c0
    terms_old = (*paper.terms, "dCL*zW_dot_theta_dot", "dCL*ug_dot_uinf")
    old = coupled_rom(terms_old, coef_old, [_forcing(mode)], structure=PAPER_STRUCTURE, ref=REF, mode=mode)
    A_old, B_old = linearized_rom(terms_old, coef_old, structure=PAPER_STRUCTURE, ref=REF, mode=mode)
    assert not new.diverged.any() and np.max(np.abs(old.dCL)) > 1e-3
    for name in ("dCL", "dCM"):
        a, b = getattr(new, name)[0, 0], getattr(old, name)[0, 0]
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-11 * np.max(np.abs(b)))
    np.testing.assert_allclose(A_new, A_old, rtol=0, atol=1e-12)
    np.testing.assert_allclose(B_new, B_old, rtol=0, atol=1e-12)


def test_hdot_b_in_the_free_rom_is_the_heave_state():
    """dCL' = k h'/b from rest gives dCL = k h/b exactly (h/b is a state of the free wing)."""
    k = 0.8
    with registered(HDOT_B):
        res = coupled_rom(("test_hdot_b", "zK_dot_ug_uinf"), np.array([[k, 0.0], [0.0, -1.0]]),
                          [_forcing("free")], structure=PAPER_STRUCTURE, ref=REF)
        A, _ = linearized_rom(("test_hdot_b",), np.array([[k], [0.0]]), structure=PAPER_STRUCTURE, ref=REF)
    assert np.max(np.abs(res.h)) > 1e-5
    np.testing.assert_allclose(res.dCL[0, 0], k * res.h[0, 0] / REF.b, rtol=0, atol=1e-9 * np.max(np.abs(res.dCL)))
    assert A[0, 4, 2] == k  # row dCL', column h'/b


def test_a_registered_term_in_the_printer_and_the_state_space():
    """Its symbols in the equations; the state space keeps the filter blocks it reads (zmix: Wagner of theta', not
    the Kuessner block) and equals that of the built-in form; a nonlinear term of it is refused by name."""
    with registered(ZMIX):
        assert term_text("test_zmix") == "z_mix" and term_latex("dCL*test_zmix^2") == r"\Delta C_L \, z_{mix}^{2}"
        eq = gust_model_equations(("dCL", "dCM"), ["test_zmix", "dCL"], [[-3.0, -20.0], [1.5, 0.0]])
        assert "dC_L' = -3.00 z_mix - 20.0 dC_L" in eq.text and r"-3.00 z_{mix}" in eq.latex
        xi = np.array([[-3.0, -20.0], [1.5, 0.0]])
        new = linear_rom_statespace(GustModelFile(GustModel(("test_zmix", "dCL"), xi)))
        with pytest.raises(ValueError, match=r"linear model; non-linear or bias terms: \['test_zmix\^2'\]"):
            linear_rom_statespace(GustModelFile(GustModel(("test_zmix^2",), np.array([[1.0], [0.0]]))))
    old = linear_rom_statespace(GustModelFile(GustModel(("zW_dot_theta_dot", "ug_dot_uinf", "dCL"),
                                                        np.array([[-6.0, 1.5, -20.0], [3.0, -0.75, 0.0]]))))
    assert [s for s in new.state_labels if s.startswith("w")] == ["wW_theta_dot_0", "wW_theta_dot_1"]
    assert list(new.state_labels) == list(old.state_labels)
    for m in "ABCD":
        np.testing.assert_allclose(getattr(new, m), getattr(old, m), rtol=0, atol=1e-12)


def test_a_registered_term_in_the_fmu_c_code(tmp_path):
    """The FMU's C evaluates the registered signal from its ROM weights: derivatives at random states equal the
    Python coupled system's (which reads the registry's rom) and the built-in form's."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Model

    from svgpipe.models.coupled import CoupledSystem
    from svgpipe.models.export_fmu.build import fmu_bytes

    c = np.array([[-3.0, -20.0, 0.4], [1.5, 0.0, -0.1]])
    with registered(ZMIX):
        gust = GustModelFile(GustModel(("test_zmix", "dCL", "dCL*test_zmix"), c))
        rom = CoupledSystem(gust)
        data, _ = fmu_bytes(rom, {"gust_model": "test"})
    old = CoupledSystem(GustModelFile(GustModel(
        ("zW_dot_theta_dot", "ug_dot_uinf", "dCL", "dCL*zW_dot_theta_dot", "dCL*ug_dot_uinf"),
        np.column_stack([2 * c[:, 0], -0.5 * c[:, 0], c[:, 1], 2 * c[:, 2], -0.5 * c[:, 2]]))))
    path = tmp_path / "rom.fmu"
    path.write_bytes(data)
    md = read_model_description(path)
    unzipped = extract(path)
    header = (Path(unzipped) / "sources" / "model_data.h").read_text()
    assert "#define LIBRARY_SIGNALS {dCL, dCM, thd, acc_h, acc_t, zW[0], zW[1], zW[2], ugd, zK, " in header
    assert ", 2.0 * zW[2] + -0.5 * ugd}" in header  # test_zmix, registered last
    fmu = FMU2Model(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.modelExchange.modelIdentifier,
                    instanceName="me")
    vr = {v.name: v.valueReference for v in md.modelVariables}
    rng = np.random.default_rng(1)
    try:
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        fmu.enterContinuousTimeMode()
        for _ in range(5):
            x, u = rng.normal(size=rom.n_states) * 0.1, rng.normal(size=len(rom.inputs))
            fmu.setReal([vr[f"x.{v.name}"] for v in rom.states], list(x))
            fmu.setReal([vr[v.name] for v in rom.inputs], list(u))
            dx = np.array(fmu.getReal([vr[f"der(x.{v.name})"] for v in rom.states]))
            with registered(ZMIX):
                py = rom.derivatives(0.0, x, u)
            np.testing.assert_allclose(dx, py, rtol=1e-13, atol=1e-13 * np.abs(dx).max())
            np.testing.assert_allclose(dx, old.derivatives(0.0, x, u), rtol=1e-12, atol=1e-12 * np.abs(dx).max())
        fmu.terminate()
    finally:
        fmu.freeInstance()
        shutil.rmtree(unzipped, ignore_errors=True)


def test_every_signal_integral_is_the_running_integral_of_its_measured_value():
    """Each registered signal's ``integral`` (what the integral form uses) changes since t0 by the running integral
    (trapezoid, typed in here) of its ``measured`` value (what the derivative form uses), on an analytic case: the two
    accessors of one signal read the same filter channel and the same signals (issue 33, blind set 3 mutant 14)."""
    from svgpipe.physics.term_registry import MeasuredCase

    t, sig = _signals()
    case = MeasuredCase(t, sig, REF)
    checked = 0
    for name in signal_names():
        s = library_signal(name)
        if s.integral is None:
            continue
        value = np.asarray(s.measured(case), dtype=float)
        trapz = np.concatenate([[0.0], np.cumsum(0.5 * (value[1:] + value[:-1]) * np.diff(t))])
        integral = np.asarray(s.integral(case), dtype=float)
        change = integral - integral[0]
        scale = max(np.abs(trapz).max(), 1e-12)
        np.testing.assert_allclose(change, trapz, rtol=0, atol=2e-3 * scale, err_msg=name)
        checked += 1
    assert checked >= 8  # the eight Eq. 13 inputs at least
