import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from svgpipe.physics.terms import BASE_INPUTS, SIGNALS, STATES, Term, evaluate_terms, parse_term, term_name


def test_examples():
    assert parse_term("1") == Term(())
    assert parse_term("theta_dot") == Term((("theta_dot", 1),))
    assert parse_term("theta_dot*dCL") == Term((("dCL", 1), ("theta_dot", 1)))
    assert term_name(" theta_dot * dCL ") == "dCL*theta_dot"
    assert parse_term("h_ddot_b^2") == Term((("h_ddot_b", 2),))
    assert term_name("h_ddot_b*h_ddot_b") == "h_ddot_b^2"
    assert term_name("dCM^1") == "dCM"
    assert len(BASE_INPUTS) >= 8 and STATES == ("dCL", "dCM")


@pytest.mark.parametrize("bad,msg", [("", "empty"), ("foo", "unknown signal"), ("dCL**2", "cannot parse"),
                                     ("dCL^0", "positive"), ("dCL*", "cannot parse"),
                                     ("__import__('os')", "cannot parse"), ("2*dCL", "cannot parse")])
def test_errors(bad, msg):
    with pytest.raises(ValueError, match=msg):
        parse_term(bad)


@given(st.lists(st.tuples(st.sampled_from(SIGNALS), st.integers(1, 3)), max_size=4))
def test_round_trip(factors):
    name = "*".join(f"{n}^{p}" for n, p in factors) or "1"
    term = parse_term(name)
    assert parse_term(term_name(term)) == term
    assert term.degree == sum(p for _, p in factors)


def test_evaluate_terms():
    rng = np.random.default_rng(0)
    sig = {n: rng.normal(size=(3, 5)) for n in SIGNALS}
    out = evaluate_terms(["1", "dCL*theta_dot", "h_ddot_b^2", "zK_dot_ug_uinf"], sig)
    assert out.shape == (3, 5, 4)
    np.testing.assert_array_equal(out[..., 0], 1.0)
    np.testing.assert_allclose(out[..., 1], sig["dCL"] * sig["theta_dot"])
    np.testing.assert_allclose(out[..., 2], sig["h_ddot_b"] ** 2)
    np.testing.assert_allclose(out[..., 3], sig["zK_dot_ug_uinf"])
    with pytest.raises(ValueError, match="missing"):
        evaluate_terms(["dCL"], {"dCM": np.zeros(3)})


def test_signal_names_are_the_eq13_inputs_in_order():
    """docs/PHYSICS.md section 6: the states of Eq. 12 and the inputs of Eq. 13, in the paper's order (first: an
    input added to the term registry comes after them)."""
    assert STATES == ("dCL", "dCM")
    assert BASE_INPUTS[:8] == ("theta_dot", "h_ddot_b", "theta_ddot", "zW_dot_theta", "zW_dot_hdot_b",
                           "zW_dot_theta_dot", "ug_dot_uinf", "zK_dot_ug_uinf")
    assert SIGNALS == STATES + BASE_INPUTS


@pytest.mark.parametrize(("name", "linear", "degree"), [("dCL", True, 1), ("zK_dot_ug_uinf", True, 1),
                                                        ("dCL^2", False, 2), ("dCL*theta_dot", False, 2),
                                                        ("h_ddot_b^3*dCM", False, 4), ("1", False, 0)])
def test_is_linear_and_degree(name, linear, degree):
    term = parse_term(name)
    assert term.is_linear is linear
    assert term.degree == degree


def test_term_is_immutable():
    import dataclasses

    term = parse_term("dCL")
    with pytest.raises(dataclasses.FrozenInstanceError):
        term.factors = ()  # type: ignore[misc]
    assert {term: 1}[parse_term("dCL^1")] == 1  # hashable, equal terms are one key


@pytest.mark.parametrize(("bad", "message"), [
    (3, r"^term name must be a string, got int$"),
    ("  ", r"^empty term name$"),
    ("dCL**2", r"^cannot parse factor '' in term 'dCL\*\*2' \(expected NAME or NAME\^POWER joined by '\*'\)$"),
    ("foo", r"^unknown signal 'foo' in term 'foo'; known: dCL, dCM, theta_dot, h_ddot_b, theta_ddot, "
            r"zW_dot_theta, zW_dot_hdot_b, zW_dot_theta_dot, ug_dot_uinf, zK_dot_ug_uinf"
            + "".join(f", {n}" for n in SIGNALS[10:]) + "$"),
    ("dCL^0", r"^power must be a positive integer in term 'dCL\^0'$"),
])
def test_error_messages_in_full(bad, message):
    with pytest.raises(ValueError, match=message):
        parse_term(bad)


def test_missing_signals_are_named_in_full():
    with pytest.raises(ValueError, match=r"^signals missing for the terms: dCL, theta_dot$"):
        evaluate_terms(["theta_dot*dCL", "dCM"], {"dCM": np.zeros(3)})
