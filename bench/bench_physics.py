"""Wall time of one 60 s trial per body under sinusoidal commands, and physics steps/s.

Run by hand on one core: ``taskset -c 0 .venv/bin/python bench/bench_physics.py``.
Target (issue 2): at most 0.35 s per 60 s spider trial.
"""

from __future__ import annotations

import platform
import statistics
import time

import numpy as np

from robots.body import builtin_body_names, load_body
from robots.sim import Simulation

TRIAL_SECONDS = 60.0
REPEATS = 5


def trial_time(sim: Simulation) -> float:
    periods = int(round(TRIAL_SECONDS / sim.control_period))
    phase = np.linspace(0.0, np.pi, sim.k)
    commands = [np.sin(2 * np.pi * 0.25 * n * sim.control_period + phase) for n in range(periods)]
    sim.reset()
    start = time.perf_counter()
    for u in commands:
        sim.step(u)
    return time.perf_counter() - start


def main() -> None:
    machine = platform.processor() or platform.machine()
    print(f"machine: {machine}, python {platform.python_version()}")
    print(f"{'body':8} {'hinges':>6} {'trial/s':>8} {'steps/s':>9}")
    for name in builtin_body_names():
        sim = Simulation(load_body(name))
        times = [trial_time(sim) for _ in range(REPEATS)]
        best = min(times)
        steps = TRIAL_SECONDS / sim.physics.timestep
        print(f"{name:8} {sim.k:>6} {statistics.median(times):>8.3f} {steps / best:>9.0f}")


if __name__ == "__main__":
    main()
