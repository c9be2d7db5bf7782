"""One trial's control loop, and the directed-locomotion task that scores it.

The loop (:func:`run_trial`) only moves data: the controller commands, the simulation
holds the command for one control period and writes the hinge state back into the
controller's state buffer, the controller learns. What a trial measures is the task's
(:class:`DirectedLocomotionTask`, in the manner of a dm_control task): it is
initialised at the reset (which gives the trial's per-step logger), told about every
control step, and reduces what it logged into the trial's statistics at the end
(tracking error, saturation, the applied noise); the physics' own outcome
(:class:`robots.fitness.TrialOutcome`) comes from the simulation.

A control step allocates nothing: the state ``y`` is one buffer the simulation writes
into (the controller must copy what it keeps of it), and the task logs the commands,
the tracked angles and the applied commands into preallocated ``(steps, k)`` arrays
that it reduces once after the trial, in the order a running sum would have used.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from robots.fitness import TrialOutcome
from robots.modules import HINGE_MAX_SPEED, HINGE_RANGE
from robots.sim import Simulation
from workers.cpg import CPGNetwork
from workers.records import ControlStats, reads_outcome_and_control
from workers.spec import CONTROL_PERIOD

if TYPE_CHECKING:
    from workers.context import ExperimentContext

SATURATED = 0.99
"""A command with |u| above this counts as saturated."""


@reads_outcome_and_control
@dataclass
class TrialResult:
    """One trial before it becomes a record or a replay.

    Attributes:
        outcome: the simulation's outcome (fitness, distances, end, path length).
        control: the task's statistics.
        noise_std: std of (applied - commanded) over all steps and hinges.
        noise_mean: mean of the same differences.
        wall_physics: seconds in MuJoCo (reset, steps, reading the state, the outcome).
        wall_controller: seconds in the controller (commands, learning, ``on_step``).
    """

    outcome: TrialOutcome
    control: ControlStats
    noise_std: float
    noise_mean: float
    wall_physics: float
    wall_controller: float


class DirectedLocomotionTask:
    """The statistics of directed-locomotion trials of ``steps`` control periods of a
    body with ``k`` hinges (one task per experiment: its buffers are reused).

    ``y`` is the controller's normalised state ``[phi / (0.25 pi), phidot / 5.24]``;
    ``angles`` and ``speeds`` are views of its halves.
    """

    def __init__(self, steps: int, k: int) -> None:
        self.steps, self.k = steps, k
        self.y = np.zeros(2 * k)
        self.angles, self.speeds = self.y[:k], self.y[k:]
        self.commands = np.zeros((steps, k))
        self.tracked = np.zeros((steps, k))
        self.applied = np.zeros((steps, k))
        self._scratch = np.zeros((steps, k))
        self._reference = self._scratch
        self._sim: Simulation | None = None
        self._log_applied = False

    def initialize_episode(self, sim: Simulation, reference: np.ndarray,
                           noisy: bool) -> Callable[[int, np.ndarray], None]:
        """Start a trial (after ``sim``'s reset) that tracks ``reference`` ``(steps, k+)``
        (normalised angles; columns past ``k`` are ignored); ``noisy``: the applied
        commands differ from the commanded ones, so log them too.

        Returns:
            ``after_step(t, command)``, to call after control step ``t`` of this trial.
        """
        self._sim = sim
        self._reference = reference
        self._log_applied = noisy
        sim.read_hinges(self.angles, self.speeds, HINGE_RANGE, HINGE_MAX_SPEED)
        return self._log_step(sim.applied_command if noisy else None)

    def _log_step(self, applied_now: np.ndarray | None) -> Callable[[int, np.ndarray], None]:
        """One trial's ``after_step(t, command)``: logs control step ``t`` (the command,
        the angles now and, given ``applied_now``, the applied command) into the
        buffers it holds, so a step looks nothing up."""
        commands, tracked = self.commands, self.tracked
        angles, applied = self.angles, self.applied

        if applied_now is None:
            def after_step(t: int, command: np.ndarray) -> None:
                commands[t] = command
                tracked[t] = angles
        else:
            def after_step(t: int, command: np.ndarray) -> None:
                commands[t] = command
                tracked[t] = angles
                applied[t] = applied_now
        return after_step

    def control_stats(self, prediction_error: float | None) -> ControlStats:
        """Tracking error and saturation of the trial, the simulation's unstable count."""
        n = self.steps * self.k
        scratch = self._scratch
        # As sum_t |y_t - r_t|.sum(): per step numpy's sum over k, then in step order.
        diff = np.subtract(self.tracked, self._reference[:, :self.k], out=scratch)
        track = _running_sum(np.abs(diff, out=diff).sum(axis=1))
        sat = int(np.count_nonzero(np.abs(self.commands, out=scratch) > SATURATED))
        unstable = 0 if self._sim is None else int(self._sim.unstable)
        return ControlStats(tracking_error=track / n, prediction_error=prediction_error,
                            saturation=sat / n, unstable=unstable)

    def noise_stats(self) -> tuple[float, float]:
        """Std and mean of (applied - commanded) over the trial (0, 0 without noise)."""
        n = self.steps * self.k
        nsum = nsq = 0.0
        if self._log_applied:
            diff = np.subtract(self.applied, self.commands, out=self._scratch)
            nsum = _running_sum(diff.sum(axis=1))
            for row in diff:
                nsq += float(row @ row)
        mean = nsum / n
        return float(np.sqrt(max(nsq / n - mean * mean, 0.0))), mean


