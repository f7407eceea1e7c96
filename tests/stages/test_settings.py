"""The global sections ``reference`` and ``structure`` against their docstrings, typed in: the defaults (paper
Tables 1-3), the limits at and past their bounds, the mode shorthand, the physics objects they make, and the
accessors a stage calls with its ``ctx.globals`` (a section absent or null: the paper's values; issue 33)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from svgpipe.physics.reference import Reference
from svgpipe.physics.structure import Structure
from svgpipe.stages.settings import (
    ReferenceSettings,
    StructureSettings,
    reference_of,
    reference_settings,
    structure_of,
)

# paper Tables 1-3, typed in (not imported)
PAPER_REFERENCE = {"chord": 3.54, "span": 0.708, "u_inf": 70.0, "rho": 1.225, "moment_point": 0.5,
                   "elastic_axis": 0.5}
PAPER_EIGENVALUES = {"heave": (-0.619, 31.3), "pitch": (-2.95, 134.0)}


def test_the_reference_defaults_are_the_paper_s():
    assert ReferenceSettings().model_dump() == PAPER_REFERENCE


@pytest.mark.parametrize(("name", "top"), [("chord", 1e3), ("span", 1e4), ("u_inf", 1e4), ("rho", 2e4)])
def test_a_reference_value_is_positive_finite_and_bounded(name, top):
    assert getattr(ReferenceSettings(**{name: top}), name) == top
    assert getattr(ReferenceSettings(**{name: 1e-9}), name) == 1e-9
    for bad in (0.0, -1.0, top * (1 + 1e-9), math.inf, math.nan):
        with pytest.raises(ValidationError, match=name):
            ReferenceSettings(**{name: bad})


@pytest.mark.parametrize("name", ["moment_point", "elastic_axis"])
def test_the_chord_fractions_lie_between_minus_one_and_two(name):
    for ok in (-1.0, 0.25, 2.0):
        assert getattr(ReferenceSettings(**{name: ok}), name) == ok
    for bad in (-1.0 - 1e-9, 2.0 + 1e-9):
        with pytest.raises(ValidationError, match=name):
            ReferenceSettings(**{name: bad})


def test_the_reference_object_carries_the_four_values_and_is_made_once():
    s = ReferenceSettings(chord=2.0, span=0.5, u_inf=50.0, rho=1.0, moment_point=0.25)
    assert s.reference == Reference(chord=2.0, span=0.5, u_inf=50.0, rho=1.0)
    assert s.reference is s.reference


def test_the_structure_defaults_are_table_3():
    s = StructureSettings()
    assert (s.mode, s.eigenvalues, s.x_theta, s.r2, s.mass, s.g) == ("free", PAPER_EIGENVALUES, 0.2, 0.333,
                                                                     50.0, 9.81)


@pytest.mark.parametrize("mode", ["free", "prescribed", "clamped"])
def test_a_mode_alone_is_the_section(mode):
    assert StructureSettings.model_validate(mode) == StructureSettings(mode=mode)
    assert structure_of({"structure": mode}).mode == mode


def test_the_reference_values_document_their_si_units():
    fields = ReferenceSettings.model_fields
    assert {n: fields[n].description for n in ("chord", "span", "u_inf", "rho")} == {
        "chord": "m", "span": "m", "u_inf": "m/s", "rho": "kg/m^3"}


def test_either_mode_s_eigenvalues_may_be_given():
    for name in ("heave", "pitch"):
        assert StructureSettings(eigenvalues={name: (-1.0, 50.0)}).eigenvalues == {name: (-1.0, 50.0)}


def test_the_structure_refuses_an_unknown_mode_eigenvalue_name_and_non_positive_r2_or_mass():
    for bad in ({"mode": "rigid"}, {"eigenvalues": {"torsion": (-1.0, 10.0)}}, {"r2": 0.0}, {"mass": 0.0},
                {"r2": -0.3}, {"mass": -50.0}):
        with pytest.raises(ValidationError):
            StructureSettings(**bad)
    with pytest.raises(ValidationError):
        StructureSettings.model_validate("rigid")


def _coupled_eigenvalues(struct: Structure) -> np.ndarray:
    """Eq. 3's eigenvalues written out: det(M s^2 + C s + K) = 0 with M, C, K of Eq. 2 (x_theta, r2, and the
    decoupled omegas and zetas)."""
    x, r2 = struct.x_theta, struct.r2
    wh, wt, zh, zt = struct.omega_h, struct.omega_theta, struct.zeta_h, struct.zeta_theta
    a = np.polymul([1.0, 2 * zh * wh, wh**2], [r2, 2 * zt * wt * r2, wt**2 * r2])
    det = np.polysub(a, [x * x, 0.0, 0.0, 0.0, 0.0])
    return np.roots(det)


def test_the_structure_reproduces_the_eigenvalues_given_and_keeps_table_3_for_the_mode_not_given():
    s = StructureSettings(eigenvalues={"heave": (-1.0, 25.0)}, x_theta=0.1, r2=0.25, mass=40.0, g=9.0)
    st = s.structure
    assert (st.x_theta, st.r2, st.mass, st.g) == (0.1, 0.25, 40.0, 9.0)
    ev = _coupled_eigenvalues(st)
    for want in (complex(-1.0, 25.0), complex(-2.95, 134.0)):
        assert np.min(np.abs(ev - want)) < 1e-8 * abs(want)
    assert s.structure is st


def test_the_default_structure_is_the_paper_s_section():
    st = StructureSettings().structure
    # Structure's docstring: omega_h = 31.43, omega_theta = 125.2 rad/s, zeta_h = 0.0200, zeta_theta = 0.0201
    assert (round(st.omega_h, 2), round(st.omega_theta, 1), round(st.zeta_h, 4), round(st.zeta_theta, 4)) == (
        31.43, 125.2, 0.0200, 0.0201)


@pytest.mark.parametrize("globals_", [{}, {"reference": None}, {"structure": None, "reference": {}}])
def test_an_absent_or_null_section_is_the_paper_s(globals_):
    assert reference_settings(globals_) == ReferenceSettings()
    assert reference_of(globals_) == Reference(chord=3.54, span=0.708, u_inf=70.0, rho=1.225)
    assert structure_of(globals_) == StructureSettings()


def test_the_accessors_validate_a_plain_dict_and_read_their_own_section():
    g = {"reference": {"chord": 1.5, "elastic_axis": 0.4}, "structure": {"mode": "clamped", "mass": 20.0}}
    assert reference_settings(g) == ReferenceSettings(chord=1.5, elastic_axis=0.4)
    assert reference_of(g) == Reference(chord=1.5)
    assert structure_of(g) == StructureSettings(mode="clamped", mass=20.0)
    with pytest.raises(ValidationError, match="chord"):
        reference_of({"reference": {"chord": -1.0}})
    typed = ReferenceSettings(u_inf=30.0)
    assert reference_settings({"reference": typed}) == typed
