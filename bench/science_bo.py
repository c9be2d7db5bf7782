"""Does BO find the maximum of its own acquisition on a real run?

Runs one BO experiment (default: spider, open loop, 150 trials of 60 s, seed 0) and, at
every GP-UCB step, compares the UCB of the learner's proposal with the best UCB a much
longer search finds (``workers.learners.acq_check``): 16,384 Sobol points, shells at ten
radii around the best 32 observed points, L-BFGS-B from the best 64. Prints the
shortfall per step (absolute and relative to the longer search's UCB), its median and
the share of steps within 0.5 %.

    .venv/bin/python bench/science_bo.py [--body spider] [--trials 150] [--seed 0]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from workers.experiment import ExperimentContext, run_experiment
from workers.learners.acq_check import acquisition_gap
from workers.spec import ExperimentSpec


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--body", default="spider")
    ap.add_argument("--controller", default="open_loop")
    ap.add_argument("--trials", type=int, default=150)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--every", type=int, default=1, help="check every n-th step")
    args = ap.parse_args()
    torch.set_num_threads(1)
    spec = ExperimentSpec(body=args.body, controller=args.controller, learner="bo",
                          seed=args.seed, trials=args.trials)
    t0 = time.time()
    records = list(run_experiment(spec))
    x = np.array([r.params for r in records])
    y = np.array([r.fitness for r in records])
    print(f"{args.body} {args.controller} seed {args.seed}: {len(records)} trials in "
          f"{time.time() - t0:.0f} s, best F {y.max():.3f} m^2")
    learner = ExperimentContext(spec).learner
    n_init = learner.options.n_init
    gaps = []
    for number in range(n_init + 1, args.trials + 1, args.every):
        mine, best = acquisition_gap(learner, number, x[: number - 1], y[: number - 1])
        gaps.append((number, best - mine, (best - mine) / abs(best)))
    rel = np.array([g[2] for g in gaps])
    absolute = np.array([g[1] for g in gaps])
    for number, a, r in gaps[:: max(1, len(gaps) // 10)]:
        print(f"  trial {number:4d}: short by {a:.4f} UCB ({r:.3%})")
    print(f"steps checked {len(gaps)}; shortfall median {np.median(absolute):.4f} UCB "
          f"({np.median(rel):.3%}), max {absolute.max():.4f} ({rel.max():.3%}); "
          f"within 0.5 %: {np.mean(rel <= 0.005):.1%} of steps")
    print(f"wall {time.time() - t0:.0f} s")


if __name__ == "__main__":
    main()
