"""CPU time of one GP-UCB step (model build + acquisition search) at n = 50..300, d = 18,
beside the MuJoCo time of one 60 s spider trial measured in the same run.

Run by hand on one core, torch and the BLAS limited to one thread:
``taskset -c 1 .venv/bin/python bench/bench_bo.py [--stock]``.
``--stock`` also times BoTorch's ``optimize_acqf`` on the same model for comparison.
Target: at n = 300 a step costs at most 0.15x of a spider trial's physics.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time

import numpy as np
import torch
from threadpoolctl import threadpool_limits

from workers.learners.bo import BOLearner, BOOptions

REPEATS = 10


def spider_physics_seconds() -> float:
    """CPU seconds inside ``mj_step`` of one 60 s spider trial (median of 3)."""
    from bench_physics import trial_time

    from robots.body import load_body
    from robots.sim import Simulation

    sim = Simulation(load_body("spider"))
    return statistics.median(trial_time(sim)[1] for _ in range(3))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stock", action="store_true")
    a = ap.parse_args()
    torch.set_num_threads(1)
    threadpool_limits(1, user_api="blas")
    print(f"# {platform.processor() or platform.machine()}, torch {torch.__version__}, "
          f"cpu capability {torch.backends.cpu.get_cpu_capability()}, "
          f"{time.strftime('%Y-%m-%d %H:%M')}, one thread")
    physics = spider_physics_seconds()
    print(f"spider 60 s trial: {physics * 1e3:.0f} ms inside mj_step")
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
                t0 = time.thread_time()
                learner.propose(n + 2 + i, x, y)
                times.append(time.thread_time() - t0)
            med = statistics.median(times)
            print(f"n={n:3d} d={d} standardize={std!s:5s}: median {med * 1e3:6.1f} ms "
                  f"({med / physics:.2f}x the spider trial's physics), "
                  f"max {max(times) * 1e3:6.1f} ms")
    if a.stock:
        from botorch.acquisition import UpperConfidenceBound
        from botorch.optim import optimize_acqf

        learner = BOLearner(d, 0)
        learner.propose(301, x, y)
        acq = UpperConfidenceBound(learner.last_search["posterior"].model, beta=9.0)
        bounds = torch.stack([torch.zeros(d), torch.ones(d)]).double()
        t0 = time.perf_counter()
        optimize_acqf(acq, bounds, q=1, num_restarts=10, raw_samples=512)
        print(f"stock optimize_acqf (10 restarts, 512 raw) at n=300: "
              f"{(time.perf_counter() - t0)*1e3:.0f} ms")


if __name__ == "__main__":
    main()
