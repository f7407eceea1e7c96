"""The generated part of the FMU's C source: ``model_data.h``, the model as constant tables for ``rom_fmu.c``.

Every number of the coupled ROM (:class:`svgpipe.models.coupled.CoupledSystem`) is written with 17 significant
digits (exact round trip of an IEEE double): the structure of Eq. 1, the reference geometry, the Wagner and
Kuessner functions, the library signals as C expressions (from the term registry's ``rom``), the gust model's
non-zero terms (signal indices and integer powers) and coefficients, the LPV model's affine blocks
``[[A_i, B_i], [C_i, D_i]]`` and its scheduling. The value references of every variable are laid out here too
(:class:`Layout`), shared with the modelDescription.xml (:mod:`.description`).
"""

from __future__ import annotations

import hashlib
import uuid
from dataclasses import dataclass

import numpy as np

from svgpipe.models.coupled import SIGNAL_CODES, CoupledSystem, Variable
from svgpipe.physics.term_registry import LibrarySignal, library_signals
from svgpipe.physics.terms import parse_term

MODEL_IDENTIFIER = "svgpipe_rom"
MODES = {"free": 0, "prescribed": 1, "clamped": 2}
DEFAULT_CS_STEP = 1e-4
"""co-simulation: the default longest internal Runge-Kutta step (s)"""
STATE_NOMINAL = 1e-3
"""fmi2GetNominalsOfContinuousStates: the ROM's states are small at gust amplitudes (h/b ~ 1e-3, theta ~ 1e-3 rad,
the filter states alike); a solver's absolute tolerance is its relative tolerance times this"""


@dataclass(frozen=True)
class Layout:
    """The FMU's Real variables in value-reference order: parameters, inputs, outputs, states, derivatives."""

    parameters: tuple[tuple[Variable, float], ...]
    inputs: tuple[Variable, ...]
    outputs: tuple[Variable, ...]
    states: tuple[Variable, ...]

    @property
    def vr_in(self) -> int:
        return len(self.parameters)

    @property
    def vr_out(self) -> int:
        return self.vr_in + len(self.inputs)

    @property
    def vr_state(self) -> int:
        return self.vr_out + len(self.outputs)

    @property
    def vr_der(self) -> int:
        return self.vr_state + len(self.states)

    @property
    def n_real(self) -> int:
        return self.vr_der + len(self.states)


def layout(rom: CoupledSystem, *, cl0: float = 0.0, cm0: float = 0.0) -> Layout:
    """The variables of the FMU of ``rom``: the coupled system's inputs and states; its outputs plus the total
    coefficients CL, CM (the motion outputs are left out in mode prescribed, where the motion is an input)."""
    ref = rom.gust.reference
    params = ((Variable("u_inf", "m/s", "freestream speed (the model was identified at the start value)"), ref.u_inf),
              (Variable("rho", "kg/m3", "air density (the model was identified at the start value)"), ref.rho),
              (Variable("CL0", "1", "steady lift coefficient (CL = CL0 + dCL)"), cl0),
              (Variable("CM0", "1", "steady moment coefficient about the elastic axis (CM = CM0 + dCM)"), cm0),
              (Variable("cs_step", "s", "co-simulation: longest internal RK4 step"), DEFAULT_CS_STEP))
    outs = list(rom.outputs[:2]) + [Variable("CL", "1", "lift coefficient CL0 + dCL"),
                                    Variable("CM", "1", "moment coefficient CM0 + dCM")]
    if rom.mode != "prescribed":
        outs += list(rom.outputs[2:])
    return Layout(params, rom.inputs, tuple(outs), rom.states)


def _num(v: float) -> str:
    v = float(v)
    if not np.isfinite(v):
        raise ValueError(f"a model number is not finite: {v!r}")
    text = f"{v:.17g}"
    return text if any(ch in text for ch in ".en") else text + ".0"


def _array(name: str, values, ctype: str = "double") -> str:
    vals = list(values) or [0]
    fmt = _num if ctype == "double" else (lambda v: str(int(v)))
    return f"static const {ctype} {name}[{len(vals)}] = {{{', '.join(fmt(v) for v in vals)}}};"


