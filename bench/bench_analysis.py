"""Time the grid analysis on a synthetic full-size grid (the thesis' 6 x 3 x 10 x 300).

54,000 trial rows (seeded), 180 retest rows. Times the curves and the end-value
statistics (target: at most 1 s each), plus the retest analysis, the JSON encoding of
the results, the figures and the report, as the median (and min) of --repeat runs.

    .venv/bin/python bench/bench_analysis.py [--repeat 5]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from service.analysis import (  # noqa: E402
    TrialRow,
    curves_figure,
    end_value_stats,
    end_values_figure,
    learning_curves,
    report_html,
    retest_analysis,
    retest_figure,
)
from service.analysis.rows import TRIAL_COLUMNS  # noqa: E402

BODIES = ("spider", "gecko", "snake", "babya", "babyb", "6677")
CONTROLLERS = ("open_loop", "imc_vanilla", "imc_reservoir")
RUNS, TRIALS = 10, 300


def synthetic_grid(seed: int = 2026) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Trial rows with noisy, slowly improving fitness, and retest rows of the best trials."""
    rng = np.random.default_rng(seed)
    n_exp = len(BODIES) * len(CONTROLLERS) * RUNS
    keys = [(b, c, r) for b in BODIES for c in CONTROLLERS for r in range(RUNS)]
    scale = np.array([0.2 + 0.1 * CONTROLLERS.index(c) for _, c, _ in keys])[:, None]
    trend = np.linspace(0.5, 1.5, TRIALS)[None, :]
    fitness = rng.gamma(2.0, 1.0, (n_exp, TRIALS)) * scale * trend
    trials = pd.DataFrame(
        {
            "experiment_id": np.repeat(np.arange(1, n_exp + 1), TRIALS),
            "body": np.repeat([k[0] for k in keys], TRIALS),
            "controller": np.repeat([k[1] for k in keys], TRIALS),
            "learner": "bo",
            "run": np.repeat([k[2] for k in keys], TRIALS),
            "number": np.tile(np.arange(1, TRIALS + 1), n_exp),
            "fitness": fitness.ravel(),
        },
        columns=TRIAL_COLUMNS,
    )
    best = fitness.max(axis=1)
    retest = pd.DataFrame(
        {
            "experiment_id": np.arange(1, n_exp + 1),
            "body": [k[0] for k in keys],
            "controller": [k[1] for k in keys],
            "learner": "bo",
            "run": [k[2] for k in keys],
            "original_fitness": best,
            "original_d_dir": np.sqrt(best),
            "original_d_dev": rng.uniform(0.0, 0.2, n_exp),
            "noisy_fitness": best - rng.gamma(2.0, 0.1, n_exp),
            "noisy_d_dir": np.sqrt(best) - rng.uniform(0.0, 0.2, n_exp),
            "noisy_d_dev": rng.uniform(0.1, 0.4, n_exp),
        }
    )
    return trials, retest


def timed(fn: Callable[[], object], repeat: int) -> tuple[float, float]:
    """(median, min) wall time in seconds of ``repeat`` calls, after one warm-up call."""
    fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()

    trials, retest = synthetic_grid()
    row_objects = [TrialRow(*t) for t in trials.itertuples(index=False, name=None)]
    curves = learning_curves(trials, TRIALS)
    stats = end_value_stats(trials, TRIALS)
    rt = retest_analysis(retest)
    print(f"grid: {len(trials):,} trial rows, {len(retest)} retest rows, repeat={args.repeat}")

    cases: list[tuple[str, Callable[[], object]]] = [
        ("curves, best-so-far (DataFrame in)", lambda: learning_curves(trials, TRIALS)),
        ("curves, raw (DataFrame in)", lambda: learning_curves(trials, TRIALS, kind="raw")),
        ("curves, best-so-far (54,000 TrialRow in)", lambda: learning_curves(row_objects, TRIALS)),
        (
            "curves to JSON (to_dict + json.dumps)",
            lambda: json.dumps(curves.to_dict(), allow_nan=False),
        ),
        ("end-value stats (DataFrame in)", lambda: end_value_stats(trials, TRIALS)),
        ("end-value stats (54,000 TrialRow in)", lambda: end_value_stats(row_objects, TRIALS)),
        ("end-value stats to JSON", lambda: json.dumps(stats.to_dict(), allow_nan=False)),
        ("retest analysis (180 rows)", lambda: retest_analysis(retest)),
        ("figure: curves, PNG", lambda: curves_figure(curves, "png")),
        ("figure: end values, PNG", lambda: end_values_figure(stats, "png")),
        ("figure: retest, PNG", lambda: retest_figure(rt, "png")),
        ("figure: curves, SVG", lambda: curves_figure(curves, "svg")),
        ("report, HTML", lambda: report_html(stats, rt, {"curves": "c.png"}, curves=curves)),
    ]
    print(f"| {'step':<42} | median (s) | min (s) |")
    print(f"|{'-' * 44}|-----------:|--------:|")
    for name, fn in cases:
        median, best = timed(fn, args.repeat)
        print(f"| {name:<42} | {median:10.3f} | {best:7.3f} |")


if __name__ == "__main__":
    main()
