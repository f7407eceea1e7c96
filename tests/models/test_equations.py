"""Equations in the paper's notation: the paper's own Eq. 14 / 16 / 18 are the ground truth."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from matplotlib.mathtext import MathTextParser

from svgpipe.models.equations import (
    format_number,
    gust_model_equations,
    lpv_equations,
    round_significant,
    term_latex,
    term_text,
)
from svgpipe.physics.lpv import MATRIX_KEYS
from svgpipe.physics.terms import STATES
from svgpipe.synth.paper_models import paper_eq14_model, paper_eq16_model
from svgpipe.synth.svg_truth import paper_like_svg_truth

NUMBER = re.compile(r"[-+]?\s*\d+\.?\d*(?:e[-+]?\d+)?")


def _eqs(model_file, digits: int = 3):
    m = model_file.model
    return gust_model_equations(STATES, m.terms, m.coefficients, name="test", digits=digits)


def test_eq14_text_reads_like_the_paper() -> None:
    lines = [ln for ln in _eqs(paper_eq14_model()).text.splitlines() if not ln.startswith("#")]
    assert lines == ["dC_L' = -0.0992 h''/b + 6.21 z_K'(u_g/u_inf)",
                     "dC_M' = -0.0485 z_W'(h'/b) + 1.64 z_K'(u_g/u_inf)"]


def test_eq14_latex_rows_are_the_papers_eq14() -> None:
    # the right-hand sides exactly as printed in the paper's Eq. 14
    paper = [r"-0.0992 \frac{\ddot{h}}{b} + 6.21 \dot{z}_K\left(\frac{u_g}{u_\infty}\right)",
             r"-0.0485 \dot{z}_W\left(\frac{\dot{h}}{b}\right) + 1.64 \dot{z}_K\left(\frac{u_g}{u_\infty}\right)"]
    eq = _eqs(paper_eq14_model())
    for row, expected, lhs in zip(eq.mathtext_rows, paper, (r"\Delta \dot{C}_L", r"\Delta \dot{C}_M"), strict=True):
        assert row == f"${lhs} = {expected}$"
        assert expected in eq.latex
    assert r"\begin{bmatrix}" in eq.latex and r"\end{equation}" in eq.latex


def test_eq16_coefficients_round_trip_at_three_digits() -> None:
    """Every printed number of Eq. 16 parses back to the coefficient within its rounding (3 significant)."""
    mf = paper_eq16_model()
    text_rows = [ln.split("=", 1)[1] for ln in _eqs(mf).text.splitlines() if not ln.startswith("#")]
    for row, coefs in zip(text_rows, mf.model.coefficients, strict=True):
        body = re.sub(r"[zW_KuginfhbtaeodC']+\([^)]*\)|h''/b|theta''|theta'|u_g'/u_inf", " X ", row)
        printed = [float(n.replace(" ", "")) for n in NUMBER.findall(body)]
        expected = [c for c in coefs if c != 0]
        assert len(printed) == len(expected)
        for p, c in zip(printed, expected, strict=True):
            assert abs(p - c) <= 0.5 * 10 ** (math.floor(math.log10(abs(c))) - 2) + 1e-15


@pytest.mark.parametrize(("value", "text"), [(-0.09921, "-0.0992"), (57.83, "57.8"), (0.006641, "0.00664"),
                                              (1234.0, "1230"), (3.827, "3.83"), (2.3e-6, "2.30e-6"), (0.0, "0")])
def test_format_number(value: float, text: str) -> None:
    assert format_number(value) == text
    if value:
        assert float(text) == pytest.approx(round_significant(value, 3), rel=1e-12)


def test_scientific_latex() -> None:
    assert format_number(2.3e-6, latex=True) == r"2.30 \times 10^{-6}"


def test_products_and_powers() -> None:
    assert term_text("dCL*theta_dot") == "dC_L*theta'"
    assert term_text("h_ddot_b^2") == "(h''/b)^2"
    assert term_text("1") == "1"
    assert term_latex("h_ddot_b^2") == r"\left(\frac{\ddot{h}}{b}\right)^{2}"
    eq = gust_model_equations(STATES, ["1", "dCM*zK_dot_ug_uinf"], [[0.5, 0.0], [0.0, -2.0]])
    assert "dC_L' = 0.500" in eq.text and "dC_M' = -2.00 dC_M*z_K'(u_g/u_inf)" in eq.text


def test_mathtext_rows_render() -> None:
    """The rows the report renders are valid matplotlib mathtext (no TeX needed; an invalid row raises
    ValueError) and render to real ink: a row of Eq. 16 (8 terms) is more than twice as wide as a row of
    Eq. 14 (2 terms), and the fractions (h''/b, u_g/u_inf) make a row taller than a plain symbol."""
    parser = MathTextParser("agg")
    plain = parser.parse("$x$", dpi=72)
    widths = {}
    for name, mf in (("eq14", paper_eq14_model()), ("eq16", paper_eq16_model())):
        widths[name] = []
        for row in _eqs(mf).mathtext_rows:
            r = parser.parse(row, dpi=72)
            assert np.asarray(r.image).max() > 0, row  # something was drawn
            assert r.height + r.depth > 1.5 * (plain.height + plain.depth), row
            widths[name].append(r.width)
    assert min(widths["eq16"]) > 2 * max(widths["eq14"])
    for row in lpv_equations(paper_like_svg_truth()).mathtext_rows:
        r = parser.parse(row, dpi=72)
        assert r.width > plain.width and np.asarray(r.image).max() > 0, row


def test_lpv_text_matrices_parse_back() -> None:
    model = paper_like_svg_truth()
    eq = lpv_equations(model, digits=6)
    assert "x' = (A_LTI + p A_LPV) x + (B_LTI + p B_LPV) u" in eq.text
    blocks = re.split(r"^([ABCD]_L(?:TI|PV)) =$", eq.text, flags=re.M)[1:]
    parsed = {blocks[i]: blocks[i + 1] for i in range(0, len(blocks), 2)}
    names = dict(zip(MATRIX_KEYS, ("A_LTI", "A_LPV", "B_LTI", "B_LPV", "C_LTI", "C_LPV", "D_LTI", "D_LPV"),
                     strict=True))
    for key, label in names.items():
        rows = [[float(v) for v in ln.strip().strip("[]").split(",")] for ln in parsed[label].strip().splitlines()]
        np.testing.assert_allclose(rows, getattr(model, key), rtol=1e-5, atol=1e-12)
    assert eq.latex.count(r"\begin{bmatrix}") == 8


def test_shape_mismatch_is_an_error() -> None:
    with pytest.raises(ValueError, match="shape"):
        gust_model_equations(STATES, ["theta_dot"], [[1.0, 2.0], [0.0, 0.0]])


def test_lpv_equations_name_several_scheduling_signals() -> None:
    """A model scheduled by z_K(theta_SVG) (rad) and the heave h (m): the structure line names them, each
    matrix (A0..D2) is printed and parses back, the units are per signal (A2 in 1/(s m), B1 in 1/(s rad^2)),
    zero blocks are marked, the LaTeX has one bmatrix per matrix and the mathtext rows render."""
    from svgpipe.synth.svg_truth import heave_coupled_svg_truth

    m = heave_coupled_svg_truth().model
    eq = lpv_equations(m, digits=6, signals=(("z_K(theta_svg)", "rad"), ("h", "m")), input=("z_K(theta_svg)", "rad"))
    assert "x' = (A0 + z_K(theta_SVG) A1 + h A2) x + (B0 + z_K(theta_SVG) B1 + h B2) u" in eq.text
    assert "y  = (C0 + z_K(theta_SVG) C1 + h C2) x + (D0 + z_K(theta_SVG) D1 + h D2) u" in eq.text
    assert "A2 [1/(s m)]" in eq.text and "B1 [1/(s rad^2)]" in eq.text and "D0 [1/rad]" in eq.text
    assert "B2 =  (zero)" in eq.text and "A2 =\n" in eq.text
    blocks = re.split(r"^([ABCD]\d) =.*$", eq.text, flags=re.M)[1:]
    parsed = {blocks[i]: blocks[i + 1] for i in range(0, len(blocks), 2)}
    mats = {f"{b}0": getattr(m, b + "0") for b in "ABCD"} | {f"{b}{i + 1}": getattr(m, b + "p")[i]
                                                             for b in "ABCD" for i in range(2)}
    assert sorted(parsed) == sorted(mats)
    for key, value in mats.items():
        rows = [[float(v) for v in ln.strip().strip("[]").split(",")] for ln in parsed[key].strip().splitlines()]
        np.testing.assert_allclose(rows, value, rtol=1e-5, atol=1e-12)
    assert eq.latex.count(r"\begin{bmatrix}") == 12 and r"h\,\mathbf{A}_2" in eq.latex
    parser = MathTextParser("agg")
    for row in eq.mathtext_rows:
        parser.parse(row, dpi=72)


def test_lpv_equations_of_the_papers_form_keep_the_paper_notation() -> None:
    """Naming the paper's own p = u = z_K(theta_svg) gives exactly the unnamed (paper) equations; a model with
    several signals and no names is refused."""
    from svgpipe.synth.svg_truth import heave_coupled_svg_truth

    truth = paper_like_svg_truth()
    named = lpv_equations(truth, signals=(("z_K(theta_svg)", "rad"),), input=("z_K(theta_svg)", "rad"))
    assert named == lpv_equations(truth) and "A_LTI" in named.text
    with pytest.raises(ValueError, match="name each"):
        lpv_equations(heave_coupled_svg_truth().model)
