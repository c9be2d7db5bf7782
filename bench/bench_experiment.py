"""Whole experiments: wall time with its breakdown, and the science check.

Run by hand on one core, torch limited to one thread:

    # spider imc_reservoir, 300 x 60 s, with the wall-time breakdown
    taskset -c 0 .venv/bin/python bench/bench_experiment.py
    # science check: spider open_loop, 5 seeds, bo / bo standardised / random
    .venv/bin/python bench/bench_experiment.py --science --jobs 2

Target (issue 3): one spider imc_reservoir experiment of 300 trials x 60 s in at most 150 s.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time
from concurrent.futures import ProcessPoolExecutor

import torch

from workers.experiment import run_experiment
from workers.spec import ExperimentSpec


def one_experiment(args: tuple) -> dict:
    body, controller, learner, seed, trials, seconds, standardize = args
    torch.set_num_threads(1)
    spec = ExperimentSpec(body=body, controller=controller, learner=learner, seed=seed,
                          trials=trials, trial_seconds=seconds,
                          learner_options={"standardize": True} if standardize else {})
    t0 = time.perf_counter()
    phys = ctrl = learn = 0.0
    best = -float("inf")
    curve = []
    ckpt_bytes = 0
    for rec in run_experiment(spec):
        phys += rec.wall_physics
        ctrl += rec.wall_controller
        learn += rec.wall_learner
        best = max(best, rec.fitness)
        curve.append(best)
        ckpt_bytes = len(rec.checkpoint)
    total = time.perf_counter() - t0
    return {"body": body, "controller": controller, "learner": learner,
            "standardize": standardize, "seed": seed, "trials": trials, "seconds": seconds,
            "wall_total": total, "wall_physics": phys, "wall_controller": ctrl,
            "wall_learner": learn, "wall_other": total - phys - ctrl - learn,
            "best_fitness": best, "best_at_50": curve[min(49, len(curve) - 1)],
            "checkpoint_bytes": ckpt_bytes}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--body", default="spider")
    ap.add_argument("--controller", default="imc_reservoir")
    ap.add_argument("--learner", default="bo")
    ap.add_argument("--standardize", action="store_true")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--trials", type=int, default=300)
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--science", action="store_true",
                    help="spider open_loop, seeds 0-4, bo / bo standardised / random")
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--json", help="write the results here as well")
    a = ap.parse_args()
    print(f"# {platform.processor() or platform.machine()}, python {platform.python_version()}, "
          f"torch {torch.__version__}, {time.strftime('%Y-%m-%d %H:%M')}")
    if not a.science:
        r = one_experiment((a.body, a.controller, a.learner, a.seed, a.trials, a.seconds,
                            a.standardize))
        print(json.dumps(r, indent=1))
        if a.json:
            with open(a.json, "w") as f:
                json.dump(r, f, indent=1)
        return
    jobs = [("spider", "open_loop", learner, seed, a.trials, a.seconds, std)
            for learner, std in (("bo", False), ("bo", True), ("random", False))
            for seed in range(a.seeds)]
    with ProcessPoolExecutor(a.jobs) as pool:
        results = list(pool.map(one_experiment, jobs))
    for label, pick in (("bo", lambda r: r["learner"] == "bo" and not r["standardize"]),
                        ("bo standardised", lambda r: r["learner"] == "bo" and r["standardize"]),
                        ("random", lambda r: r["learner"] == "random")):
        best = [r["best_fitness"] for r in results if pick(r)]
        print(f"{label:16s} best F after {a.trials}: mean {statistics.mean(best):.3f} "
              f"sd {statistics.pstdev(best):.3f}  per seed {[round(b, 3) for b in best]}")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(results, f, indent=1)


if __name__ == "__main__":
    main()
