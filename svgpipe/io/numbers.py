"""Parsing of single numeric tokens as Fluent and C runtimes print them (including non-finite spellings)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from types import MappingProxyType

__all__ = ["NON_FINITE_SPELLINGS", "parse_number"]

# spellings of non-finite values written by glibc, MSVC and Fluent (FLUENT_FORMATS.md section 6)
_SPECIAL: dict[str, float] = {
    "nan": math.nan,
    "-nan": math.nan,
    "+nan": math.nan,
    "nan(ind)": math.nan,
    "-nan(ind)": math.nan,
    "1.#qnan": math.nan,
    "-1.#qnan": math.nan,
    "1.#snan": math.nan,
    "-1.#snan": math.nan,
    "1.#ind": math.nan,
    "-1.#ind": math.nan,
    "inf": math.inf,
    "+inf": math.inf,
    "-inf": -math.inf,
    "infinity": math.inf,
    "-infinity": -math.inf,
    "1.#inf": math.inf,
    "-1.#inf": -math.inf,
}

NON_FINITE_SPELLINGS: Mapping[str, float] = MappingProxyType(_SPECIAL)
"""Lower-case spellings of non-finite values that :func:`parse_number` reads, and their values
(for vectorised readers that must accept exactly the same tokens)."""


def parse_number(token: str) -> float:
    """Parse one numeric token; accepts ``nan``, ``-nan``, ``-nan(ind)``, ``1.#QNAN``, ``inf``, ``-inf``.

    Raises :class:`ValueError` for anything else that is not a plain decimal number (Python-only
    spellings such as ``1_000`` are rejected, so the result never depends on which parser ran).
    """
    special = _SPECIAL.get(token.lower())
    if special is not None:
        return special
    if "_" in token or not token:
        raise ValueError(token)
    return float(token)
