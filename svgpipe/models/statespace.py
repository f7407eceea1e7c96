"""A linear gust model's coupled ROM as a python-control ``StateSpace`` (from :func:`linearized_rom`).

The system is the linear part of the ROM that :func:`svgpipe.physics.rom.coupled_rom` integrates (the
structure linearized at theta = 0, the exact Wagner / Kuessner filters, the model's coefficients), reduced
to what the model's outputs depend on: the structural states only in mode "free", and only the filter
states of the filters the model uses. Time in s.
"""

from __future__ import annotations

import control
import numpy as np

from svgpipe.models.gust_file import GustModelFile
from svgpipe.physics.rom_equations import linearized_rom, load_matrices, prepare
from svgpipe.physics.term_registry import ROM_FILTERS, library_signal
from svgpipe.physics.terms import parse_term

#: indices of the ROM's known-input vector (physics.rom_equations module docstring) and their names
_GUST_INPUTS = ((0, "ug_uinf"), (1, "ug_dot_uinf"))
_MOTION_INPUTS = ((4, "theta"), (5, "theta_dot"), (6, "hdot_b"), (7, "hddot_b"), (8, "theta_ddot"))


def linear_rom_statespace(model_file: GustModelFile) -> control.StateSpace:
    """The coupled structural-aerodynamic ROM of a LINEAR gust model as a python-control ``StateSpace``.

    States (named): ``h_b`` (h/b), ``theta`` (rad), ``h_dot_b`` (h'/b, 1/s), ``theta_dot`` (rad/s) -- only in
    mode "free" --, ``dCL``, ``dCM``, then the states of the filters the model uses: ``wW_theta_i``,
    ``wW_hdot_b_i``, ``wW_theta_dot_i`` (Wagner, on theta, h'/b, theta') and ``wK_i`` (Kuessner, on u_g/u_inf).
    Inputs: ``ug_uinf`` (u_g/u_inf, gust positive up) and ``ug_dot_uinf`` (u_g'/u_inf, 1/s); in mode
    "prescribed" also the measured motion ``theta, theta_dot, hdot_b, hddot_b, theta_ddot``.
    Outputs: ``dCL``, ``dCM`` and, in mode "free", ``h`` (m, up) and ``theta`` (rad, nose-up).
    Zero initial state = the ROM's zero initial condition.

    Which filter states a term needs is its base signal's ``filters`` in the term registry
    (:mod:`svgpipe.physics.term_registry`); its rows of A and B follow from the ROM's exact linear part.
    Apparent-mass terms (h'''/b, theta''') enter C and D: the loads' feed-through of the accelerations (the
    structure's state rows in mode free, the prescribed h''/b and theta'' inputs; docs/PHYSICS.md 5.1).
    Raises ValueError for a model with a non-linear or bias term (no linear state-space form).
    """
    model, mode, ref = model_file.model, model_file.mode, model_file.reference
    terms = [parse_term(t) for t in model.terms]
    used = [j for j in range(len(terms)) if np.any(model.coefficients[:, j] != 0)]
    bad = [model.terms[j] for j in used if not terms[j].is_linear]
    if bad:
        raise ValueError(f"to_statespace needs a linear model; non-linear or bias terms: {bad}")
    filters = {f for j in used for f in library_signal(terms[j].factors[0][0]).filters}  # blocks the model reads
    A, B = linearized_rom(model.terms, model.coefficients, structure=model_file.structure, ref=ref,
                          wagner=model_file.wagner, kuessner=model_file.kuessner, mode=mode)  # type: ignore[arg-type]
    A, B = A[0], B[0]
    nW, nK = model_file.wagner.n_states, model_file.kuessner.n_states

    keep: list[int] = [0, 1, 2, 3] if mode == "free" else []
    names: list[str] = ["h_b", "theta", "h_dot_b", "theta_dot"] if mode == "free" else []
    keep += [4, 5]
    names += ["dCL", "dCM"]
    for block, (prefix, _, _) in enumerate(ROM_FILTERS):  # three Wagner blocks of nW states, then Kuessner's nK
        if prefix in filters:
            first = 6 + block * nW
            n = nK if prefix == "wK" else nW
            keep += list(range(first, first + n))
            names += [f"{prefix}_{i}" for i in range(n)]
    inputs = list(_GUST_INPUTS) + (list(_MOTION_INPUTS) if mode == "prescribed" else [])
    cols = [i for i, _ in inputs]

    A_r = A[np.ix_(keep, keep)]
    B_r = B[np.ix_(keep, cols)]
    outputs = [("dCL", {keep.index(4): 1.0}), ("dCM", {keep.index(5): 1.0})]
    if mode == "free":
        outputs += [("h", {0: ref.b}), ("theta", {1: 1.0})]
    C = np.zeros((len(outputs), len(keep)))
    for row, (_, entries) in enumerate(outputs):
        for col, value in entries.items():
            C[row, col] = value
    D = np.zeros((len(outputs), len(cols)))
    plant, coef = prepare(model.terms, model.coefficients, model_file.structure, ref, model_file.wagner,
                          model_file.kuessner, mode, False)
    if plant.apparent_mass:  # the loads' feed-through of the accelerations (docs/PHYSICS.md 5.1)
        Cx, Du = load_matrices(plant, coef)
        C[:2] = Cx[0][keep].T
        D[:2] = Du[0][cols].T
    return control.ss(A_r, B_r, C, D, states=names, inputs=[n for _, n in inputs], outputs=[n for n, _ in outputs])
