"""A fixed feedback law: the baseline every claim about the IMC is measured against.

``u = r(t+1) + K (r(t) - phi(t))`` in normalised units: the open-loop command plus a
proportional correction of the tracking error now. Open loop is not at the servo's
limit (this law with K in 0.5-1.5 tracks better than it on every thesis body), so an
adaptive controller has to beat this, not only open loop, to earn its place.
"""

from __future__ import annotations

import numpy as np

from workers.controllers.base import FixedLaw
from workers.ranges import Range

DEFAULT_GAIN = 1.0
GAIN_RANGE = Range(0.0, 10.0)
"""K: 0 is open loop; 10 turns an error of a tenth of the joint range into a full command."""


def check_gain(gain: object) -> float:
    """The gain K as a float; raises ValueError unless it is a number in [0, 10]."""
    return float(GAIN_RANGE.check("gain", gain))


class ProportionalFeedback(FixedLaw):
    """``u = clip(r(t+1) + K (r(t) - phi(t)), -1, 1)``; nothing is learned.

    ``r(t)`` is the reference passed at the previous step; at a trial's first step,
    where there is none, the correction is zero (the body starts settled at the
    reference's start).

    Args:
        k: number of hinges.
        gain: K, per unit of normalised angle error.
    """

    name = "p_feedback"

    def __init__(self, k: int, gain: float = DEFAULT_GAIN) -> None:
        self.k = int(k)
        self.gain = check_gain(gain)
        self.reset_trial()

    def reset_trial(self) -> None:
        """Forget the previous reference."""
        self._r_now: np.ndarray | None = None

    def command(self, y: np.ndarray, r_next: np.ndarray) -> np.ndarray:
        """``(k,)`` command: the next reference plus K times the angle error now."""
        k = self.k
        u = np.array(r_next[:k], dtype=np.float64)
        if self._r_now is not None:
            u += self.gain * (self._r_now - y[:k])
        self._r_now = np.array(r_next[:k], dtype=np.float64)
        return np.clip(u, -1.0, 1.0)
