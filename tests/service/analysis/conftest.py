"""Small, seeded grids shared by the analysis tests."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pandas as pd
import pytest

from service.analysis.rows import TRIAL_COLUMNS

CONTROLLERS = ("open_loop", "imc_vanilla", "imc_reservoir")


def build_grid(
    bodies: tuple[str, ...] = ("spider", "gecko", "snake"),
    controllers: tuple[str, ...] = CONTROLLERS,
    runs: int = 5,
    trials: int = 8,
    seed: int = 7,
) -> pd.DataFrame:
    """A grid whose controllers differ in mean fitness, so tests have something to find."""
    rng = np.random.default_rng(seed)
    rows = []
    eid = 0
    for body in bodies:
        for k, controller in enumerate(controllers):
            for run in range(runs):
                eid += 1
                fitness = rng.gamma(2.0, 0.2 + 0.15 * k, trials)
                rows += [
                    (f"e{eid}", body, controller, "bo", run, n + 1, float(fitness[n]))
                    for n in range(trials)
                ]
    return pd.DataFrame(rows, columns=TRIAL_COLUMNS)


def build_retest(
    bodies: tuple[str, ...] = ("spider", "gecko", "snake"),
    controllers: tuple[str, ...] = ("open_loop", "imc_reservoir"),
    runs: int = 6,
    seed: int = 11,
) -> list[dict]:
    """Retest rows where open-loop loses more fitness under noise than IMC reservoir."""
    rng = np.random.default_rng(seed)
    rows = []
    for body in bodies:
        for k, controller in enumerate(controllers):
            for run in range(runs):
                fit = float(rng.uniform(0.5, 2.0))
                d_dir = float(rng.uniform(0.5, 1.5))
                d_dev = float(rng.uniform(0.0, 0.3))
                rows.append(
                    {
                        "experiment_id": f"{body}-{controller}-{run}",
                        "body": body,
                        "controller": controller,
                        "learner": "bo",
                        "run": run,
                        "original_fitness": fit,
                        "original_d_dir": d_dir,
                        "original_d_dev": d_dev,
                        "noisy_fitness": fit - float(rng.gamma(2.0, 0.3 / (1 + 3 * k))),
                        "noisy_d_dir": d_dir - float(rng.uniform(0.0, 0.2)),
                        "noisy_d_dev": d_dev + float(rng.uniform(0.0, 0.2)),
                    }
                )
    return rows


@pytest.fixture
def grid() -> Callable[..., pd.DataFrame]:
    return build_grid


@pytest.fixture
def retest_rows() -> Callable[..., list[dict]]:
    return build_retest
