import dataclasses

import numpy as np
import pytest

from svgpipe.physics.reference import Reference
from svgpipe.physics.structure import PAPER_STRUCTURE, Structure, structural_accelerations, system_matrix

# the paper's Table 3 eigenvalues of Eq. 3, 1/s (docs/PHYSICS.md section 2)
TABLE3 = np.array([-0.619 - 31.3j, -0.619 + 31.3j, -2.95 - 134j, -2.95 + 134j])


def test_table3_eigenvalues_reproduced():
    np.testing.assert_allclose(PAPER_STRUCTURE.eigenvalues(), TABLE3, rtol=0, atol=1e-6)
    ev = np.linalg.eigvals(system_matrix(PAPER_STRUCTURE))
    np.testing.assert_allclose(np.sort_complex(ev), np.sort_complex(TABLE3), atol=1e-6)
    # coupled damped frequencies f* of Table 3 from the solved structure. Both f* (4.98, 21.4 Hz) and the
    # eigenvalues' imaginary parts (31.3, 134 rad/s) are printed to 3 digits: |f - f*| <= half a unit of f*'s last
    # digit + half a unit of Im(lambda)'s last digit / (2 pi). (134 / 2 pi = 21.33 Hz: docs/PHYSICS.md.)
    f = np.abs(PAPER_STRUCTURE.eigenvalues().imag[[1, 3]]) / (2 * np.pi)
    assert abs(f[0] - 4.98) <= 5e-3 + 0.05 / (2 * np.pi)
    assert abs(f[1] - 21.4) <= 0.05 + 0.5 / (2 * np.pi)


def test_solved_decoupled_parameters_physics_md():
    """docs/PHYSICS.md: omega_h = 31.43, omega_theta = 125.2 rad/s, zeta_h = 0.0200, zeta_theta = 0.0201; and the
    Table 3 values x_theta = 0.200, r^2 = 0.333, m = 50.0 kg, g = 9.81 m/s^2."""
    s = PAPER_STRUCTURE
    assert (s.x_theta, s.r2, s.mass, s.g) == (0.2, 0.333, 50.0, 9.81)
    assert s.omega_h == pytest.approx(31.43, abs=5e-3)
    assert s.omega_theta == pytest.approx(125.2, abs=0.05)
    assert s.zeta_h == pytest.approx(0.0200, abs=5e-5)
    assert s.zeta_theta == pytest.approx(0.0201, abs=5e-5)


def test_listed_zetas_give_other_eigenvalues():
    """Table 3's zeta_h = 0.0185, zeta_theta = 0.0220 are inconsistent with its eigenvalues (docs/PHYSICS.md)."""
    s = dataclasses.replace(PAPER_STRUCTURE, zeta_h=0.0185, zeta_theta=0.0220)
    ev = s.eigenvalues()
    np.testing.assert_allclose(ev[1], -0.573 + 31.30j, atol=5e-3)
    np.testing.assert_allclose(ev[3], -3.22 + 134.0j, atol=5e-2)


def test_from_eigenvalues_round_trip_random():
    rng = np.random.default_rng(0)
    for _ in range(10):
        s = Structure(x_theta=rng.uniform(-0.25, 0.25), r2=rng.uniform(0.25, 0.5), mass=10.0, g=9.81,
                      omega_h=rng.uniform(5, 40), omega_theta=rng.uniform(60, 200),
                      zeta_h=rng.uniform(0.001, 0.05), zeta_theta=rng.uniform(0.001, 0.05))
        ev = s.eigenvalues()
        back = Structure.from_eigenvalues(ev[1], ev[3], x_theta=s.x_theta, r2=s.r2, mass=s.mass, g=s.g)
        np.testing.assert_allclose(back.eigenvalues(), ev, rtol=1e-9)
        np.testing.assert_allclose(
            [back.omega_h, back.omega_theta, back.zeta_h, back.zeta_theta],
            [s.omega_h, s.omega_theta, s.zeta_h, s.zeta_theta], rtol=1e-8)


def test_accelerations_solve_eq1_directly():
    ref = Reference()
    s = PAPER_STRUCTURE
    rng = np.random.default_rng(3)
    for _ in range(5):
        hb, th, hbd, thd, cl, cm = rng.normal(scale=[0.05, 0.2, 0.3, 2.0, 0.5, 0.1])
        M = np.array([[1, s.x_theta * np.cos(th)], [s.x_theta * np.cos(th), s.r2]])
        rhs = np.array([
            ref.q * ref.S * cl / (s.mass * ref.b) + np.sin(th) * s.x_theta * thd**2
            - 2 * s.zeta_h * s.omega_h * hbd - s.omega_h**2 * hb,
            ref.q * ref.S * ref.chord * cm / (s.mass * ref.b**2) + s.g / ref.b * s.x_theta * (1 - np.cos(th))
            - 2 * s.zeta_theta * s.omega_theta * s.r2 * thd - s.omega_theta**2 * s.r2 * th,
        ])
        expected = np.linalg.solve(M, rhs)
        got = structural_accelerations(s, ref, hb, th, hbd, thd, cl, cm)
        np.testing.assert_allclose(got, expected, rtol=1e-12)
        # linearized form = system matrix rows + load input
        lin = structural_accelerations(s, ref, hb, th, hbd, thd, cl, cm, nonlinear=False)
        A = system_matrix(s)
        Minv = np.linalg.inv(s.mass_matrix)
        load = Minv @ [ref.q * ref.S * cl / (s.mass * ref.b), ref.q * ref.S * ref.chord * cm / (s.mass * ref.b**2)]
        np.testing.assert_allclose(lin, A[2:] @ [hb, th, hbd, thd] + load, rtol=1e-12)


