"""Human-readable equations of the identified models, in the paper's notation (text and LaTeX).

Two kinds of model are written out:

- a SINDYc gust model (paper Eq. 14 / 16): one row per state, ``dC_L' = sum_j Xi[0, j] theta_j``, the terms
  named as in :mod:`svgpipe.physics.terms`, each signal's symbols from the term registry
  (:mod:`svgpipe.physics.term_registry`; ``h_ddot_b`` is ``h''/b``, ``zK_dot_ug_uinf`` is
  ``d/dt z_K(u_g/u_inf)``, ...). Primes are time derivatives in physical time (1/s). h positive UP,
  theta positive nose-up, C_M about the elastic axis, positive nose-up (the model file's convention).
- an LPV model of the SVG-induced residual loads (paper Eq. 18): ``x' = (A_LTI + p A_LPV) x + ...``, the
  matrices written out; ``u = p = theta_SVG * h_Kuessner`` in rad, t in s. A model with other or several
  scheduling signals names them: ``x' = (A0 + z_K(theta_SVG) A1 + h A2) x + ...``, each signal with its unit
  and the unit of every matrix (``lpv_equations(..., signals=, input=)``, ``lpv_file_equations``).

Coefficients are rounded to ``digits`` significant digits, as the paper prints them (-0.0992, 6.21, 57.8).
The LaTeX strings use only what matplotlib's mathtext also understands (``\\frac``, ``\\dot``, ``\\left(``),
row by row, so the report can render them without a TeX installation; the full ``.tex`` snippets use
amsmath's ``bmatrix``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from svgpipe.models.lpv_file import lpv_model_from_dict
from svgpipe.physics.lpv import AnyLpvModel, LpvModel
from svgpipe.physics.svg_coupling import PAPER_SIGNAL, SCHEDULING_SIGNALS
from svgpipe.physics.term_registry import library_signal, library_signals, state_signals
from svgpipe.physics.terms import Term, parse_term


def signal_symbols() -> dict[str, tuple[str, str]]:
    """Signal name -> (plain text, LaTeX) of every registered library signal (the term registry's ``text``,
    ``latex``). Plain text uses primes for d/dt (physical time)."""
    return {s.name: (s.text, s.latex) for s in library_signals()}


def state_derivatives() -> dict[str, tuple[str, str]]:
    """State name -> (plain text, LaTeX) of its time derivative (the left-hand side of Eq. 14)."""
    return {s.name: (s.rate_text, s.rate_latex) for s in state_signals()}


SIGNAL_SYMBOLS: dict[str, tuple[str, str]] = signal_symbols()
""":func:`signal_symbols` of the built-in signals."""

STATE_DERIVATIVES: dict[str, tuple[str, str]] = state_derivatives()
""":func:`state_derivatives` of the built-in states."""


@dataclass(frozen=True)
class EquationSet:
    """The equations of one model.

    text: plain-text lines (UTF-8-free ASCII); latex: a LaTeX snippet (amsmath ``equation`` + ``bmatrix``);
    mathtext_rows: one ``$...$`` string per equation row, renderable by matplotlib's mathtext.
    """

    name: str
    text: str
    latex: str
    mathtext_rows: tuple[str, ...]


def round_significant(value: float, digits: int = 3) -> float:
    """``value`` rounded to ``digits`` significant digits (0 stays 0)."""
    if value == 0 or not math.isfinite(value):
        return float(value)
    exponent = math.floor(math.log10(abs(value)))
    return round(float(value), digits - 1 - exponent)


def format_number(value: float, digits: int = 3, *, latex: bool = False) -> str:
    """``value`` with ``digits`` significant digits, positional for 1e-4 <= |value| < 1e5, else scientific.

    >>> format_number(-0.09921), format_number(57.83), format_number(0.006641), format_number(1234.0)
    ('-0.0992', '57.8', '0.00664', '1230')
    """
    if not math.isfinite(value):
        return str(value)
    if value == 0:
        return "0"
    r = round_significant(value, digits)
    exponent = math.floor(math.log10(abs(r)))
    if -4 <= exponent < 5:
        decimals = max(0, digits - 1 - exponent)
        return f"{r:.{decimals}f}"
    mantissa, exp = f"{r:.{digits - 1}e}".split("e")
    if latex:
        return rf"{mantissa} \times 10^{{{int(exp)}}}"
    return f"{mantissa}e{int(exp)}"


def _needs_parentheses(symbol: str) -> bool:
    """A fraction at the top level (``h''/b``, ``\\frac{..}{..}``) needs parentheses inside a product/power."""
    if symbol.startswith(r"\frac"):
        return True
    depth = 0
    for ch in symbol:
        depth += ch == "("
        depth -= ch == ")"
        if ch == "/" and depth == 0:
            return True
    return False


def term_text(term: Term | str) -> str:
    """Plain-text symbol of a library term, e.g. ``"h''/b"``, ``"theta'*(h''/b)^2"``, ``"1"``."""
    t = parse_term(term) if isinstance(term, str) else term
    if not t.factors:
        return "1"
    parts = []
    for name, power in t.factors:
        sym = library_signal(name).text
        if power > 1:
            sym = f"({sym})^{power}" if _needs_parentheses(sym) or len(t.factors) > 1 else f"{sym}^{power}"
        elif len(t.factors) > 1 and _needs_parentheses(sym):
            sym = f"({sym})"
        parts.append(sym)
    return "*".join(parts)


def term_latex(term: Term | str) -> str:
    r"""LaTeX symbol of a library term, e.g. ``r"\frac{\ddot{h}}{b}"``; products joined by ``\,``."""
    t = parse_term(term) if isinstance(term, str) else term
    if not t.factors:
        return "1"
    parts = []
    for name, power in t.factors:
        sym = library_signal(name).latex
        if power > 1:
            sym = rf"\left({sym}\right)^{{{power}}}" if _needs_parentheses(sym) else f"{sym}^{{{power}}}"
        parts.append(sym)
    return r" \, ".join(parts)


def _row(coefs: Sequence[float], symbols: Sequence[str], digits: int, latex: bool,
         half_widths: Sequence[float] | None = None) -> str:
    """``c1 s1 + c2 s2 - ...`` over the non-zero coefficients (zero row: ``"0"``); with ``half_widths``,
    ``(c1 +- w1) s1`` (LaTeX ``\\pm``) where w1 > 0."""
    pieces: list[str] = []
    for j, (c, sym) in enumerate(zip(coefs, symbols, strict=True)):
        if c == 0 or round_significant(c, digits) == 0:
            continue
        mag = format_number(abs(c), digits, latex=latex)
        w = 0.0 if half_widths is None else float(half_widths[j])
        if w > 0 and np.isfinite(w):
            pm = r"\pm" if latex else "+-"
            mag = f"({mag} {pm} {format_number(w, 2, latex=latex)})"
        body = mag if sym == "1" else f"{mag} {sym}"
        if not pieces:
            pieces.append(f"-{body}" if c < 0 else body)
        else:
            pieces.append(f"- {body}" if c < 0 else f"+ {body}")
    return " ".join(pieces) if pieces else "0"


def gust_model_equations(
    states: Sequence[str],
    terms: Sequence[str],
    coefficients: ArrayLike,
    *,
    name: str = "gust model",
    digits: int = 3,
    half_widths: ArrayLike | None = None,
    notes: Sequence[str] = (),
) -> EquationSet:
    """Eq. 14-style equations of a SINDYc model ``x' = Xi theta(x, u)``.

    states: state names (``"dCL"``, ``"dCM"``); terms: library term names; coefficients: Xi, shape
    (n_states, n_terms), one row per state (the model file's ``coefficients``). Zero coefficients (or ones
    rounding to zero at ``digits``) are left out. ``half_widths`` (same shape): each coefficient shown as
    ``(c +- w)`` (an interval's half width, :func:`gust_file_equations`); ``notes``: comment lines added.
    """
    xi = np.asarray(coefficients, dtype=float)
    if xi.shape != (len(states), len(terms)):
        raise ValueError(f"coefficients have shape {xi.shape}, expected ({len(states)}, {len(terms)})")
    hw = None if half_widths is None else np.asarray(half_widths, dtype=float)
    if hw is not None and hw.shape != xi.shape:
        raise ValueError(f"half widths have shape {hw.shape}, expected {xi.shape}")
    rates = state_derivatives()
    unknown = [s for s in states if s not in rates]
    if unknown:
        raise ValueError(f"unknown state(s) {unknown}; known: {list(rates)}")
    text_syms = [term_text(t) for t in terms]
    tex_syms = [term_latex(t) for t in terms]
    lhs_text = [rates[s][0] for s in states]
    lhs_tex = [rates[s][1] for s in states]
    rows_text = [_row(xi[i], text_syms, digits, False, None if hw is None else hw[i]) for i in range(len(states))]
    rows_tex = [_row(xi[i], tex_syms, digits, True, None if hw is None else hw[i]) for i in range(len(states))]
    width = max(len(s) for s in lhs_text)
    text = "\n".join(f"{lhs:<{width}} = {rhs}" for lhs, rhs in zip(lhs_text, rows_text, strict=True))
    extra = "".join(f"# {n}\n" for n in notes)
    text = (f"# {name}: SINDYc gust-load model (paper Eq. 14 notation); ' = d/dt (t in s), h positive up,\n"
            f"# theta positive nose-up, z_W / z_K = Wagner / Kuessner-filtered signals\n{extra}{text}\n")
    latex = (
        f"% {name}: SINDYc gust-load model (paper Eq. 14 notation), t in s\n"
        + "".join(f"% {n}\n" for n in notes) +
        "\\begin{equation}\n"
        "\\begin{bmatrix} " + r" \\ ".join(lhs_tex) + " \\end{bmatrix} =\n"
        "\\begin{bmatrix}\n" + " \\\\\n".join(f"  {r}" for r in rows_tex) + "\n\\end{bmatrix}\n"
        "\\end{equation}\n"
    )
    mathtext = tuple(f"${lhs} = {rhs}$" for lhs, rhs in zip(lhs_tex, rows_tex, strict=True))
    return EquationSet(name=name, text=text, latex=latex, mathtext_rows=mathtext)


def gust_file_equations(model: Mapping[str, Any], *, name: str = "gust model", digits: int = 3) -> EquationSet:
    """:func:`gust_model_equations` of a gust model file's dict, with what the file says of its confidence:
    ``(c +- w)`` from its ``uncertainty`` block (w the half width of the level interval), a comment with the
    level and the bag count, and one with the condition of the selected columns (``metadata.admissibility``)."""
    unc = model.get("uncertainty")
    hw, notes = None, []
    if unc:
        hw = (np.asarray(unc["upper"], dtype=float) - np.asarray(unc["lower"], dtype=float)) / 2.0
        notes.append(f"+- : half width of the {100 * float(unc['level']):g} % interval over {unc.get('n_bags', '?')} "
                     "bagged refits (case bootstrap)")
    adm = (model.get("metadata") or {}).get("admissibility") or {}
    cond = adm.get("column_condition") or {}
    if cond:
        notes.append("condition of the equilibrated selected columns: "
                     + ", ".join(f"{e} {format_number(float(c), 3)}" for e, c in cond.items() if c is not None)
                     + f" (warned above {format_number(float(adm.get('column_condition_warn', 100.0)), 3)})")
    if "growth_rate" in adm and adm.get("growth_rate") is not None:
        notes.append(f"linear ROM poles: max Re {format_number(float(adm['growth_rate']), 3)} 1/s, "
                     f"max |lambda| {format_number(float(adm['fastest_pole']), 3)} 1/s")
    return gust_model_equations(model["states"], model["terms"], model["coefficients"], name=name, digits=digits,
                                half_widths=hw, notes=notes)


def _matrix_text(m: np.ndarray, digits: int) -> str:
    cells = [[format_number(float(v), digits) for v in row] for row in m]
    width = max((len(c) for row in cells for c in row), default=1)
    return "\n".join("    [" + ", ".join(f"{c:>{width}}" for c in row) + "]" for row in cells)


def _matrix_latex(m: np.ndarray, digits: int) -> str:
    rows = [" & ".join(format_number(float(v), digits, latex=True) for v in row) for row in m]
    return "\\begin{bmatrix} " + r" \\ ".join(rows) + " \\end{bmatrix}"


_LPV_MATRICES = (("A0", "A_{LTI}"), ("A1", "A_{LPV}"), ("B0", "B_{LTI}"), ("B1", "B_{LPV}"),
                 ("C0", "C_{LTI}"), ("C1", "C_{LPV}"), ("D0", "D_{LTI}"), ("D1", "D_{LPV}"))


def lpv_equations(model: AnyLpvModel, *, name: str = "LPV model", digits: int = 3,
                  signals: Sequence[tuple[str, str]] | None = None, input: tuple[str, str] | None = None
                  ) -> EquationSet:
    """Eq. 18-style equations of an LPV model: the structure, then the matrices.

    signals: (name, unit) of each scheduling signal in matrix order and ``input`` (name, unit) of u, as the model
    file's ``scheduling.signals`` / ``scheduling.input`` (names of ``physics.svg_coupling.SCHEDULING_SIGNALS``);
    default (and for the paper's p = u = z_K(theta_svg)): the paper's notation, x' = (A_LTI + p A_LPV) x + ...,
    p = u = theta_SVG * h_Kuessner in rad, the ``*_LPV`` matrices carrying an extra 1/rad. Otherwise the signals
    are named in the equations, x' = (A0 + z_K(theta_SVG) A1 + h A2) x + ..., with each matrix's unit.
    t in s, y = [dC_L, dC_M] (residual loads, dimensionless).
    """
    paper = ((PAPER_SIGNAL, "rad"),)
    if (signals is not None and tuple(map(tuple, signals)) != paper) or (
            input is not None and tuple(input) != paper[0]) or model.n_p != 1:
        if signals is None or len(signals) != model.n_p:
            raise ValueError(f"the model has {model.n_p} scheduling signals: name each (signals=)")
        return _scheduled_equations(model, tuple(map(tuple, signals)), tuple(input or paper[0]), name, digits)
    if not isinstance(model, LpvModel):
        model = model.single()
    lines = [
        f"# {name}: LPV model of the SVG-induced residual loads (paper Eq. 18 notation), t in s",
        "x' = (A_LTI + p A_LPV) x + (B_LTI + p B_LPV) u ;  u = p = theta_SVG * h_Kuessner  (rad)",
        "y  = (C_LTI + p C_LPV) x + (D_LTI + p D_LPV) u ;  y = [dC_L, dC_M]",
        f"# {model.n_x} hidden states x; A in 1/s; *_LPV matrices per rad of p",
    ]
    for key, label in _LPV_MATRICES:
        lines.append(f"{label.replace('{', '').replace('}', '')} =")
        lines.append(_matrix_text(getattr(model, key), digits))
    text = "\n".join(lines) + "\n"
    mats = ",\\quad\n".join(
        f"\\mathbf{{{label.split('_')[0]}}}_{{\\text{{{label.split('_')[1][1:-1]}}}}} = "
        f"{_matrix_latex(getattr(model, key), digits)}" for key, label in _LPV_MATRICES
    )
    latex = (
        f"% {name}: LPV model of the SVG-induced residual loads (paper Eq. 18 notation), t in s, p in rad\n"
        "\\begin{equation}\n\\begin{aligned}\n"
        "\\dot{\\mathbf{x}} &= (\\mathbf{A}_{\\text{LTI}} + p\\,\\mathbf{A}_{\\text{LPV}})\\mathbf{x} + "
        "(\\mathbf{B}_{\\text{LTI}} + p\\,\\mathbf{B}_{\\text{LPV}})u \\quad ; \\quad "
        "u = p = \\theta_{\\text{SVG}} * h_{\\text{K\\\"ussner}} \\\\\n"
        "\\mathbf{y} &= (\\mathbf{C}_{\\text{LTI}} + p\\,\\mathbf{C}_{\\text{LPV}})\\mathbf{x} + "
        "(\\mathbf{D}_{\\text{LTI}} + p\\,\\mathbf{D}_{\\text{LPV}})u \\quad ; \\quad "
        "\\mathbf{y} = [\\Delta C_L, \\Delta C_M]^\\top\n"
        "\\end{aligned}\n\\end{equation}\n"
        "\\begin{equation*}\n\\begin{gathered}\n" + mats + "\n\\end{gathered}\n\\end{equation*}\n"
    )
    mathtext = (
        r"$\dot{x} = (A_{LTI} + p\,A_{LPV})\,x + (B_{LTI} + p\,B_{LPV})\,u$",
        r"$y = (C_{LTI} + p\,C_{LPV})\,x + (D_{LTI} + p\,D_{LPV})\,u,\quad u = p = \theta_{SVG} * h_{K}$",
    )
    return EquationSet(name=name, text=text, latex=latex, mathtext_rows=mathtext)


#: scheduling signal name -> (plain text, LaTeX) in the equations
SCHEDULING_SYMBOLS: dict[str, tuple[str, str]] = {
    "z_K(theta_svg)": ("z_K(theta_SVG)", r"z_K(\theta_{SVG})"),
    "theta_svg": ("theta_SVG", r"\theta_{SVG}"),
    "theta_svg^2": ("theta_SVG^2", r"\theta_{SVG}^2"),
    "sin(theta_svg)": ("sin(theta_SVG)", r"\sin\theta_{SVG}"),
    "|theta_svg'|": ("|theta_SVG'|", r"|\dot{\theta}_{SVG}|"),
    "h": ("h", "h"),
    "theta": ("theta", r"\theta"),
}


def _per(*units: str) -> str:
    """``1/(s rad m)``-style unit text from the non-dimensionless parts (a repeated unit as a power: rad^2)."""
    counts: dict[str, int] = {}
    for u in units:
        if u not in ("1", ""):
            counts[u] = counts.get(u, 0) + 1
    parts = [u if k == 1 else f"{u}^{k}" for u, k in counts.items()]
    return "1" if not parts else f"1/{parts[0]}" if len(parts) == 1 else f"1/({' '.join(parts)})"


def _scheduled_equations(model: AnyLpvModel, signals: tuple[tuple[str, str], ...], input: tuple[str, str],
                         name: str, digits: int) -> EquationSet:
    """The equations of a model with named scheduling signals (``lpv_equations``)."""
    m = model.as_multi()
    sym = [SCHEDULING_SYMBOLS.get(n, (n, n)) for n, _ in signals]
    u_sym = SCHEDULING_SYMBOLS.get(input[0], (input[0], input[0]))

    def affine(block: str, latex: bool) -> str:
        k = 1 if latex else 0
        head = f"\\mathbf{{{block}}}_0" if latex else f"{block}0"
        terms = [f"{s[k]}\\,\\mathbf{{{block}}}_{i + 1}" if latex else f"{s[k]} {block}{i + 1}"
                 for i, s in enumerate(sym)]
        return "(" + " + ".join([head, *terms]) + ")"

    u_unit = input[1]
    units = {"A0": "1/s", "B0": _per("s", u_unit), "C0": "1", "D0": _per(u_unit)}
    for i, (_, unit) in enumerate(signals, 1):
        units.update({f"A{i}": _per("s", unit), f"B{i}": _per("s", u_unit, unit), f"C{i}": _per(unit),
                      f"D{i}": _per(u_unit, unit)})
    legend = "; ".join(f"p{i} = {s[0]} [{unit}] ({SCHEDULING_SIGNALS[n].meaning if n in SCHEDULING_SIGNALS else n})"
                       for i, ((n, unit), s) in enumerate(zip(signals, sym, strict=True), 1))
    lines = [
        f"# {name}: LPV model of the SVG-induced residual loads (paper Eq. 18 form), t in s",
        f"x' = {affine('A', False)} x + {affine('B', False)} u ;  u = {u_sym[0]}  ({u_unit})",
        f"y  = {affine('C', False)} x + {affine('D', False)} u ;  y = [dC_L, dC_M]",
        f"# scheduling: {legend}",
        f"# {m.n_x} hidden states x; matrix units: " + ", ".join(f"{k} [{v}]" for k, v in units.items()),
    ]
    mats = {f"{b}0": getattr(m, b + "0") for b in "ABCD"}
    mats.update({f"{b}{i + 1}": getattr(m, b + "p")[i] for b in "ABCD" for i in range(m.n_p)})
    order = [f"{b}{i}" for b in "ABCD" for i in range(m.n_p + 1)]
    for key in order:
        lines.append(f"{key} =" + ("  (zero)" if not np.any(mats[key]) else ""))
        lines.append(_matrix_text(mats[key], digits))
    latex_mats = ",\\quad\n".join(f"\\mathbf{{{k[0]}}}_{k[1:]} = {_matrix_latex(mats[k], digits)}" for k in order)
    u_tex = u_sym[1]
    latex = (
        f"% {name}: LPV model of the SVG-induced residual loads (paper Eq. 18 form), t in s; {legend}\n"
        "\\begin{equation}\n\\begin{aligned}\n"
        f"\\dot{{\\mathbf{{x}}}} &= {affine('A', True)}\\mathbf{{x}} + {affine('B', True)}u \\quad ; \\quad "
        f"u = {u_tex} \\\\\n"
        f"\\mathbf{{y}} &= {affine('C', True)}\\mathbf{{x}} + {affine('D', True)}u \\quad ; \\quad "
        "\\mathbf{y} = [\\Delta C_L, \\Delta C_M]^\\top\n"
        "\\end{aligned}\n\\end{equation}\n"
        "\\begin{equation*}\n\\begin{gathered}\n" + latex_mats + "\n\\end{gathered}\n\\end{equation*}\n"
    )
    mathtext = (
        "$\\dot{x} = (" + " + ".join(["A_0", *(f"{s[1]}\\,A_{i + 1}" for i, s in enumerate(sym))]) + ")\\,x + ("
        + " + ".join(["B_0", *(f"{s[1]}\\,B_{i + 1}" for i, s in enumerate(sym))]) + ")\\,u$",
        "$y = (" + " + ".join(["C_0", *(f"{s[1]}\\,C_{i + 1}" for i, s in enumerate(sym))]) + ")\\,x + ("
        + " + ".join(["D_0", *(f"{s[1]}\\,D_{i + 1}" for i, s in enumerate(sym))]) + f")\\,u,\\quad u = {u_tex}$",
    )
    return EquationSet(name=name, text="\n".join(lines) + "\n", latex=latex, mathtext_rows=mathtext)


def lpv_file_equations(data: dict, *, name: str = "LPV model", digits: int = 3, file: str | None = None
                       ) -> EquationSet:
    """``lpv_equations`` of an LPV-model file's dict (``models.lpv_file``: its matrices, every scheduling signal
    and the input named in ``scheduling``); InputError (naming ``file``) for a file the reader refuses."""
    f = lpv_model_from_dict(data, file=file)
    sch = f.scheduling
    return lpv_equations(f.model, name=name, digits=digits, signals=sch.signals or None, input=sch.input)
