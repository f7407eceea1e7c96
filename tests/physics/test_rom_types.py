"""The ROM's value types (svgpipe.physics.rom_types): validation with messages, canonical names, read-only
coefficients, the equations text; the output and motion names (docs/PHYSICS.md section 1 conventions)."""

from __future__ import annotations

import numpy as np
import pytest

from svgpipe.physics.rom_types import MOTION_KEYS, OUTPUTS, CaseForcing, GustModel, RomResult


def test_output_and_motion_names() -> None:
    assert OUTPUTS == ("dCL", "dCM", "h", "theta", "h_dot", "theta_dot", "h_ddot", "theta_ddot")
    assert MOTION_KEYS == ("h", "theta", "h_dot", "theta_dot", "h_ddot", "theta_ddot")


def test_gust_model_canonical_terms_and_read_only_coefficients() -> None:
    coef = np.array([[-0.0992, 6.21, 0.0], [0.0, 1.64, 2.0]])
    m = GustModel((" h_ddot_b ", "zK_dot_ug_uinf", "theta_dot*dCL"), coef)
    assert m.terms == ("h_ddot_b", "zK_dot_ug_uinf", "dCL*theta_dot")
    assert m.coefficients.dtype == np.float64 and not m.coefficients.flags.writeable
    coef[0, 0] = 99.0  # the model holds its own copy
    assert m.coefficients[0, 0] == -0.0992
    assert m.equations() == ["d(dCL)/dt = -0.0992 h_ddot_b +6.21 zK_dot_ug_uinf",
                             "d(dCM)/dt = +1.64 zK_dot_ug_uinf +2 dCL*theta_dot"]
    assert m.equations(precision=2) == ["d(dCL)/dt = -0.099 h_ddot_b +6.2 zK_dot_ug_uinf",
                                        "d(dCM)/dt = +1.6 zK_dot_ug_uinf +2 dCL*theta_dot"]
    assert GustModel(("dCL",), np.zeros((2, 1))).equations() == ["d(dCL)/dt = 0", "d(dCM)/dt = 0"]
    assert GustModel(("dCL",), [[3.14159], [0.0]]).equations()[0] == "d(dCL)/dt = +3.142 dCL"  # 4 digits default


@pytest.mark.parametrize(("terms", "coef", "message"), [
    (("dCL", "dCL^1"), np.zeros((2, 2)), r"^duplicate terms in \['dCL', 'dCL\^1'\]$"),
    (("dCL",), np.zeros((3, 1)), r"^coefficients must have shape \(2, 1\), got \(3, 1\)$"),
    (("dCL",), np.array([[np.inf], [0.0]]), r"^coefficients must be finite$"),
])
def test_gust_model_validation(terms, coef, message) -> None:
    with pytest.raises(ValueError, match=message):
        GustModel(terms, coef)


def test_case_forcing_validation_and_conversion() -> None:
    t = [0.0, 0.1, 0.2]
    f = CaseForcing(t, [0, 1, 2], [1, 1, 1], extra_loads=[[0, 0], [1, 2], [3, 4]],
                    motion={k: [0, 0, 0] for k in MOTION_KEYS})
    for arr in (f.t, f.u_g, f.u_g_dot, f.extra_loads, *f.motion.values()):
        assert isinstance(arr, np.ndarray) and arr.dtype == np.float64
    assert f.u_g.tolist() == [0.0, 1.0, 2.0] and f.extra_loads.shape == (3, 2)
    with pytest.raises(ValueError, match=r"^CaseForcing\.t must be 1-D with at least 2 samples$"):
        CaseForcing([0.0], [0.0], [0.0])
    with pytest.raises(ValueError, match=r"^CaseForcing\.t must be 1-D with at least 2 samples$"):
        CaseForcing([[0.0, 1.0]], [0.0, 0.0], [0.0, 0.0])
    with pytest.raises(ValueError, match=r"^CaseForcing\.u_g must have shape \(3,\), got \(2,\)$"):
        CaseForcing(t, [0, 1], [1, 1, 1])
    with pytest.raises(ValueError, match=r"^CaseForcing\.u_g_dot must have shape \(3,\), got \(4,\)$"):
        CaseForcing(t, [0, 1, 2], [1, 1, 1, 1])
    with pytest.raises(ValueError, match=r"^CaseForcing\.extra_loads must have shape \(3, 2\), got \(3,\)$"):
        CaseForcing(t, [0, 1, 2], [1, 1, 1], extra_loads=[0, 0, 0])
    with pytest.raises(ValueError, match=r"^CaseForcing\.motion\['theta'\] must have shape \(3,\), got \(2,\)$"):
        CaseForcing(t, [0, 1, 2], [1, 1, 1], motion={"h": [0, 0, 0], "theta": [0, 0]})


def test_rom_result_defaults() -> None:
    r = RomResult(t=np.zeros(2), dCL=None, dCM=None, h=None, theta=None, h_dot=None, theta_dot=None, h_ddot=None,
                  theta_ddot=None, diverged=np.zeros((1, 1), dtype=bool))
    assert r.n_samples.dtype == np.int64 and r.n_samples.shape == (0,)


def test_value_types_are_frozen_with_identity_equality() -> None:
    """Frozen (no field can be rebound) and eq=False: they hold arrays, so they compare and hash by identity
    (a field-wise __eq__ would compare arrays and a field-wise hash would fail on them)."""
    import dataclasses

    m = GustModel(("dCL",), np.zeros((2, 1)))
    f = CaseForcing([0.0, 1.0], [0.0, 0.0], [0.0, 0.0])
    r = RomResult(t=np.zeros(2), dCL=None, dCM=None, h=None, theta=None, h_dot=None, theta_dot=None, h_ddot=None,
                  theta_ddot=None, diverged=np.zeros((1, 1), dtype=bool))
    for obj, field in ((m, "terms"), (f, "t"), (r, "t")):
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(obj, field, None)
        assert obj == obj and hash(obj) == hash(obj)
    assert m != GustModel(("dCL",), np.zeros((2, 1)))
    assert f != CaseForcing([0.0, 1.0], [0.0, 0.0], [0.0, 0.0])
    assert len({m, GustModel(("dCL",), np.zeros((2, 1)))}) == 2