def _running_sum(values: np.ndarray) -> float:
    """``0.0 + v[0] + v[1] + ...`` left to right (what ``total += v`` in a loop gives)."""
    total = 0.0
    for v in values.tolist():
        total += v
    return total


def run_trial(
    ctx: ExperimentContext,
    params: np.ndarray,
    noise_sigma: float,
    noise_seed: int,
    on_step: Callable[[Simulation], None] | None = None,
) -> TrialResult:
    """Run one trial of ``ctx`` with its controller's current state (which then learns).

    Args:
        ctx: the experiment.
        params: ``(d,)`` CPG parameters in [0, 1].
        noise_sigma: actuator noise std on the normalised command.
        noise_seed: seed of the simulator's noise generator.
        on_step: called with the simulation after every control period (to render
            a gait); it must not change the simulation.

    Returns:
        The outcome and the trial's statistics.
    """
    steps = ctx.spec.control_steps
    cpg = CPGNetwork(ctx.k, ctx.pairs, params, dt=CONTROL_PERIOD, coupling=ctx.coupling,
                     integrator=ctx.integrator)
    ref = cpg.reference(steps).normalised[1:steps + 1]
    sim, ctrl, task = ctx.sim, ctx.controller, ctx.task(steps)
    y, angles, speeds = task.y, task.angles, task.speeds
    step, read = sim.step, sim.read_hinges
    command, observe = ctrl.command, ctrl.observe
    clock = time.perf_counter
    t_phys = t_ctrl = 0.0
    t0 = clock()
    sim.set_noise(noise_sigma, noise_seed)
    sim.reset()
    log = task.initialize_episode(sim, ref, noise_sigma > 0.0)
    t1 = clock()
    t_phys += t1 - t0
    ctrl.reset_trial()
    with ctrl.trial_scope():
        for t, r in enumerate(ref):
            t0 = clock()
            u = command(y, r)
            t1 = clock()
            step(u)
            read(angles, speeds, HINGE_RANGE, HINGE_MAX_SPEED)
            t2 = clock()
            if on_step is not None:
                on_step(sim)
            observe(y, r)
            t3 = clock()
            t_ctrl += (t1 - t0) + (t3 - t2)
            t_phys += t2 - t1
            log(t, u)
    t0 = clock()
    outcome = sim.outcome(ctx.spec.target_direction)
    t_phys += clock() - t0
    noise_std, noise_mean = task.noise_stats()
    return TrialResult(outcome=outcome, control=task.control_stats(ctrl.prediction_error()),
                       noise_std=noise_std, noise_mean=noise_mean,
                       wall_physics=t_phys, wall_controller=t_ctrl)
