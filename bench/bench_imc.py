"""IMC cost per 60 s trial against the physics it controls, and how it learns.

Run by hand on one core, torch limited to one thread:
``taskset -c 1 .venv/bin/python bench/bench_imc.py [--learning]``.
Target (issue 3): IMC (commands + learning) at most half the physics time per trial.
``--learning`` prints tracking error, saturation and forward-model error over 5 (or
``--trials``) trials with fixed CPG parameters, for every builtin body.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time

import numpy as np
import torch

from robots.body import builtin_body_names
from workers.experiment import ExperimentContext
from workers.spec import ExperimentSpec

REPEATS = 3


def cost(body: str, controller: str, impl: str) -> tuple[float, float]:
    opts = {} if controller == "open_loop" else {"impl": impl}
    ctx = ExperimentContext(ExperimentSpec(body=body, controller=controller, trials=1,
                                           controller_options=opts))
    params = np.random.default_rng(0).uniform(size=ctx.d)
    phys, ctrl = [], []
    for _ in range(REPEATS):
        r = ctx.run_trial(params, 0.0, 0)
        phys.append(r.wall_physics)
        ctrl.append(r.wall_controller)
    return statistics.median(phys), statistics.median(ctrl)


def learning(body: str, controller: str, init: str, trials: int) -> str:
    opts = {} if controller == "open_loop" else {"init": init}
    ctx = ExperimentContext(ExperimentSpec(body=body, controller=controller, trials=trials,
                                           controller_options=opts))
    params = np.random.default_rng(3).uniform(size=ctx.d)
    rows = []
    for _ in range(trials):
        r = ctx.run_trial(params, 0.0, 0)
        base = getattr(ctx.controller, "prediction_baseline", lambda: None)()
        rel = None if r.prediction_error is None else r.prediction_error / base
        rows.append((r.tracking_error, r.saturation, r.prediction_error, rel))
    t = [x[0] for x in rows]
    s = f"{body:7s} {controller:14s} {init:8s} track {t[0]:.3f} -> {t[-1]:.3f} " \
        f"(x{t[-1] / t[0]:.2f}), max saturation {max(x[1] for x in rows):.3f}"
    if rows[0][2] is not None:
        s += f", pred err {rows[0][2]:.3f} -> {rows[-1][2]:.3f}, " \
             f"rel. to no-change {rows[0][3]:.2f} -> {rows[-1][3]:.2f}"
    return s


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--learning", action="store_true")
    ap.add_argument("--trials", type=int, default=5)
    a = ap.parse_args()
    torch.set_num_threads(1)
    print(f"# {platform.processor() or platform.machine()}, torch {torch.__version__}, "
          f"{time.strftime('%Y-%m-%d %H:%M')}, median of {REPEATS} trials of 60 s")
    if a.learning:
        for body in builtin_body_names():
            for controller in ("open_loop", "imc_vanilla", "imc_reservoir"):
                inits = ["default"] if controller == "open_loop" else ["default", "thesis"]
                for init in inits:
                    print(learning(body, controller, init, a.trials), flush=True)
        return
    for body in builtin_body_names():
        phys, _ = cost(body, "open_loop", "fast")
        line = f"{body:7s} physics {phys:.3f} s"
        for controller in ("imc_vanilla", "imc_reservoir"):
            for impl in ("fast", "torch"):
                p, c = cost(body, controller, impl)
                line += f" | {controller} {impl} {c:.3f} s ({c / p:.2f} x its physics {p:.3f})"
        print(line, flush=True)


if __name__ == "__main__":
    main()
