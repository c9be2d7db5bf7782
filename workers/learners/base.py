"""The learner interface and shared options."""

from __future__ import annotations

from typing import Protocol

import numpy as np


class Learner(Protocol):
    """Proposes the CPG parameters of each trial from the trials before it.

    A learner is a pure function of ``(seed, number, X, Y)``: all its randomness comes
    from streams keyed by the trial number, so it needs no state of its own to resume.
    """

    name: str
    d: int

    def propose(self, number: int, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Parameters for trial ``number`` (1-based).

        Args:
            number: the trial to propose for.
            x: ``(n, d)`` parameters of the trials so far (``n = number - 1``).
            y: ``(n,)`` their fitnesses.

        Returns:
            ``(d,)`` float64 in [0, 1].
        """
        ...


def clean_fitness(y: np.ndarray) -> np.ndarray:
    """Replace non-finite fitnesses by the worst finite one (0 where none is finite)."""
    y = np.asarray(y, dtype=np.float64).copy()
    bad = ~np.isfinite(y)
    if bad.any():
        y[bad] = y[~bad].min() if (~bad).any() else 0.0
    return y