def test_invalid_structure():
    with pytest.raises(ValueError, match="r2"):
        dataclasses.replace(PAPER_STRUCTURE, r2=0.01)


@pytest.mark.parametrize("name", ["x_theta", "r2", "mass", "g", "omega_h", "omega_theta", "zeta_h", "zeta_theta"])
def test_every_parameter_must_be_finite(name):
    with pytest.raises(ValueError, match=rf"^Structure\.{name} must be finite, got nan$"):
        dataclasses.replace(PAPER_STRUCTURE, **{name: float("nan")})


@pytest.mark.parametrize("name", ["mass", "omega_h", "omega_theta"])
def test_mass_and_frequencies_must_be_positive(name):
    with pytest.raises(ValueError, match=r"^Structure: mass, omega_h and omega_theta must be > 0$"):
        dataclasses.replace(PAPER_STRUCTURE, **{name: 0.0})
    assert getattr(dataclasses.replace(PAPER_STRUCTURE, **{name: 0.5}), name) == 0.5  # small but positive is fine


def test_mass_matrix_must_be_positive_definite():
    """det M = r2 - x_theta^2 > 0; r2 = x_theta^2 exactly is singular and rejected, just above is accepted."""
    with pytest.raises(ValueError, match=r"^Structure: r2 must exceed x_theta\^2 \(positive-definite mass matrix\)$"):
        dataclasses.replace(PAPER_STRUCTURE, x_theta=0.5, r2=0.25)
    assert dataclasses.replace(PAPER_STRUCTURE, x_theta=0.5, r2=0.2501).r2 == 0.2501


def test_matrices_of_eq2_written_out():
    """M, C, K of Eq. 2 (paper) for the paper's section: [[1, x], [x, r2]], diag(2 zeta_h w_h, 2 zeta_t w_t r2),
    diag(w_h^2, w_t^2 r2)."""
    s = PAPER_STRUCTURE
    np.testing.assert_array_equal(s.mass_matrix, [[1.0, 0.2], [0.2, 0.333]])
    np.testing.assert_allclose(s.damping_matrix, np.diag([2 * s.zeta_h * s.omega_h,
                                                          2 * s.zeta_theta * s.omega_theta * 0.333]), rtol=1e-15)
    np.testing.assert_allclose(s.stiffness_matrix, np.diag([s.omega_h**2, s.omega_theta**2 * 0.333]), rtol=1e-15)
    A = system_matrix(s)
    np.testing.assert_array_equal(A[:2], [[0, 0, 1, 0], [0, 0, 0, 1]])


def test_paper_structure_is_solved_once_and_unknown_names_raise():
    import svgpipe.physics.structure as structure

    assert structure.PAPER_STRUCTURE is structure.paper_structure()
    with pytest.raises(AttributeError, match=r"has no attribute 'NOPE'"):
        structure.NOPE  # noqa: B018


def test_structure_is_immutable():
    with pytest.raises(dataclasses.FrozenInstanceError):
        PAPER_STRUCTURE.omega_h = 1.0  # type: ignore[misc]


def test_unknown_module_attribute_message():
    import svgpipe.physics.structure as structure

    with pytest.raises(AttributeError, match=r"^module 'svgpipe\.physics\.structure' has no attribute 'NOPE'$"):
        structure.NOPE  # noqa: B018


@pytest.mark.parametrize(("omega_h", "zeta_h", "zeta_theta"), [(0.5, 0.02, 0.02), (30.0, 0.02, -0.01),
                                                               (30.0, -0.01, 0.02)])
def test_from_eigenvalues_slow_or_negatively_damped_structures(omega_h, zeta_h, zeta_theta):
    """Eigenvalues of a very slow heave (omega_h^2 < 1 rad^2/s^2) or of a negatively damped mode (a fluttering
    section) are reproduced as well: nothing in Eq. 3 requires omega^2 > 1 or zeta > 0."""
    s = Structure(x_theta=0.2, r2=0.333, mass=50.0, g=9.81, omega_h=omega_h, omega_theta=125.0, zeta_h=zeta_h,
                  zeta_theta=zeta_theta)
    ev = s.eigenvalues()
    back = Structure.from_eigenvalues(ev[1], ev[3], x_theta=0.2, r2=0.333, mass=50.0, g=9.81)
    np.testing.assert_allclose([back.omega_h, back.omega_theta, back.zeta_h, back.zeta_theta],
                               [omega_h, 125.0, zeta_h, zeta_theta], rtol=1e-8)
