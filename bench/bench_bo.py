"""Time of one GP-UCB step (model + acquisition search) at d = 18, n = 50, 150, 300,
split into fit, candidates, sweep and refinement, against one spider physics trial.

Run by hand on one core, torch limited to one thread:
``OPENBLAS_NUM_THREADS=1 taskset -c 1 .venv/bin/python bench/bench_bo.py [--repeats 15]
[--stock] [--refine-steps 20] [--gaps 20 50]``.

Every repeat times one 60 s spider trial (the physics alone, sinusoidal commands, as in
``bench/bench_physics.py``) and then one step per problem, so each step is divided by
the physics of its own repeat, both in CPU time of the calling thread (torch and BLAS
run single-threaded here), which a busy machine distorts far less than wall time; the
wall-clock ratio is printed too. Printed: medians over the repeats. ``--stock`` also
times BoTorch's ``optimize_acqf`` on the last model. ``--gaps`` prints, instead, how far
each problem's proposal falls short of ``acq_check``'s long search at each number of
refinement iterations. Target: a step at most 0.15x of a spider physics trial at
n = 300."""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

import numpy as np
import torch

from robots.body import load_body
from robots.sim import Simulation
from workers.learners.acq_check import acquisition_gap
from workers.learners.bo import BOLearner, BOOptions
from workers.learners.ucb import CholeskyUCB

TRIAL_SECONDS = 60.0
D = 18
SIZES = (50, 150, 300)
PARTS = ("fit", "candidates", "sweep", "refine")


def physics_trial(sim: Simulation) -> tuple[float, float]:
    """``(wall, CPU)`` seconds of one 60 s trial's physics under sinusoidal commands."""
    periods = int(round(TRIAL_SECONDS / sim.control_period))
    phase = np.linspace(0.0, np.pi, sim.k)
    commands = [np.sin(2 * np.pi * 0.25 * n * sim.control_period + phase) for n in range(periods)]
    sim.reset()
    start, cpu = time.perf_counter(), time.thread_time()
    for u in commands:
        sim.step(u)
    return time.perf_counter() - start, time.thread_time() - cpu


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def problems() -> list[tuple[str, int, np.ndarray, np.ndarray]]:
    """Three shapes of fitness per n: a smooth sum (fitness far above the prior's
    3 sigma), an 18-D bump of height 8 (the thesis' scale) and pure noise (flat)."""
    rng = np.random.default_rng(0)
    out = []
    for n in SIZES:
        x = rng.uniform(size=(n, D))
        out.append(("smooth", n, x, 5.0 * np.sin(3 * x).sum(1) + rng.normal(0, 0.5, n)))
        centre = rng.uniform(size=D)
        bump = 8.0 * np.exp(-np.sum((x - centre) ** 2, axis=1) / 0.5)
        out.append(("bump", n, x, bump + rng.normal(0, 0.3, n)))
        out.append(("flat", n, x, rng.normal(0, 0.3, n)))
    return out


