"""What the ``fast`` physics preset costs and how much it changes gaits.

Two measurements, each against the thesis' 0.005 s step:

* cost: wall time of one 60 s trial under sinusoidal commands per body and timestep
  (median of ``--repeats``), printed as a ratio to the thesis step's time of the same
  body in the same run;
* gait change: the best ``--gaits`` CPG parameter sets of a short seeded BO run
  (spider, open loop) replayed at each timestep; mean |dF| against the thesis step and
  the Spearman rank correlation of the fitnesses. The chaos floor is the same gaits at
  the thesis step with every command offset by 1e-6 rad: the change no timestep can
  beat, as the gaits are chaotic.

Candidates: 0.125/12 (the preset, 12 steps per control period) and 0.0125 (10 steps);
0.01 does not divide the 0.125 s period.

    .venv/bin/python bench/bench_physics_preset.py [--bodies spider gecko babyB]
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time

import numpy as np
from scipy.stats import spearmanr

from robots.body import load_body
from robots.mjcf import FAST_TIMESTEP, THESIS_TIMESTEP, PhysicsParams
from robots.sim import Simulation
from workers.experiment import ExperimentContext, run_experiment
from workers.spec import CONTROL_PERIOD, ExperimentSpec

CANDIDATES = {"fast (0.125/12)": FAST_TIMESTEP, "0.0125": 0.0125}
TRIAL_SECONDS = 60.0
CHAOS_OFFSET = 1e-6
"""rad added to every command for the chaos floor."""


def trial_time(sim: Simulation) -> float:
    """Wall seconds of one 60 s trial of fixed sinusoidal commands."""
    periods = int(round(TRIAL_SECONDS / sim.control_period))
    phase = np.linspace(0.0, np.pi, sim.k)
    commands = [np.sin(2 * np.pi * 0.25 * n * sim.control_period + phase) for n in range(periods)]
    sim.reset()
    start = time.perf_counter()
    for u in commands:
        sim.step(u)
    return time.perf_counter() - start


def cost(bodies: list[str], repeats: int) -> None:
    """Per body: the thesis step's trial time and each candidate's ratio to it.

    The timesteps take turns within each repeat and the ratio is taken per repeat
    (then the median), so a load change on a shared machine hits both sides alike."""
    print(f"cost: one {TRIAL_SECONDS:.0f} s trial, median of {repeats} interleaved repeats")
    print(f"{'body':8} {'0.005 (s)':>10} " + " ".join(f"{k:>16}" for k in CANDIDATES))
    steps = {"thesis": THESIS_TIMESTEP, **CANDIDATES}
    for name in bodies:
        body = load_body(name)
        sims = {k: Simulation(body, control_period=CONTROL_PERIOD, timestep=ts)
                for k, ts in steps.items()}
        runs = [{k: trial_time(sim) for k, sim in sims.items()} for _ in range(repeats)]
        base = statistics.median(r["thesis"] for r in runs)
        ratios = " ".join(
            f"{statistics.median(r[k] / r['thesis'] for r in runs):>15.2f}x" for k in CANDIDATES)
        print(f"{name:8} {base:>10.3f} {ratios}", flush=True)


def bo_gaits(seed: int, trials: int, gaits: int) -> list[np.ndarray]:
    """The ``gaits`` best parameter sets of a seeded BO run (spider, open loop)."""
    spec = ExperimentSpec(body="spider", controller="open_loop", learner="bo", seed=seed,
                          trials=trials, trial_seconds=TRIAL_SECONDS,
                          learner_options={"n_init": trials // 2})
    records = sorted(run_experiment(spec), key=lambda r: r.fitness, reverse=True)
    return [np.asarray(r.params, dtype=float) for r in records[:gaits]]


def fitnesses(gaits: list[np.ndarray], timestep: float, offset: float = 0.0) -> np.ndarray:
    """Each gait's fitness at ``timestep``, every command offset by ``offset`` rad."""
    spec = ExperimentSpec(body="spider", controller="open_loop", learner="random",
                          trials=1, trial_seconds=TRIAL_SECONDS)
    ctx = ExperimentContext(spec)
    sim = Simulation(ctx.body, control_period=CONTROL_PERIOD, timestep=timestep,
                     physics=PhysicsParams(timestep=timestep))
    if offset:
        step, shift = sim.step, offset / sim.physics.servo.joint_range

        def shifted(u: np.ndarray) -> None:
            step(u + shift)

        sim.step = shifted  # type: ignore[method-assign]
    ctx.sim = sim
    return np.array([ctx.run_trial(g, 0.0, 0).outcome.fitness for g in gaits])


def gait_change(seed: int, trials: int, n: int) -> None:
    """|dF| and Spearman of each candidate (and the chaos floor) against 0.005 s."""
    t0 = time.perf_counter()
    gaits = bo_gaits(seed, trials, n)
    base = fitnesses(gaits, THESIS_TIMESTEP)
    print(f"\ngait change: the best {n} of a BO run (spider open loop, {trials} trials, "
          f"seed {seed}); mean F at 0.005 s {base.mean():.3f} m^2")
    print(f"{'timestep':18} {'mean |dF|':>10} {'Spearman':>9} {'mean F':>8}")
    rows = {"chaos floor (1e-6)": fitnesses(gaits, THESIS_TIMESTEP, CHAOS_OFFSET)}
    rows.update({k: fitnesses(gaits, ts) for k, ts in CANDIDATES.items()})
    for label, f in rows.items():
        rho = spearmanr(base, f).statistic
        print(f"{label:18} {np.abs(f - base).mean():>10.3f} {rho:>9.2f} {f.mean():>8.3f}")
    print(f"(gait part: {time.perf_counter() - t0:.0f} s)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bodies", nargs="+", default=["spider", "gecko", "babyB"])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--gaits", type=int, default=20)
    ap.add_argument("--bo-trials", type=int, default=60)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    print(f"machine: {platform.processor() or platform.machine()}, "
          f"python {platform.python_version()}")
    cost(args.bodies, args.repeats)
    gait_change(args.seed, args.bo_trials, args.gaits)


if __name__ == "__main__":
    main()