def _matrix(name: str, rows, ctype: str = "double") -> str:
    rows = [list(r) for r in rows]
    fmt = _num if ctype == "double" else (lambda v: str(int(v)))
    body = ",\n    ".join("{" + ", ".join(fmt(v) for v in r) + "}" for r in rows)
    return f"static const {ctype} {name}[{len(rows)}][{len(rows[0])}] = {{\n    {body}}};"


#: the ROM quantities (physics.term_registry.ROM_QUANTITIES) as the C variables of rom_fmu.c's evaluate()
C_QUANTITIES = {"dCL": "dCL", "dCM": "dCM", "theta": "th", "theta_dot": "thd", "hdot_b": "hbd", "h_ddot_b": "acc_h",
                "theta_ddot": "acc_t", "zW_theta": "zW[0]", "zW_hdot_b": "zW[1]", "zW_theta_dot": "zW[2]",
                "ug_uinf": "ug", "ug_dot_uinf": "ugd", "zK": "zK"}


def c_expression(signal: LibrarySignal) -> str:
    """A library signal in C: its weighted sum of the ROM quantities (a weight 1 written as the variable alone)."""
    parts = [C_QUANTITIES[q] if w == 1.0 else f"{_num(w)} * {C_QUANTITIES[q]}" for q, w in signal.rom_weights().items()]
    return " + ".join(parts) if parts else "0.0"


def _terms(rom: CoupledSystem) -> list[str]:
    m = rom.gust.model
    coef = np.asarray(m.coefficients)
    used = [j for j in range(len(m.terms)) if np.any(coef[:, j] != 0)]
    signals = library_signals()
    order = {s.name: i for i, s in enumerate(signals)}
    parsed = [parse_term(m.terms[j]) for j in used]
    max_f = max([len(t.factors) for t in parsed] + [1])
    sig = [[order[n] for n, _ in t.factors] + [0] * (max_f - len(t.factors)) for t in parsed] or [[0] * max_f]
    pw = [[p for _, p in t.factors] + [0] * (max_f - len(t.factors)) for t in parsed] or [[0] * max_f]
    nf = [len(t.factors) for t in parsed] or [0]
    cf = [[coef[i, j] for j in used] or [0.0] for i in range(2)]
    names = ", ".join(m.terms[j] for j in used) or "(none)"
    return [f"/* library signals: {', '.join(order)} (svgpipe.physics.term_registry) */",
            f"#define N_SIGNALS {len(signals)}",
            "#define LIBRARY_SIGNALS {" + ", ".join(c_expression(s) for s in signals) + "}",
            f"/* gust-model terms: {names} */", f"#define N_TERMS {len(nf)}", f"#define MAX_FACTORS {max_f}",
            _array("TERM_NF", nf, "int"), _matrix("TERM_SIG", sig, "int"), _matrix("TERM_POW", pw, "int"),
            _matrix("COEF", cf)]


def _lpv(rom: CoupledSystem, lay: Layout) -> list[str]:
    if rom.lpv is None:
        return ["#define HAS_LPV 0", "#define NL 0", "#define NP 0", "#define NKS 0",
                "#define IN_THETA_SVG -1", "#define IN_THETA_SVG_DOT -1"]
    m = rom.lpv.model.as_multi()
    blocks = [np.block([[m.A0, m.B0], [m.C0, m.D0]])]
    blocks += [np.block([[m.Ap[i], m.Bp[i]], [m.Cp[i], m.Dp[i]]]) for i in range(m.n_p)]
    fn = rom.lpv.scheduling.filter
    names = [v.name for v in lay.inputs]
    return [f"/* LPV SVG model: signals {', '.join(rom.lpv_signals)}; input {rom.lpv_input} */",
            "#define HAS_LPV 1", f"#define NL {m.n_x}", f"#define NP {m.n_p}", f"#define NKS {rom.n_svg_filter}",
            f"#define IN_THETA_SVG {names.index('theta_svg')}",
            f"#define IN_THETA_SVG_DOT {names.index('theta_svg_dot') if 'theta_svg_dot' in names else -1}",
            _array("LPV_SIG", [SIGNAL_CODES[s] for s in rom.lpv_signals], "int"),
            f"#define LPV_INPUT {SIGNAL_CODES[rom.lpv_input]}",
            _matrix("LPV_G", [b.ravel() for b in blocks]),
            f"#define SVG_PHI0 {_num(fn.phi0)}", f"#define SVG_CHORD {_num(rom.lpv.reference.chord)}",
            _array("SVG_AMP", fn.amplitudes), _array("SVG_RATE", fn.rates)]


