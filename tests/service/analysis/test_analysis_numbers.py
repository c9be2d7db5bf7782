"""One number format: 3 significant digits, fixed from 1e-3 to below 1e4, exponent
outside, whole numbers in full, "–" for no value, halves away from zero."""

from __future__ import annotations

import math

import numpy as np
import pytest

from service.analysis.numbers import format_number, format_p

#: (value, as written); the browser test checks dom.js num() against the same list.
TABLE = [
    (0, "0"),
    (1, "1"),
    (-1, "-1"),
    (0.001, "0.001"),
    (0.000999, "9.99e-04"),
    (9999, "9999"),
    (10000, "10000"),
    (0.1234, "0.123"),
    (1234.5, "1230"),
    (1e-9, "1e-09"),
    (-5e7, "-50000000"),
    (2.5, "2.5"),
    (0.0025, "0.0025"),
    (12.5, "12.5"),
    (0.00413, "0.00413"),
    (4.13, "4.13"),
    (413.2, "413"),
    (4132.7, "4130"),
    (4.13e-05, "4.13e-05"),
    (123456.7, "1.23e+05"),
    (-0.0362, "-0.0362"),
    (9999.7, "1e+04"),  # rounds to 10000: past the fixed range
    (0.00099996, "0.001"),  # rounds up into it
    (9.995, "9.99"),  # the float lies below the half
    (100.5, "101"),  # an exact half: away from zero (Python's format: 100)
    (-100.5, "-101"),
    (1.125, "1.13"),
    (0.03125, "0.0313"),
    (12.25, "12.3"),
    (-0.0, "0"),
    (2.0, "2"),
    (1e15, "1e+15"),
    (999999999999999, "999999999999999"),
    (10**16, "1e+16"),
    (5e-324, "4.94e-324"),
    (1.7976931348623157e308, "1.8e+308"),
    (0.1 + 0.2, "0.3"),
    (2 / 3, "0.667"),
    (math.inf, "∞"),
    (-math.inf, "-∞"),
    (math.nan, "–"),
    (None, "–"),
]


@pytest.mark.parametrize("value, text", TABLE)
def test_format_number(value, text):
    assert format_number(value) == text


def test_numpy_numbers_are_numbers():
    assert format_number(np.float64(0.1234)) == "0.123"
    assert format_number(np.int64(42)) == "42"
    assert format_number(np.float64("nan")) == "–"


def test_no_value_ever_prints_nan_or_a_bare_e():
    rng = np.random.default_rng(3)
    for x in rng.standard_normal(2000) * 10.0 ** rng.integers(-12, 12, 2000):
        text = format_number(float(x))
        assert "nan" not in text and not text.endswith(("e", "."))
        assert float(text) == pytest.approx(x, rel=5e-3)


@pytest.mark.parametrize(
    "p, text",
    [(0.0004, "< 0.001"), (0.001, "0.001"), (0.0312, "0.0312"), (0.5, "0.5"), (1.0, "1"),
     (None, "–"), (math.nan, "–")],
)
def test_format_p(p, text):
    assert format_p(p) == text
