"""Run one learning experiment as a stream of trial records, and replay a trial.

``run_experiment`` is a generator: the learner proposes CPG parameters, one trial of
``trial_seconds`` runs in MuJoCo under the chosen controller, and a
:class:`~workers.records.TrialRecord` (with the controller's checkpoint after the
trial) is yielded. Resuming from ``(history, checkpoint of the last record)`` yields
exactly the records an uninterrupted run would have yielded: the learner is a pure
function of the history and of per-trial random streams
(:mod:`workers.seeding`), the simulator resets bit for bit, and the checkpoint
carries the IMC parameters and Adam moments exactly.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from importlib import metadata
from typing import Any

import numpy as np
import torch

from robots.body import MAX_BODY_MODULES_CEILING, Body, load_body, parse_body_yaml
from robots.mjcf import mjcf_hash
from robots.modules import HINGE_MAX_SPEED, HINGE_RANGE
from robots.sim import Simulation
from workers import checkpoint as ckpt
from workers import seeding
from workers.controllers import Controller, is_imc, make_controller
from workers.cpg import CPGNetwork
from workers.learners import Learner, make_learner
from workers.records import ReplayResult, TrialRecord
from workers.spec import CONTROL_PERIOD, ExperimentSpec

CHECKPOINT_FORMAT = 1
HistoryItem = TrialRecord | tuple[Sequence[float], float] | Mapping[str, Any]


def load_spec_body(spec: ExperimentSpec) -> Body:
    """The spec's body: ``body_yaml`` text if given, else the builtin name or path.

    ``body_yaml`` is a stored body's (checked against the service's module cap when it
    was added), so it is held here only to :data:`MAX_BODY_MODULES_CEILING`.
    """
    if spec.body_yaml is not None:
        return parse_body_yaml(spec.body_yaml, default_name=spec.body or "custom",
                               max_modules=MAX_BODY_MODULES_CEILING)
    return load_body(spec.body)


@dataclass
class TrialResult:
    """Raw result of one trial (before it becomes a record)."""

    outcome: Any
    tracking_error: float
    prediction_error: float | None
    saturation: float
    wall_physics: float
    wall_controller: float
    noise_std: float
    noise_mean: float
    unstable: int = 0


class ExperimentContext:
    """The live objects of one experiment: body, simulation, controller, learner.

    Args:
        spec: a validated spec.
    """

    def __init__(self, spec: ExperimentSpec) -> None:
        self.spec = spec.validate()
        self.body = load_spec_body(spec)
        self.k = self.body.hinge_count
        self.pairs = list(self.body.neighbour_pairs)
        self.d = self.k + len(self.pairs)
        physics = spec.physics_params()
        self.sim = Simulation(self.body, control_period=CONTROL_PERIOD,
                              timestep=physics.timestep, physics=physics)
        self.controller: Controller = make_controller(
            spec.controller, self.k, spec.controller_options,
            seeding.generator(spec.seed, "imc_init"),
        )
        self.learner: Learner = make_learner(spec.learner, self.d, spec.seed,
                                             spec.learner_options)
        opts = spec.controller_options
        self.coupling = opts.get("coupling", "antisymmetric")
        self.integrator = opts.get("integrator", "heun")
        self._trial_buffers: _TrialBuffers | None = None

    # -- checkpoints --------------------------------------------------------------------
    def meta(self, after_trial: int) -> dict[str, Any]:
        """Checkpoint metadata: what it belongs to and the random-stream state."""
        return {
            "format": CHECKPOINT_FORMAT,
            "controller": self.spec.controller,
            "body": self.body.name,
            "k": self.k,
            "seed": self.spec.seed,
            "after_trial": after_trial,
            # Every stream is keyed by (seed, stream, trial): this is the whole RNG state.
            "rng": {"scheme": "seedsequence-v1", "seed": self.spec.seed,
                    "next_trial": after_trial + 1},
        }

    def save(self, after_trial: int) -> bytes:
        """The controller's state after ``after_trial`` as checkpoint bytes."""
        return ckpt.encode(self.meta(after_trial), self.controller.state_arrays())

    def load(self, data: bytes, expect_after: int | None = None) -> int:
        """Restore a checkpoint; returns the trial it was taken after.

        Raises:
            CheckpointError: it belongs to another controller, body or seed, or to
                another trial than ``expect_after``.
        """
        meta, arrays = ckpt.decode(data)
        for key in ("controller", "k", "seed"):
            mine = self.meta(0)[key]
            if meta.get(key) != mine:
                raise ckpt.CheckpointError(
                    f"checkpoint {key} is {meta.get(key)!r}, this experiment has {mine!r}"
                )
        after = int(meta["after_trial"])
        if expect_after is not None and after != expect_after:
            raise ckpt.CheckpointError(
                f"checkpoint was taken after trial {after}, history has {expect_after} trials"
            )
        self.controller.load_state_arrays(arrays)
        return after

    # -- one trial ------------------------------------------------------------------------
    def run_trial(
        self,
        params: np.ndarray,
        noise_sigma: float,
        noise_seed: int,
        on_step: Callable[[Simulation], None] | None = None,
    ) -> TrialResult:
        """Run one trial with the controller's current state (which then learns).

        A control step allocates nothing of its own: the state ``y`` is one buffer the
        simulation writes into (the controller must copy what it keeps of it), and the
        commands and tracked angles go into preallocated ``(steps, k)`` arrays that are
        reduced once after the trial, in the order a running sum would have used.

        Args:
            params: ``(d,)`` CPG parameters in [0, 1].
            noise_sigma: actuator noise std on the normalised command.
            noise_seed: seed of the simulator's noise generator.
            on_step: called with the simulation after every control period (to render
                a gait); it must not change the simulation.

        Returns:
            The outcome and the trial's statistics.
        """
        k = self.k
        steps = self.spec.control_steps
        cpg = CPGNetwork(k, self.pairs, params, dt=CONTROL_PERIOD, coupling=self.coupling,
                         integrator=self.integrator)
        ref = cpg.reference(steps).normalised
        sim, ctrl = self.sim, self.controller
        buf = self._buffers(steps)
        y, angles, speeds = buf.y, buf.angles, buf.speeds
        commands, tracked = buf.commands, buf.tracked
        noisy = noise_sigma > 0.0
        applied_log = buf.applied if noisy else None
        applied = sim.applied_command
        step, read = sim.step, sim.read_hinges
        command, observe = ctrl.command, ctrl.observe
        clock = time.perf_counter
        t_phys = t_ctrl = 0.0
        t0 = clock()
        sim.set_noise(noise_sigma, noise_seed)
        sim.reset()
        read(angles, speeds, HINGE_RANGE, HINGE_MAX_SPEED)
        t1 = clock()
        t_phys += t1 - t0
        ctrl.reset_trial()
        for t, r in enumerate(ref[1:steps + 1]):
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
            commands[t] = u
            tracked[t] = angles
            if applied_log is not None:
                applied_log[t] = applied
        t0 = clock()
        outcome = sim.outcome(self.spec.target_direction)
        t_phys += clock() - t0
        n = steps * k
        # As sum_t |y_t - r_t|.sum(): per step numpy's sum over k, then in step order.
        diff = np.subtract(tracked, ref[1:steps + 1, :k], out=buf.scratch)
        track = _running_sum(np.abs(diff, out=diff).sum(axis=1))
        sat = int(np.count_nonzero(np.abs(commands, out=buf.scratch) > 0.99))
        nsum = nsq = 0.0
        if applied_log is not None:
            diff = np.subtract(applied_log, commands, out=buf.scratch)
            nsum = _running_sum(diff.sum(axis=1))
            for row in diff:
                nsq += float(row @ row)
        mean = nsum / n
        return TrialResult(
            outcome=outcome,
            tracking_error=track / n,
            prediction_error=ctrl.prediction_error(),
            saturation=sat / n,
            wall_physics=t_phys,
            wall_controller=t_ctrl,
            noise_std=float(np.sqrt(max(nsq / n - mean * mean, 0.0))),
            noise_mean=mean,
            unstable=int(sim.unstable),
        )

    def _buffers(self, steps: int) -> _TrialBuffers:
        if self._trial_buffers is None or len(self._trial_buffers.commands) != steps:
            self._trial_buffers = _TrialBuffers(steps, self.k)
        return self._trial_buffers