def model_data_h(rom: CoupledSystem, lay: Layout, provenance: dict[str, str]) -> tuple[str, str]:
    """(the text of model_data.h, the FMU's GUID: a hash of everything else in it)."""
    g, s = rom.gust, rom.gust.structure
    names = [v.name for v in lay.inputs]
    body = [
        f"#define MODEL_IDENTIFIER {MODEL_IDENTIFIER}",
        f"#define MODE {MODES[rom.mode]} /* {rom.mode} */",
        f"#define N_PAR {len(lay.parameters)}", f"#define N_IN {len(lay.inputs)}",
        f"#define N_OUT {len(lay.outputs)}", f"#define N_STATES {len(lay.states)}",
        "#define VR_PAR 0", f"#define VR_IN {lay.vr_in}", f"#define VR_OUT {lay.vr_out}",
        f"#define VR_STATE {lay.vr_state}", f"#define VR_DER {lay.vr_der}", f"#define N_REAL {lay.n_real}",
        "#define IN_UG 0", "#define IN_UG_DOT 1",
        f"#define IN_MOTION {names.index('h') if rom.mode == 'prescribed' else -1}",
        _array("PAR_START", [v for _, v in lay.parameters]),
        _array("STATE_NOMINAL", [STATE_NOMINAL] * len(lay.states)),
        f"#define NX_ROM {rom.plant.n_x}", f"#define NR {len(rom.rom_states)}",
        f"#define ROM_FIRST {rom.rom_states[0]}",
        f"#define CHORD {_num(g.reference.chord)}", f"#define SPAN {_num(g.reference.span)}",
        f"#define X_THETA {_num(s.x_theta)}", f"#define R2 {_num(s.r2)}", f"#define MASS {_num(s.mass)}",
        f"#define GRAV {_num(s.g)}", f"#define OMEGA_H {_num(s.omega_h)}", f"#define OMEGA_T {_num(s.omega_theta)}",
        f"#define ZETA_H {_num(s.zeta_h)}", f"#define ZETA_T {_num(s.zeta_theta)}",
        f"#define NW {g.wagner.n_states}", f"#define WAG_PHI0 {_num(g.wagner.phi0)}",
        _array("WAG_AMP", g.wagner.amplitudes), _array("WAG_RATE", g.wagner.rates),
        f"#define NK {g.kuessner.n_states}", f"#define KUE_PHI0 {_num(g.kuessner.phi0)}",
        _array("KUE_AMP", g.kuessner.amplitudes), _array("KUE_RATE", g.kuessner.rates),
        *_terms(rom), *_lpv(rom, lay)]
    text = "\n".join(body) + "\n"
    digest = hashlib.sha256((text + repr(sorted(provenance.items()))).encode()).hexdigest()
    guid = "{" + str(uuid.UUID(digest[:32])) + "}"
    head = ["/* Generated by svgpipe (svgpipe/models/export_fmu/codegen.py): the coupled ROM's data for rom_fmu.c.",
            *[f" * {k}: {v}" for k, v in sorted(provenance.items())], " */",
            "#ifndef SVGPIPE_MODEL_DATA_H", "#define SVGPIPE_MODEL_DATA_H",
            f'#define INSTANTIATION_TOKEN "{guid}"']
    return "\n".join(head) + "\n" + text + "#endif\n", guid
