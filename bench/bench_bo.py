"""Wall time of one GP-UCB step (model build + acquisition search) at n = 300, d = 18.

Run by hand on one core, torch limited to one thread:
``taskset -c 1 .venv/bin/python bench/bench_bo.py [--stock]``.
``--stock`` also times BoTorch's ``optimize_acqf`` on the same model for comparison.
Target (issue 3): one step at most 100 ms at n = 300, d = 18.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time

import numpy as np
import torch

from workers.learners.bo import BOLearner, BOOptions

REPEATS = 10


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stock", action="store_true")
    a = ap.parse_args()
    torch.set_num_threads(1)
    print(f"# {platform.processor() or platform.machine()}, torch {torch.__version__}, "
          f"{time.strftime('%Y-%m-%d %H:%M')}, torch threads {torch.get_num_threads()}")
    d = 18
    rng = np.random.default_rng(0)
    for n in (50, 100, 200, 300):
        x = rng.uniform(size=(n, d))
        y = 5.0 * np.sin(3 * x).sum(1) + rng.normal(0, 0.5, n)
        for std in (False, True):
            learner = BOLearner(d, 0, BOOptions(standardize=std))
            learner.propose(n + 1, x, y)  # warm-up
            times = []
            for i in range(REPEATS):
                t0 = time.perf_counter()
                learner.propose(n + 2 + i, x, y)
                times.append(time.perf_counter() - t0)
            med = statistics.median(times) * 1e3
            print(f"n={n:3d} d={d} standardize={std!s:5s}: median {med:6.1f}"
                  f" ms, max {max(times)*1e3:6.1f} ms")
    if a.stock:
        from botorch.acquisition import UpperConfidenceBound
        from botorch.optim import optimize_acqf

        learner = BOLearner(d, 0)
        learner.propose(301, x, y)
        acq = UpperConfidenceBound(learner.last_search["model"], beta=9.0)
        bounds = torch.stack([torch.zeros(d), torch.ones(d)]).double()
        t0 = time.perf_counter()
        optimize_acqf(acq, bounds, q=1, num_restarts=10, raw_samples=512)
        print(f"stock optimize_acqf (10 restarts, 512 raw) at n=300: "
              f"{(time.perf_counter() - t0)*1e3:.0f} ms")


if __name__ == "__main__":
    main()