class _TrialBuffers:
    """The arrays one trial's control loop writes into (one set per experiment).

    ``y`` is the controller's normalised state ``[phi / (0.25 pi), phidot / 5.24]``;
    ``angles`` and ``speeds`` are views of its halves.
    """

    def __init__(self, steps: int, k: int) -> None:
        self.y = np.zeros(2 * k)
        self.angles, self.speeds = self.y[:k], self.y[k:]
        self.commands = np.zeros((steps, k))
        self.tracked = np.zeros((steps, k))
        self.applied = np.zeros((steps, k))
        self.scratch = np.zeros((steps, k))


def _running_sum(values: np.ndarray) -> float:
    """``0.0 + v[0] + v[1] + ...`` left to right (what ``total += v`` in a loop gives)."""
    total = 0.0
    for v in values.tolist():
        total += v
    return total


@contextlib.contextmanager
def _torch_threads(n: int) -> Iterator[None]:
    """Run torch with ``n`` threads inside the block (reductions then do not depend on
    the host's core count, which keeps resumed runs bit-identical across machines)."""
    before = torch.get_num_threads()
    if before != n:
        torch.set_num_threads(n)
    try:
        yield
    finally:
        if before != n:
            torch.set_num_threads(before)


def describe(spec: ExperimentSpec) -> dict[str, Any]:
    """Provenance of an experiment: body facts, MJCF hash and package versions.

    Args:
        spec: the experiment (validated here).

    Returns:
        JSON-able ``{body, hinges, neighbour_pairs, cpg_parameters, servo, mjcf_sha256,
        control_steps, versions: {mujoco, torch, botorch, gpytorch, numpy, scipy}}``;
        the MJCF hash covers the servo model.
    """
    spec.validate()
    body = load_spec_body(spec)
    versions = {}
    for pkg in ("mujoco", "torch", "botorch", "gpytorch", "numpy", "scipy"):
        try:
            versions[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            versions[pkg] = None
    return {
        "body": body.name,
        "hinges": body.hinge_count,
        "neighbour_pairs": [list(p) for p in body.neighbour_pairs],
        "cpg_parameters": body.weight_count,
        "servo": {"model": spec.servo, "options": dict(spec.servo_options)},
        "mjcf_sha256": mjcf_hash(body, spec.physics_params()),
        "control_steps": spec.control_steps,
        "versions": versions,
    }


def _history_arrays(history: Sequence[HistoryItem], d: int) -> tuple[list, list]:
    xs: list[np.ndarray] = []
    ys: list[float] = []
    for i, item in enumerate(history):
        if isinstance(item, TrialRecord):
            p, f = item.params, item.fitness
        elif isinstance(item, Mapping):
            p, f = item["params"], item["fitness"]
        else:
            p, f = item
        arr = np.asarray(p, dtype=np.float64)
        if arr.shape != (d,):
            raise ValueError(f"history[{i}] has {arr.size} parameters, the body needs {d}")
        xs.append(arr)
        ys.append(float("nan") if f is None else float(f))  # a lost fitness: the worst
    return xs, ys


def run_experiment(
    spec: ExperimentSpec,
    history: Sequence[HistoryItem] = (),
    checkpoint: bytes | None = None,
) -> Iterator[TrialRecord]:
    """Run (or resume) an experiment, one record per trial.

    The spec, history and checkpoint are checked before the first trial runs (this
    function raises at call time; the returned iterator does the work).

    Args:
        spec: the experiment.
        history: trials done so far (records, ``(params, fitness)`` pairs or mappings
            with ``params`` and ``fitness``), numbers ``1..len(history)``. A fitness of
            None or NaN counts as the worst fitness seen.
        checkpoint: the checkpoint of the last record of ``history`` (required for IMC
            controllers when ``history`` is not empty).

    Returns:
        An iterator over records ``len(history) + 1 .. spec.trials``.

    Raises:
        ValueError: bad spec, history longer than ``trials``, or a missing or
            mismatched checkpoint.
    """
    ctx = ExperimentContext(spec)
    xs, ys = _history_arrays(history, ctx.d)
    if len(xs) > spec.trials:
        raise ValueError(f"history has {len(xs)} trials, more than trials={spec.trials}")
    if checkpoint is not None:
        ctx.load(checkpoint, expect_after=len(xs))
    elif xs and is_imc(spec.controller):
        raise ValueError(f"resuming {spec.controller} after {len(xs)} trials needs a checkpoint")
    return _generate(ctx, xs, ys)


def _generate(ctx: ExperimentContext, xs: list, ys: list) -> Iterator[TrialRecord]:
    spec = ctx.spec
    for number in range(len(xs) + 1, spec.trials + 1):
        t0 = time.perf_counter()
        x = np.array(xs).reshape(len(xs), ctx.d)
        with _torch_threads(1):
            params = ctx.learner.propose(number, x, np.array(ys, dtype=np.float64))
        wall_learner = time.perf_counter() - t0
        res = ctx.run_trial(params, spec.noise_sigma,
                            seeding.int_seed(spec.seed, "noise", number))
        o = res.outcome
        record = TrialRecord(
            number=number,
            params=[float(v) for v in params],
            fitness=float(o.fitness),
            d_dir=float(o.d_dir),
            d_dev=float(o.d_dev),
            end_x=float(o.end_x),
            end_y=float(o.end_y),
            path_length=float(o.path_length),
            tracking_error=res.tracking_error,
            prediction_error=res.prediction_error,
            saturation=res.saturation,
            wall_physics=res.wall_physics,
            wall_controller=res.wall_controller,
            wall_learner=wall_learner,
            unstable=res.unstable,
            checkpoint=ctx.save(number),
        )
        xs.append(np.asarray(record.params))
        ys.append(record.fitness)
        yield record


def replay_trial(
    spec: ExperimentSpec,
    params: Sequence[float],
    checkpoint_before: bytes | None,
    noise_sigma: float,
    noise_seed: int,
    on_step: Callable[[Simulation], None] | None = None,
) -> ReplayResult:
    """Replay one recorded trial, optionally with actuator noise (the retest).

    The controller starts from ``checkpoint_before`` (the previous record's checkpoint;
    ``None`` = the initial state from the seed, i.e. before trial 1) and adapts during
    the replay exactly as it did in the original trial. With ``noise_sigma = 0`` and
    a noiseless original the recorded fitness is reproduced exactly.

    Args:
        spec: the experiment the trial belongs to.
        params: ``(d,)`` the trial's CPG parameters.
        checkpoint_before: controller state before the trial, or None.
        noise_sigma: std of the Gaussian noise on each normalised command, fresh each
            control update.
        noise_seed: seed of that noise.
        on_step: called with the simulation after every control period (a gait video).

    Returns:
        The replay's outcome and the noise actually applied.
    """
    if not np.isfinite(noise_sigma) or noise_sigma < 0:
        raise ValueError(f"noise_sigma must be >= 0, got {noise_sigma}")
    ctx = ExperimentContext(spec)
    if checkpoint_before is not None:
        ctx.load(checkpoint_before)
    p = np.asarray(params, dtype=np.float64)
    if p.shape != (ctx.d,):
        raise ValueError(f"params has {p.size} values, the body needs {ctx.d}")
    res = ctx.run_trial(p, float(noise_sigma), int(noise_seed), on_step)
    o = res.outcome
    return ReplayResult(
        fitness=float(o.fitness), d_dir=float(o.d_dir), d_dev=float(o.d_dev),
        end_x=float(o.end_x), end_y=float(o.end_y), path_length=float(o.path_length),
        tracking_error=res.tracking_error, prediction_error=res.prediction_error,
        saturation=res.saturation, noise_sigma=float(noise_sigma),
        noise_seed=int(noise_seed), applied_noise_std=res.noise_std,
        applied_noise_mean=res.noise_mean, unstable=res.unstable,
    )
