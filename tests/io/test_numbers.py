"""Numeric tokens, including every non-finite spelling of docs/FLUENT_FORMATS.md section 6."""

from __future__ import annotations

import math

import pytest

from svgpipe.io.numbers import parse_number


@pytest.mark.parametrize("tok", ["nan", "-nan", "-nan(ind)", "1.#QNAN", "NaN"])
def test_nan(tok):
    assert math.isnan(parse_number(tok))


@pytest.mark.parametrize(
    ("tok", "val"),
    [
        ("inf", math.inf),
        ("-inf", -math.inf),
        ("1.#INF", math.inf),
        ("0.004500000000000001", 0.004500000000000001),
        ("7", 7.0),
        ("-1.412916020533563e-27", -1.412916020533563e-27),
    ],
)
def test_values(tok, val):
    assert parse_number(tok) == val


@pytest.mark.parametrize("tok", ["1_000", "", "abc", "1d5"])
def test_rejects(tok):
    with pytest.raises(ValueError):
        parse_number(tok)
