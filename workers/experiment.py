"""Run one learning experiment as a stream of trial records, and replay a trial.

``run_experiment`` is a generator: the learner proposes CPG parameters, one trial of
``trial_seconds`` runs in MuJoCo under the chosen controller
(:func:`workers.task.run_trial`), and a :class:`~workers.records.TrialRecord` (with
the controller's checkpoint after the trial) is yielded. Resuming from ``(history,
checkpoint of the last record)`` yields exactly the records an uninterrupted run would
have yielded: the learner is a pure function of the history and of per-trial random
streams (:mod:`workers.seeding`), the simulator resets bit for bit, and the checkpoint
carries the IMC parameters and Adam moments exactly.

The experiment's live objects and checkpoints are :mod:`workers.context`'s, the trial
loop and its statistics :mod:`workers.task`'s, provenance :mod:`workers.provenance`'s;
the names below re-export them for existing callers.
"""

from __future__ import annotations

import contextlib
import functools
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from typing import Any

import numpy as np
import torch
from threadpoolctl import ThreadpoolController

from robots.sim import Simulation
from workers import seeding
from workers.context import CHECKPOINT_FORMAT, ExperimentContext, load_spec_body
from workers.controllers import is_imc
from workers.cpg import CPGNetwork
from workers.provenance import describe
from workers.records import ReplayResult, TrialRecord
from workers.spec import ExperimentSpec
from workers.task import TrialResult

__all__ = [
    "CHECKPOINT_FORMAT", "CPGNetwork", "ExperimentContext", "HistoryItem", "TrialResult",
    "describe", "load_spec_body", "replay", "replay_trial", "run_experiment",
]

HistoryItem = TrialRecord | tuple[Sequence[float], float] | Mapping[str, Any]


@functools.cache
def _blas_pools() -> ThreadpoolController:
    """The BLAS libraries loaded (numpy's and SciPy's OpenBLAS), found once: scanning
    them costs about a millisecond, setting their thread count microseconds."""
    return ThreadpoolController()


@contextlib.contextmanager
def _one_thread() -> Iterator[None]:
    """Run torch and the BLAS under numpy and SciPy on one thread inside the block.

    Reductions then do not depend on the host's core count, which keeps resumed runs
    bit-identical across machines; and a worker shares its core with no helper thread
    (with OpenBLAS's default of one thread per core a BO step took twice the CPU).
    """
    before = torch.get_num_threads()
    if before != 1:
        torch.set_num_threads(1)
    try:
        with _blas_pools().limit(limits=1, user_api="blas"):
            yield
    finally:
        if before != 1:
            torch.set_num_threads(before)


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
        with _one_thread():
            params = ctx.learner.propose(number, x, np.array(ys, dtype=np.float64))
        wall_learner = time.perf_counter() - t0
        res = ctx.run_trial(params, spec.noise_sigma,
                            seeding.int_seed(spec.seed, "noise", number))
        record = TrialRecord(
            number=number,
            params=[float(v) for v in params],
            outcome=res.outcome,
            control=res.control,
            wall_physics=res.wall_physics,
            wall_controller=res.wall_controller,
            wall_learner=wall_learner,
            checkpoint=ctx.save(number),
        )
        xs.append(np.asarray(record.params))
        ys.append(record.fitness)
        yield record


def replay(
    ctx: ExperimentContext,
    params: Sequence[float],
    noise_sigma: float,
    noise_seed: int,
    on_step: Callable[[Simulation], None] | None = None,
) -> ReplayResult:
    """Replay one trial with ``ctx``'s controller in its current state (the state
    before the trial), optionally with actuator noise; the controller adapts during
    the replay exactly as it did in the original trial.

    Args:
        ctx: the experiment, its controller in the state before the trial.
        params: ``(d,)`` the trial's CPG parameters.
        noise_sigma: std of the Gaussian noise on each normalised command, fresh each
            control update.
        noise_seed: seed of that noise.
        on_step: called with the simulation after every control period (a gait video
            grabs its frames there); it must not change the simulation.

    Returns:
        The replay's outcome and control statistics, and the noise actually applied.
    """
    if not np.isfinite(noise_sigma) or noise_sigma < 0:
        raise ValueError(f"noise_sigma must be >= 0, got {noise_sigma}")
    p = np.asarray(params, dtype=np.float64)
    if p.shape != (ctx.d,):
        raise ValueError(f"params has {p.size} values, the body needs {ctx.d}")
    res = ctx.run_trial(p, float(noise_sigma), int(noise_seed), on_step)
    return ReplayResult(outcome=res.outcome, control=res.control,
                        noise_sigma=float(noise_sigma), noise_seed=int(noise_seed),
                        applied_noise_std=res.noise_std, applied_noise_mean=res.noise_mean)


def replay_trial(
    spec: ExperimentSpec,
    params: Sequence[float],
    checkpoint_before: bytes | None,
    noise_sigma: float,
    noise_seed: int,
    on_step: Callable[[Simulation], None] | None = None,
) -> ReplayResult:
    """Replay one recorded trial (the retest): :func:`replay` in a new context.

    The controller starts from ``checkpoint_before`` (the previous record's checkpoint;
    ``None`` = the initial state from the seed, i.e. before trial 1). With
    ``noise_sigma = 0`` and a noiseless original the recorded fitness is reproduced
    exactly.
    """
    if not np.isfinite(noise_sigma) or noise_sigma < 0:
        raise ValueError(f"noise_sigma must be >= 0, got {noise_sigma}")
    ctx = ExperimentContext(spec)
    if checkpoint_before is not None:
        ctx.load(checkpoint_before)
    return replay(ctx, params, noise_sigma, noise_seed, on_step)
