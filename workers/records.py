"""What a worker yields: one record per trial, and what a retest returns."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any


@dataclass
class TrialRecord:
    """One finished trial.

    Attributes:
        number: trial number, 1-based.
        params: the CPG parameters in [0, 1]^d.
        fitness: F = |D_dir| D_dir - D_dev^2, m^2.
        d_dir: distance travelled in the target direction, m.
        d_dev: distance deviated from it, m.
        end_x: end position of the core, m.
        end_y: end position of the core, m.
        path_length: length of the core's path in the floor plane, m.
        tracking_error: mean over steps and hinges of |phi - phi_ref| / (0.25 pi).
        prediction_error: IMC forward model's mean |y_pred - y| (normalised), else None.
        saturation: share of commands with |u| > 0.99.
        wall_physics: seconds spent in MuJoCo (reset, steps, reading the state).
        wall_controller: seconds spent in the controller (commands and learning).
        wall_learner: seconds the learner took to propose ``params``.
        unstable: MuJoCo's bad-physics warnings during the trial (NaN, Inf or huge
            position, velocity or acceleration, each followed by MuJoCo resetting the
            state, or a NaN command; :attr:`robots.sim.Simulation.unstable`): 0 normally.
            The fitness of an unstable trial is still recorded; read it with this flag.
        checkpoint: the controller state after this trial (resume at ``number + 1``).
    """

    number: int
    params: list[float]
    fitness: float
    d_dir: float
    d_dev: float
    end_x: float
    end_y: float
    path_length: float
    tracking_error: float
    prediction_error: float | None
    saturation: float
    wall_physics: float
    wall_controller: float
    wall_learner: float
    unstable: int = 0
    checkpoint: bytes = field(default=b"", repr=False)

    def to_dict(self) -> dict[str, Any]:
        """All fields but the checkpoint, as plain JSON-able values."""
        d = asdict(self)
        d.pop("checkpoint")
        return d


@dataclass
class ReplayResult:
    """One replayed trial, optionally under actuator noise.

    Attributes:
        fitness: m^2.
        d_dir: m.
        d_dev: m.
        end_x: m.
        end_y: m.
        path_length: m.
        tracking_error: as in :class:`TrialRecord`.
        prediction_error: as in :class:`TrialRecord`.
        saturation: as in :class:`TrialRecord`.
        noise_sigma: the requested noise std.
        noise_seed: the noise generator's seed.
        applied_noise_std: std of (applied - commanded) over all steps and hinges
            (after clipping to [-1, 1]).
        applied_noise_mean: mean of the same differences.
        unstable: as in :class:`TrialRecord`.
    """

    fitness: float
    d_dir: float
    d_dev: float
    end_x: float
    end_y: float
    path_length: float
    tracking_error: float
    prediction_error: float | None
    saturation: float
    noise_sigma: float
    noise_seed: int
    applied_noise_std: float
    applied_noise_mean: float
    unstable: int = 0

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able values."""
        return asdict(self)
