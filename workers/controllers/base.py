"""The controller interface shared by open loop and the IMC variants.

A controller turns the normalised hinge state ``y = [phi / (0.25 pi), phidot / 5.24]``
(``(2k,)``) and the CPG's *next* reference sample ``r(t+1)`` (same normalisation) into a
normalised servo command ``u`` (``(k,)``, in [-1, 1]). After the plant has moved, the
controller is shown the new state (``observe``) and may learn from it. Learned state
carries over between the trials of one experiment; ``reset_trial`` clears only what
belongs to a single trial (the previous prediction, per-trial statistics).
"""

from __future__ import annotations

from contextlib import AbstractContextManager, nullcontext
from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Controller(Protocol):
    """One controller instance per experiment."""

    name: str
    k: int

    def reset_trial(self) -> None:
        """Start a new trial: forget the previous step's prediction and the statistics."""

    def trial_scope(self) -> AbstractContextManager:
        """The context a trial's control loop runs in (set up once, not per step)."""

    def command(self, y: np.ndarray, r_next: np.ndarray) -> np.ndarray:
        """Compute the servo command.

        Args:
            y: ``(2k,)`` normalised current state.
            r_next: ``(2k,)`` normalised reference for the next sample.

        Returns:
            ``(k,)`` command in [-1, 1].
        """

    def observe(self, y_next: np.ndarray, r_next: np.ndarray) -> None:
        """Show the state reached after the last command; learning happens here.

        Args:
            y_next: ``(2k,)`` normalised state one control period after ``command``.
            r_next: ``(2k,)`` the reference that was passed to ``command``.
        """

    def prediction_error(self) -> float | None:
        """Mean forward-model prediction error this trial (mean |y_pred - y|), or None."""

    def state_arrays(self) -> dict[str, np.ndarray]:
        """Everything learned so far, as exact float64/int64 arrays (for checkpoints)."""

    def load_state_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        """Restore what :meth:`state_arrays` returned."""


class FixedLaw:
    """A controller that learns nothing: no forward model, no checkpoint state."""

    def trial_scope(self) -> AbstractContextManager:
        """Nothing to set up around a trial."""
        return nullcontext()

    def observe(self, y_next: np.ndarray, r_next: np.ndarray) -> None:
        """A fixed law does not learn."""

    def prediction_error(self) -> float | None:
        """No forward model."""
        return None

    def state_arrays(self) -> dict[str, np.ndarray]:
        """No learned state."""
        return {}

    def load_state_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        """No learned state."""


class OpenLoop(FixedLaw):
    """Open loop: command the CPG's next sample, ``u = phi_ref(t+1) / (0.25 pi)``.

    Args:
        k: number of hinges.
    """

    name = "open_loop"

    def __init__(self, k: int) -> None:
        self.k = int(k)

    def reset_trial(self) -> None:
        """Nothing to reset."""

    def command(self, y: np.ndarray, r_next: np.ndarray) -> np.ndarray:
        """Return ``r_next[:k]`` (the normalised next reference angle) clipped to [-1, 1],
        shape ``(k,)``, a new array: ``np.clip`` value for value (NaN stays NaN) without
        its Python-level dispatch, a few microseconds a control step."""
        return np.minimum(np.maximum(r_next[: self.k], -1.0), 1.0)
