"""Names of library terms: a small grammar, parsed (never eval'd).

A term is a product of signal factors with positive integer powers, e.g. ``"1"`` (the bias),
``"theta_dot"``, ``"dCL*theta_dot"``, ``"h_ddot_b^2"``. The signals are the base signals of the term
registry (:mod:`svgpipe.physics.term_registry`, which defines each one's meaning, unit and evaluation): the
model states :data:`STATES` and the Eq. 13 inputs :data:`BASE_INPUTS` (theta_dot, h''/b, theta'', the
Wagner-filtered d/dt z_W(theta), z_W(h'/b), z_W(theta'), u_g'/u_inf and d/dt z_K(u_g/u_inf)).

The canonical name (:func:`term_name`) lists the factors in the registry's order (states, then inputs),
joined by ``*``, with ``^p`` for powers above one.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from svgpipe.physics.term_registry import input_signals, signal_order, state_signals

BASE_INPUTS: tuple[str, ...] = tuple(s.name for s in input_signals())
"""The registry's Eq. 13 inputs at import (the built-in ones; code that must see a signal registered later calls
:func:`svgpipe.physics.term_registry.input_signals`)."""
DEFAULT_INPUTS: tuple[str, ...] = tuple(s.name for s in input_signals() if s.default)
"""The inputs of the default library (``library.inputs``' default): :data:`BASE_INPUTS` without those a config must
name (the apparent-mass h'''/b and theta''', :data:`svgpipe.physics.term_registry.APPARENT_MASS`)."""
STATES: tuple[str, ...] = tuple(s.name for s in state_signals())
SIGNALS: tuple[str, ...] = STATES + BASE_INPUTS
_FACTOR = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*(?:\^\s*([0-9]+)\s*)?$")


@dataclass(frozen=True)
class Term:
    """Product of ``signal ** power`` factors; ``factors == ()`` is the bias term "1"."""

    factors: tuple[tuple[str, int], ...]

    @property
    def degree(self) -> int:
        return sum(p for _, p in self.factors)

    @property
    def is_linear(self) -> bool:
        """A single signal to the first power."""
        return len(self.factors) == 1 and self.factors[0][1] == 1

    def __str__(self) -> str:
        return term_name(self)


def _canonical(factors: Mapping[str, int], order: Mapping[str, int]) -> Term:
    return Term(tuple(sorted(((n, p) for n, p in factors.items()), key=lambda f: order[f[0]])))


def parse_term(name: str) -> Term:
    """Parse a term name (see module docstring); raises ValueError with a message saying what is wrong."""
    if not isinstance(name, str):
        raise ValueError(f"term name must be a string, got {type(name).__name__}")
    text = name.strip()
    if text == "":
        raise ValueError("empty term name")
    if text == "1":
        return Term(())
    powers: dict[str, int] = {}
    order = signal_order()
    for part in text.split("*"):
        m = _FACTOR.match(part)
        if m is None:
            raise ValueError(f"cannot parse factor {part.strip()!r} in term {name!r} "
                             "(expected NAME or NAME^POWER joined by '*')")
        signal, power_text = m.group(1), m.group(2)
        if signal not in order:
            raise ValueError(f"unknown signal {signal!r} in term {name!r}; known: {', '.join(order)}")
        power = 1 if power_text is None else int(power_text)
        if power < 1:
            raise ValueError(f"power must be a positive integer in term {name!r}")
        powers[signal] = powers.get(signal, 0) + power
    return _canonical(powers, order)


def term_name(term: Term | str) -> str:
    """Canonical name of a term; ``parse_term(term_name(t)) == t``."""
    if isinstance(term, str):
        term = parse_term(term)
    if not term.factors:
        return "1"
    return "*".join(n if p == 1 else f"{n}^{p}" for n, p in term.factors)


def evaluate_terms(terms: Sequence[Term | str], signals: Mapping[str, NDArray]) -> NDArray[np.float64]:
    """Stack the term values along a new last axis: shape ``broadcast(signal shapes) + (n_terms,)``.

    Only the signals the terms use must be present; the bias term is ones.
    """
    parsed = [parse_term(t) if isinstance(t, str) else t for t in terms]
    needed = {n for t in parsed for n, _ in t.factors}
    missing = sorted(needed - set(signals))
    if missing:
        raise ValueError(f"signals missing for the terms: {', '.join(missing)}")
    arrays = [np.asarray(v, dtype=float) for v in signals.values()]
    shape = np.broadcast_shapes(*(a.shape for a in arrays)) if arrays else ()
    out = np.empty(shape + (len(parsed),))
    for j, term in enumerate(parsed):
        value = np.ones(shape)
        for n, p in term.factors:
            s = np.asarray(signals[n], dtype=float)
            value = value * (s if p == 1 else s**p)
        out[..., j] = value
    return out
