"""Tracking error of every controller on every thesis body, CPG parameters fixed.

Each controller drives each body for ``--trials`` trials with the same seeded CPG
parameters (no learner), so the only thing that changes between trials is what the IMC
has learned. Prints the tracking error (mean |phi - phi_ref| / (0.25 pi)) of the first
and last trial, and the last trial's ratio to open loop; the forward model's error
against the "no change" predictor for the IMCs.

    .venv/bin/python bench/science_tracking.py [--servo position|revolve] [--trials 10]
"""

from __future__ import annotations

import argparse
import json
import time

from robots.body import builtin_body_names
from workers import seeding
from workers.controllers import CONTROLLERS
from workers.experiment import ExperimentContext
from workers.spec import ExperimentSpec


def track(body: str, controller: str, servo: str, trials: int, seconds: float,
          param_seed: int, options: dict) -> tuple[list[float], list[float | None]]:
    """Tracking errors and forward-model error ratios of ``trials`` fixed-parameter trials."""
    spec = ExperimentSpec(body=body, controller=controller, learner="random", seed=param_seed,
                          trials=trials, trial_seconds=seconds, servo=servo,
                          controller_options=options)
    ctx = ExperimentContext(spec)
    params = seeding.generator(param_seed, "random", 0).uniform(size=ctx.d)
    errs, ratios = [], []
    for _ in range(trials):
        res = ctx.run_trial(params, 0.0, 0)
        errs.append(res.tracking_error)
        base = getattr(ctx.controller, "prediction_baseline", lambda: None)()
        ratios.append(None if base in (None, 0) else res.prediction_error / base)
    return errs, ratios


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--servo", default="position")
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--param-seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--controllers", nargs="+", default=list(CONTROLLERS))
    ap.add_argument("--bodies", nargs="+", default=builtin_body_names())
    ap.add_argument("--option", action="append", default=[],
                    help="controller option key=JSON value, e.g. lr=0.001 or feedback=false")
    args = ap.parse_args()
    options = {k: json.loads(v) for k, v in (o.split("=", 1) for o in args.option)}
    t0 = time.time()
    print(f"servo {args.servo}, {args.trials} trials x {args.seconds} s, options {options}")
    print(f"{'body':8s} {'controller':24s} {'seed':>4s} {'first':>7s} {'last':>7s} "
          f"{'/OL':>6s} {'fwd/no-change':>13s}")
    for body in args.bodies:
        for ps in args.param_seeds:
            ol = None
            for c in args.controllers:
                errs, ratios = track(body, c, args.servo, args.trials, args.seconds, ps, options)
                if c == "open_loop":
                    ol = errs[-1]
                rel = f"{errs[-1] / ol:6.3f}" if ol else "     -"
                fr = "-" if ratios[-1] is None else f"{ratios[-1]:.3f}"
                print(f"{body:8s} {c:24s} {ps:4d} {errs[0]:7.4f} {errs[-1]:7.4f} {rel} {fr:>13s}",
                      flush=True)
    print(f"wall {time.time() - t0:.0f} s")


if __name__ == "__main__":
    main()
