"""Documented ranges of the numeric options of controllers and learners.

Every numeric option has a finite range: a value outside it, a non-finite one
(``Infinity``, ``NaN``) or a bool where a number is meant (``true`` is not 1) is
refused when the experiment is validated, before anything runs, with a message that
names the option and its range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Range:
    """A closed or half-open interval of numbers, or of integers.

    Attributes:
        lo: the smallest value (excluded if ``lo_open``).
        hi: the largest value (excluded if ``hi_open``).
        integer: only integers (``int``, not bool and not a float such as 50.0).
    """

    lo: float
    hi: float
    lo_open: bool = False
    hi_open: bool = False
    integer: bool = False

    def describe(self) -> str:
        """The range in words: ``an integer in 1..10000``, ``a number in (0, 1]``."""
        if self.integer:
            return f"an integer in {int(self.lo)}..{int(self.hi)}"
        left = "(" if self.lo_open else "["
        right = ")" if self.hi_open else "]"
        return f"a number in {left}{_g(self.lo)}, {_g(self.hi)}{right}"

    def contains(self, value: object) -> bool:
        """Whether ``value`` is a number of the right kind inside the range."""
        if isinstance(value, bool):
            return False
        if self.integer:
            if not isinstance(value, int):
                return False
        elif not isinstance(value, int | float) or not math.isfinite(value):
            return False
        above = value > self.lo if self.lo_open else value >= self.lo
        below = value < self.hi if self.hi_open else value <= self.hi
        return above and below

    def check(self, name: str, value: object) -> int | float:
        """``value`` as an int or a float; raises ValueError naming ``name`` and the
        range unless :meth:`contains`."""
        if not self.contains(value):
            raise ValueError(f"{name} must be {self.describe()}, got {value!r}")
        return int(value) if self.integer else float(value)  # type: ignore[arg-type]


def _g(x: float) -> str:
    return f"{x:g}"