def gaps(steps: list[int]) -> None:
    """Shortfall of the proposal's UCB from the long search's (``acq_check``) on every
    problem, for each number of refinement iterations (the same candidates and starts;
    the long search runs once per problem)."""
    print(f"{'problem':7} {'n':>4} {'std':5} " + " ".join(f"{f'gap@{s}':>10}" for s in steps))
    worst = dict.fromkeys(steps, 0.0)
    for name, n, x, y in problems():
        for std in (False, True):
            mine, best = {}, -np.inf
            for s in steps:
                learner = BOLearner(D, 0, BOOptions(standardize=std, refine_steps=s))
                if best == -np.inf:
                    mine[s], best = acquisition_gap(learner, n + 1, x, y)
                else:
                    z = torch.from_numpy(learner.propose(n + 1, x, y)).reshape(1, -1)
                    model = learner.last_search["model"]
                    mine[s] = float(CholeskyUCB(model, learner.options.beta).batch(z)[0])
            best = max(best, *mine.values())
            rel = {s: (best - v) / abs(best) for s, v in mine.items()}
            for s in steps:
                worst[s] = max(worst[s], rel[s])
            print(f"{name:7} {n:4d} {std!s:5} " + " ".join(f"{rel[s]:10.4%}" for s in steps),
                  flush=True)
    print("worst " + ", ".join(f"refine_steps {s}: {w:.4%}" for s, w in worst.items()))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--stock", action="store_true")
    ap.add_argument("--refine-steps", type=int, default=BOOptions.refine_steps,
                    help="L-BFGS-B iterations (default: the learner's)")
    ap.add_argument("--gaps", type=int, nargs="*", metavar="STEPS",
                    help="instead of timing: the acquisition gap at these refine_steps")
    a = ap.parse_args()
    torch.set_num_threads(1)
    print(f"# {cpu_model()}, nproc {os.cpu_count()}, torch {torch.__version__}, "
          f"{time.strftime('%Y-%m-%d %H:%M')}, torch threads {torch.get_num_threads()}, "
          f"refine_steps {a.refine_steps}")
    if a.gaps:
        gaps(a.gaps)
        return
    sim = Simulation(load_body("spider"))
    cases = [(name, n, std, x, y) for name, n, x, y in problems() for std in (False, True)]
    learners = {(name, n, std): BOLearner(D, 0, BOOptions(standardize=std,
                                                         refine_steps=a.refine_steps))
                for name, n, std, _, _ in cases}
    for name, n, std, x, y in cases:  # warm-up
        learners[name, n, std].propose(n + 1, x, y)
    physics_trial(sim)
    physics: list[tuple[float, float]] = []
    split = {key: {p: [] for p in (*PARTS, "cpu", "wall", "ratio", "wall_ratio")}
             for key in learners}
    for rep in range(a.repeats):
        phys_wall, phys_cpu = physics_trial(sim)
        physics.append((phys_wall, phys_cpu))
        for name, n, std, x, y in cases:
            learner = learners[name, n, std]
            t0, c0 = time.perf_counter(), time.thread_time()
            learner.propose(n + 2 + rep, x, y)
            wall, cpu = time.perf_counter() - t0, time.thread_time() - c0
            row = split[name, n, std]
            for p in PARTS:
                row[p].append(learner.last_search["seconds"][p])
            row["cpu"].append(cpu)
            row["wall"].append(wall)
            row["ratio"].append(cpu / phys_cpu)
            row["wall_ratio"].append(wall / phys_wall)
    for i, kind in enumerate(("wall", "CPU")):
        t = [p[i] * 1e3 for p in physics]
        print(f"spider physics trial (60 s simulated), {kind}: median {statistics.median(t):.0f}"
              f" ms (min {min(t):.0f}, max {max(t):.0f}), {a.repeats} repeats")
    print("medians; the split and 'cpu' in CPU ms of this thread, '/physics' CPU over CPU")
    print(f"{'problem':7} {'n':>4} {'std':5} {'fit':>6} {'cand':>6} {'sweep':>6} {'refine':>7} "
          f"{'cpu':>7} {'wall':>7} {'/physics':>9} {'wall/wall':>9}")
    for (name, n, std), row in split.items():
        med = {p: statistics.median(v) for p, v in row.items()}
        print(f"{name:7} {n:4d} {std!s:5} {med['fit']*1e3:6.1f} {med['candidates']*1e3:6.1f} "
              f"{med['sweep']*1e3:6.1f} {med['refine']*1e3:7.1f} {med['cpu']*1e3:7.1f} "
              f"{med['wall']*1e3:7.1f} {med['ratio']:9.3f} {med['wall_ratio']:9.3f}")
    if a.stock:
        from botorch.acquisition import UpperConfidenceBound
        from botorch.optim import optimize_acqf

        learner = learners["smooth", SIZES[-1], False]
        acq = UpperConfidenceBound(learner.last_search["model"], beta=9.0)
        bounds = torch.stack([torch.zeros(D), torch.ones(D)]).double()
        t0 = time.perf_counter()
        optimize_acqf(acq, bounds, q=1, num_restarts=10, raw_samples=512)
        print(f"stock optimize_acqf (10 restarts, 512 raw) at n={SIZES[-1]}: "
              f"{(time.perf_counter() - t0)*1e3:.0f} ms")


if __name__ == "__main__":
    main()
