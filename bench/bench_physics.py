"""Wall time of one 60 s trial per body under sinusoidal commands, and physics steps/s.

Run by hand on one core: ``taskset -c 0 .venv/bin/python bench/bench_physics.py``.
Target: at most 0.35 s per 60 s spider trial.

Each trial also times the ``mj_step`` calls inside it: ``loop/mj`` is the trial's time
over its MuJoCo time (what ``Simulation.step``'s own Python adds, and the loop here),
``py us`` that Python per control period.
"""

from __future__ import annotations

import platform
import statistics
import time

import mujoco
import numpy as np

from robots.body import builtin_body_names, load_body
from robots.sim import Simulation

TRIAL_SECONDS = 60.0
REPEATS = 5


class _MjStepTimer:
    """Seconds spent inside ``mujoco.mj_step`` while installed."""

    def __init__(self) -> None:
        self.seconds = 0.0
        self._real = mujoco.mj_step

    def __enter__(self) -> _MjStepTimer:
        real, clock = self._real, time.perf_counter

        def timed(*args):
            t0 = clock()
            real(*args)
            self.seconds += clock() - t0

        mujoco.mj_step = timed
        return self

    def __exit__(self, *exc: object) -> None:
        mujoco.mj_step = self._real


def trial_time(sim: Simulation) -> tuple[float, float]:
    """One trial's wall time and the part of it inside ``mj_step``, s."""
    periods = int(round(TRIAL_SECONDS / sim.control_period))
    phase = np.linspace(0.0, np.pi, sim.k)
    commands = [np.sin(2 * np.pi * 0.25 * n * sim.control_period + phase) for n in range(periods)]
    sim.reset()
    with _MjStepTimer() as mj:
        start = time.perf_counter()
        for u in commands:
            sim.step(u)
        wall = time.perf_counter() - start
    return wall, mj.seconds


def main() -> None:
    machine = platform.processor() or platform.machine()
    print(f"machine: {machine}, python {platform.python_version()}")
    print(f"{'body':8} {'hinges':>6} {'trial/s':>8} {'steps/s':>9} {'loop/mj':>8} {'py us':>6}")
    for name in builtin_body_names():
        sim = Simulation(load_body(name))
        runs = [trial_time(sim) for _ in range(REPEATS)]
        times = [wall for wall, _ in runs]
        best = min(times)
        steps = TRIAL_SECONDS / sim.physics.timestep
        periods = TRIAL_SECONDS / sim.control_period
        ratio = statistics.median(wall / mj for wall, mj in runs)
        py_us = statistics.median(wall - mj for wall, mj in runs) / periods * 1e6
        print(f"{name:8} {sim.k:>6} {statistics.median(times):>8.3f} {steps / best:>9.0f} "
              f"{ratio:>8.3f} {py_us:>6.1f}")


if __name__ == "__main__":
    main()
