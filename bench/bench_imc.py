"""IMC cost per 60 s trial against the physics it controls, and how it learns.

Run by hand on one core, torch limited to one thread:
``taskset -c 1 .venv/bin/python bench/bench_imc.py [--repeats N] [--no-reference]
[--python-step] [--learning]``.

Targets: the IMC (commands + learning) at most 0.5x the physics time of the same trial
for ``imc_vanilla`` and 0.25x for ``imc_reservoir``, on every thesis body, with the
implementation that runs by default (``impl: fast``, torch, its compiled step;
``--python-step`` also times its Python step, the fallback). Each figure is the median
over ``--repeats`` trials (after one warm-up trial) of controller time / physics time
of the same trial, so load from other work on the machine mostly cancels out. The
residual presets and the ``nn.Module`` reference (``impl: torch``) are printed too.

``--learning`` prints tracking error, saturation and forward-model error over 5 (or
``--trials``) trials with fixed CPG parameters, for every builtin body.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

import numpy as np
import torch

from robots.body import builtin_body_names
from workers.controllers import imc_compiled
from workers.experiment import ExperimentContext
from workers.spec import ExperimentSpec

TARGETS = {"imc_vanilla": 0.5, "imc_reservoir": 0.25}
THESIS_BODIES = ("spider", "gecko", "snake", "babyA", "babyB", "6677")


def cost(body: str, controller: str, impl: str, repeats: int,
         step: str = "compiled") -> tuple[float, float, float]:
    """Median physics seconds, controller seconds and their per-trial ratio; ``step``
    picks the fast implementation's step path (``compiled`` where it builds)."""
    opts = {} if controller == "open_loop" else {"impl": impl}
    os.environ[imc_compiled.ENV_SWITCH] = "0" if step == "python" else "1"
    ctx = ExperimentContext(ExperimentSpec(body=body, controller=controller, trials=1,
                                           controller_options=opts))
    if controller != "open_loop":
        assert ctx.controller.impl == impl
        if impl == "fast" and ctx.controller.step_path != step:
            raise SystemExit(f"the {step} step does not run here "
                             f"({imc_compiled.__name__} logs why)")
    params = np.random.default_rng(0).uniform(size=ctx.d)
    ctx.run_trial(params, 0.0, 0)  # warm-up: first calls into torch and MuJoCo
    phys, ctrl, ratio = [], [], []
    for _ in range(repeats):
        r = ctx.run_trial(params, 0.0, 0)
        phys.append(r.wall_physics)
        ctrl.append(r.wall_controller)
        ratio.append(r.wall_controller / r.wall_physics)
    return statistics.median(phys), statistics.median(ctrl), statistics.median(ratio)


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


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--learning", action="store_true")
    ap.add_argument("--trials", type=int, default=5)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--no-reference", action="store_true",
                    help="skip the nn.Module reference (impl: torch)")
    ap.add_argument("--python-step", action="store_true",
                    help="also time the fast implementation's Python step path (the "
                         "compiled step's fallback) in the same run")
    a = ap.parse_args()
    torch.set_num_threads(1)
    print(f"# {_cpu_model()}, nproc {os.cpu_count()}, torch {torch.__version__}, "
          f"{time.strftime('%Y-%m-%d %H:%M')}, load {os.getloadavg()[0]:.1f}; "
          f"median of {a.repeats} trials of 60 s (controller / physics of the same trial)")
    if a.learning:
        for body in builtin_body_names():
            for controller in ("open_loop", "imc_vanilla", "imc_reservoir"):
                inits = ["default"] if controller == "open_loop" else ["default", "thesis"]
                for init in inits:
                    print(learning(body, controller, init, a.trials), flush=True)
        return
    presets = ("imc_vanilla", "imc_reservoir", "imc_vanilla_residual",
               "imc_reservoir_residual")
    runs = [(c, "fast", "compiled") for c in presets]
    if a.python_step:
        runs += [(c, "fast", "python") for c in presets[:2]]
    if not a.no_reference:
        runs += [("imc_vanilla", "torch", ""), ("imc_reservoir", "torch", "")]
    missed = []
    for body in THESIS_BODIES:
        phys, _, _ = cost(body, "open_loop", "fast", a.repeats)
        line = f"{body:7s} physics {phys:.3f} s"
        for controller, impl, step in runs:
            p, c, ratio = cost(body, controller, impl, a.repeats, step)
            line += f" | {controller} {impl} {step} {c:.3f} s {ratio:.2f}x"
            target = TARGETS.get(controller) if step == "compiled" else None
            if target is not None and ratio > target:
                missed.append(f"{body} {controller} {ratio:.2f}x > {target}x")
        print(line, flush=True)
    print("targets (vanilla <= 0.5x, reservoir <= 0.25x, impl fast, compiled step): "
          + ("met on every body" if not missed else "MISSED: " + "; ".join(missed)))


if __name__ == "__main__":
    main()
