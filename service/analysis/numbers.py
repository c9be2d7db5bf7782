"""One number format for the report, the CLI's tables and the dashboard.

:func:`format_number` writes a number with 3 significant digits:

* fixed notation while the rounded value lies within 1e-3 <= |x| < 1e4:
  0.00413, 0.0413, 4.13, 41.3, 413, 4130 (digits beyond the third become zeros);
* exponent notation outside it, Python's style with a sign and at least two exponent
  digits: 4.13e-05, 1.23e+05 (for 123456.7);
* trailing zeros after the point are dropped, as ``%g`` does: 2.5, 0.1, 1e-09;
* whole numbers below 1e15 in size (ints, and floats without a fraction) in full:
  0, -1, 9999, 10000, -50000000; larger ones as any other number (1e+15). JavaScript
  cannot tell 2.0 from 2, so the rule goes by value, and the dashboard's ``num()``
  (api/dashboard/static/js/dom.js) gives the same strings;
* "–" (an en dash) for None and NaN, "∞" and "-∞" for the infinities.

Halves round away from zero on the float's exact binary value, as JavaScript's
``toExponential`` does (Python's own ``format`` rounds them to even): 100.5 gives 101 in
both, 0.03125 gives 0.0313, where ``f"{x:.3g}"`` writes 100 and 0.0312. Ties are only the
floats that lie exactly on one (1.125, 100.5); a decimal such as 9.995 is a float a
little below it and rounds down in both (9.99).

:func:`format_p` writes a p-value: "< 0.001" below a thousandth, else as a number.
"""

from __future__ import annotations

import math
from decimal import ROUND_HALF_UP, Decimal
from numbers import Integral, Real

DASH = "–"
DIGITS = 3
#: Rounded magnitudes written in fixed notation: 10**FIXED_MIN <= |x| < 10**(FIXED_MAX + 1).
FIXED_MIN, FIXED_MAX = -3, 3
#: Whole numbers below this size are written in full.
WHOLE_MAX = 1e15
P_FLOOR = 0.001


def _digits(x: float) -> tuple[str, int]:
    """The 3 significant digits of ``|x|`` (x finite and not 0) and the decimal
    exponent of the first, after rounding (halves away from zero)."""
    exact = Decimal(abs(x))  # the float's exact binary value
    exp = exact.adjusted()
    rounded = exact.quantize(Decimal(1).scaleb(exp - DIGITS + 1), rounding=ROUND_HALF_UP)
    digits = rounded.as_tuple().digits
    text = "".join(map(str, digits))[:DIGITS]  # 9.995 -> 10.00: the 4th digit is a 0
    return text.ljust(DIGITS, "0"), rounded.adjusted()


def _fixed(digits: str, exp: int) -> str:
    if exp >= 0:
        whole, frac = digits[: exp + 1].ljust(exp + 1, "0"), digits[exp + 1 :]
    else:
        whole, frac = "0", "0" * (-exp - 1) + digits
    frac = frac.rstrip("0")
    return f"{whole}.{frac}" if frac else whole


def _exponent(digits: str, exp: int) -> str:
    rest = digits[1:].rstrip("0")
    mantissa = f"{digits[0]}.{rest}" if rest else digits[0]
    return f"{mantissa}e{'-' if exp < 0 else '+'}{abs(exp):02d}"


def format_number(x: float | int | None) -> str:
    """``x`` with 3 significant digits (see the module's rules); "–" for None/NaN."""
    if x is None:
        return DASH
    if isinstance(x, Integral) and abs(int(x)) < WHOLE_MAX:
        return str(int(x))
    if not isinstance(x, Real):
        return str(x)
    x = float(x)
    if math.isnan(x):
        return DASH
    if math.isinf(x):
        return "∞" if x > 0 else "-∞"
    if x.is_integer() and abs(x) < WHOLE_MAX:
        return str(int(x))
    digits, exp = _digits(x)
    body = _fixed(digits, exp) if FIXED_MIN <= exp <= FIXED_MAX else _exponent(digits, exp)
    return f"-{body}" if x < 0 else body


def format_p(p: float | None) -> str:
    """A p-value: "< 0.001" below a thousandth, else :func:`format_number`."""
    if p is not None and not math.isnan(p) and p < P_FLOOR:
        return f"< {format_number(P_FLOOR)}"
    return format_number(p)


__all__ = ["DASH", "format_number", "format_p"]
