import numpy as np
import pytest

from svgpipe.physics.reference import Reference, physical_time, reduced_time


def test_paper_reference_values():
    ref = Reference()
    assert ref.b == pytest.approx(1.77)
    assert ref.q == pytest.approx(3001.25)  # docs/PHYSICS.md
    assert ref.S == pytest.approx(2.50632)
    assert ref.time_scale == pytest.approx(70.0 / 1.77)


def test_time_scaling_round_trip_and_definition():
    ref = Reference(chord=2.0, u_inf=10.0)  # b = 1 -> s = 10 t
    t = np.linspace(0.0, 3.0, 7)
    np.testing.assert_allclose(reduced_time(t, ref), 10.0 * t)
    np.testing.assert_allclose(physical_time(reduced_time(t, Reference()), Reference()), t, rtol=1e-15)


def test_rejects_nonpositive():
    with pytest.raises(ValueError, match="chord"):
        Reference(chord=0.0)
    with pytest.raises(ValueError, match="u_inf"):
        Reference(u_inf=float("nan"))


def test_reference_is_immutable_and_hashable():
    """A frozen dataclass: shared by every model and cached computation, it must not be changed in place."""
    import dataclasses

    ref = Reference()
    with pytest.raises(dataclasses.FrozenInstanceError):
        ref.chord = 1.0  # type: ignore[misc]
    assert hash(ref) == hash(Reference()) and ref == Reference(3.54, 0.708, 70.0, 1.225)


@pytest.mark.parametrize("name", ["chord", "span", "u_inf", "rho"])
def test_error_message_names_the_field(name):
    with pytest.raises(ValueError, match=rf"^Reference\.{name} must be a positive finite number, got -1\.0$"):
        Reference(**{name: -1.0})
