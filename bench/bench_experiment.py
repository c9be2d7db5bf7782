"""Whole experiments: wall time with its breakdown, and the science check.

Run by hand on one core, torch limited to one thread:

    # spider imc_reservoir, 300 x 60 s, with the wall-time breakdown
    taskset -c 0 .venv/bin/python bench/bench_experiment.py
    # the overhead table: open loop, reservoir and vanilla IMC, 3 runs each, medians
    taskset -c 0 .venv/bin/python bench/bench_experiment.py \\
        --controller open_loop,imc_reservoir,imc_vanilla --repeat 3
    # science check: spider open_loop, 5 seeds, bo / bo standardised / random
    .venv/bin/python bench/bench_experiment.py --science --jobs 2

Each run prints, from that one run:

* the overhead factor: whole experiment / its own physics, where the physics is the
  time inside MuJoCo's calls (``mj_step``, ``mj_forward``, ``mj_resetData``,
  ``mj_setState``, ``mj_getState``, timed around each call);
* the parts: controller (``command`` + ``observe``, the records' ``wall_controller``),
  learner (``propose``, ``wall_learner``) and the remainder, everything else: the
  Python of the control loop (``Simulation.step`` around ``mj_step``, reading the
  state, the statistics), the CPG reference, checkpoints and records. The remainder is
  split into the control loop (``wall_physics`` less the MuJoCo time), the CPG
  reference, the checkpoints, and the rest (records, the generator, the timers).

``--root DIR`` imports ``robots`` and ``workers`` from another checkout (to time an
earlier version of the loop against this one with the same script).

Targets: one spider imc_reservoir experiment of 300 trials x 60 s in at most 150 s;
overhead factors of at most 1.10 (open loop), 1.20 (reservoir) and 1.35
(vanilla).
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor

MUJOCO_CALLS = ("mj_step", "mj_forward", "mj_resetData", "mj_setState", "mj_getState")


class _Timers:
    """Seconds spent inside the wrapped functions (installed for one experiment)."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}
        self._undo: list[tuple[object, str, object]] = []

    def wrap(self, owner: object, name: str, label: str) -> None:
        fn = getattr(owner, name)
        clock = time.perf_counter
        self.seconds.setdefault(label, 0.0)
        seconds = self.seconds

        def timed(*args, **kwargs):
            t0 = clock()
            try:
                return fn(*args, **kwargs)
            finally:
                seconds[label] += clock() - t0

        setattr(owner, name, timed)
        self._undo.append((owner, name, fn))

    def undo(self) -> None:
        for owner, name, fn in reversed(self._undo):
            setattr(owner, name, fn)
        self._undo.clear()


def one_experiment(args: tuple) -> dict:
    body, controller, learner, seed, trials, seconds, standardize = args[:7]
    import mujoco
    import torch

    import workers.experiment as experiment
    from workers.spec import ExperimentSpec

    torch.set_num_threads(1)
    spec = ExperimentSpec(body=body, controller=controller, learner=learner, seed=seed,
                          trials=trials, trial_seconds=seconds,
                          learner_options={"standardize": True} if standardize else {})
    timers = _Timers()
    for name in MUJOCO_CALLS:
        timers.wrap(mujoco, name, "mujoco")
    timers.wrap(experiment.CPGNetwork, "reference", "cpg_reference")
    timers.wrap(experiment.ExperimentContext, "save", "checkpoint")
    phys = ctrl = learn = 0.0
    best = -float("inf")
    curve = []
    ckpt_bytes = 0
    try:
        t0 = time.perf_counter()
        for rec in experiment.run_experiment(spec):
            phys += rec.wall_physics
            ctrl += rec.wall_controller
            learn += rec.wall_learner
            best = max(best, rec.fitness)
            curve.append(best)
            ckpt_bytes = len(rec.checkpoint)
        total = time.perf_counter() - t0
    finally:
        timers.undo()
    mj = timers.seconds["mujoco"]
    remainder = total - mj - ctrl - learn
    cpg, save = timers.seconds["cpg_reference"], timers.seconds["checkpoint"]
    return {"body": body, "controller": controller, "learner": learner,
            "standardize": standardize, "seed": seed, "trials": trials, "seconds": seconds,
            "wall_total": total, "wall_mujoco": mj, "wall_physics": phys,
            "wall_controller": ctrl, "wall_learner": learn, "wall_remainder": remainder,
            "remainder_loop": phys - mj, "remainder_cpg": cpg, "remainder_checkpoint": save,
            "remainder_rest": remainder - (phys - mj) - cpg - save,
            "overhead_factor": total / mj, "remainder_factor": remainder / mj,
            "loop_us_per_step": (phys - mj) / (trials * spec.control_steps) * 1e6,
            "remainder_us_per_step": remainder / (trials * spec.control_steps) * 1e6,
            "wall_other": total - phys - ctrl - learn,
            "best_fitness": best, "best_at_50": curve[min(49, len(curve) - 1)],
            "checkpoint_bytes": ckpt_bytes}


def warm_up() -> None:
    """One GP-UCB step on made-up data, so the first experiment timed does not pay for
    BoTorch's imports and first calls (a worker pays them once, at its warm-up)."""
    import numpy as np

    from workers.learners.bo import BOLearner

    rng = np.random.default_rng(0)
    BOLearner(18, 0).propose(61, rng.uniform(size=(60, 18)), rng.uniform(size=60))


def _table(results: list[dict]) -> None:
    cols = ("overhead_factor", "remainder_factor", "wall_total", "wall_mujoco",
            "wall_controller", "wall_learner", "wall_remainder", "remainder_loop",
            "remainder_cpg", "remainder_checkpoint", "remainder_rest",
            "remainder_us_per_step")
    print("# medians over runs (min-max); times in s")
    for controller in dict.fromkeys(r["controller"] for r in results):
        rows = [r for r in results if r["controller"] == controller]
        print(f"{controller} ({len(rows)} runs):")
        for c in cols:
            vals = [r[c] for r in rows]
            print(f"  {c:22s} {statistics.median(vals):9.4f}  ({min(vals):.4f}-{max(vals):.4f})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--body", default="spider")
    ap.add_argument("--controller", default="imc_reservoir",
                    help="one controller, or several separated by commas")
    ap.add_argument("--learner", default="bo")
    ap.add_argument("--standardize", action="store_true")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--trials", type=int, default=300)
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--repeat", type=int, default=1,
                    help="runs of each controller (interleaved); the table gives medians")
    ap.add_argument("--root", help="import robots and workers from this checkout")
    ap.add_argument("--science", action="store_true",
                    help="spider open_loop, seeds 0-4, bo / bo standardised / random")
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--json", help="write the results here as well")
    a = ap.parse_args()
    if a.root:
        sys.path.insert(0, a.root)
    import torch

    import workers

    print(f"# {platform.processor() or platform.machine()}, python {platform.python_version()}, "
          f"torch {torch.__version__}, {time.strftime('%Y-%m-%d %H:%M')}, "
          f"workers from {workers.__file__}")
    if not a.science:
        warm_up()
        results = []
        for _ in range(a.repeat):
            for controller in a.controller.split(","):
                r = one_experiment((a.body, controller, a.learner, a.seed, a.trials, a.seconds,
                                    a.standardize))
                print(json.dumps(r), flush=True)
                results.append(r)
        _table(results)
        if a.json:
            with open(a.json, "w") as f:
                json.dump(results if len(results) > 1 else results[0], f, indent=1)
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
