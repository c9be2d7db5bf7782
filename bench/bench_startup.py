"""Service start-up: ``ray.init`` with Ray's defaults and with the service's options,
and the first experiment launch on a fresh and on a warmed worker.

Run by hand from the repository root (each variant in a fresh process, in turn):

    .venv/bin/python bench/bench_startup.py --repeat 3 --cpus 2

Variants (a local cluster of ``--cpus`` CPUs on loopback, usage statistics off):

* ``defaults``: ``ray.init(address="local", num_cpus=...)`` with Ray's defaults
  (dashboard when its packages are installed, worker logs to the driver), no warm-up;
* ``options``: ``service.runtime.init_ray`` (no dashboard, no worker logs to the
  driver), a launcher without warm-up;
* ``warmed``: ``init_ray`` and the service's launcher, which warms one worker per
  node; the launch waits until the warm-up has answered.

Each prints, from the one run: ``import_s`` (importing ``service.runtime``, which
imports Ray), ``init_s`` (``ray.init``), ``start_s`` (both, plus making the launcher:
the service's own start), ``warm_s`` (start of the warm-up until it answered),
``first_message_s`` and ``first_trial_s`` (from ``launch`` of a one-trial spider
``imc_reservoir`` BO experiment of 1 s to its start message and to its trial record),
and whether the experiment ran in the worker the warm-up had used.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
VARIANTS = ("defaults", "options", "warmed")
SPEC = {"body": "spider", "controller": "imc_reservoir", "learner": "bo", "seed": 0,
        "trials": 1, "trial_seconds": 1.0}


def child(variant: str, cpus: int) -> dict:
    """One start and one launch, in this (fresh) process."""
    os.environ["RAY_USAGE_STATS_ENABLED"] = "0"
    clock = time.perf_counter
    t0 = clock()
    from service import runtime
    from service.settings import Settings

    t1 = clock()
    settings = Settings(ray_num_cpus=cpus, ray_address=None)
    if variant == "defaults":
        runtime._loopback_only()  # the same loopback binding as the service
        runtime.ray.init(address="local", num_cpus=cpus, _node_ip_address="127.0.0.1")
    else:
        runtime.init_ray(settings)
    t2 = clock()
    launcher = runtime.RayLauncher("SPREAD", settings=settings, warm=variant == "warmed")
    t3 = clock()
    out = {"variant": variant, "import_s": t1 - t0, "init_s": t2 - t1,
           "start_s": t3 - t0, "warm_s": None, "warm_pid": None}
    if launcher.warm_up is not None:
        if not launcher.warm_up.wait(600) or launcher.warm_up.errors:
            raise SystemExit(f"warm-up failed: {launcher.warm_up.errors}")
        out["warm_s"] = clock() - t3
        out["warm_pid"] = launcher.warm_up.results[0]["pid"]
    from workers.spec import ExperimentSpec

    spec = ExperimentSpec(**SPEC).validate().to_dict()
    t4 = clock()
    first_message = None
    for msg in launcher.launch(spec, [], None):
        if msg["kind"] == "start":
            first_message = clock() - t4
            out["launch_pid"] = msg["pid"]
        elif msg["kind"] == "trial":
            out["first_trial_s"] = clock() - t4
            break
    out["first_message_s"] = first_message
    out["same_worker"] = out["warm_pid"] is not None and out["warm_pid"] == out["launch_pid"]
    runtime.ray.shutdown()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="runs of each variant (interleaved)")
    ap.add_argument("--cpus", type=int, default=2, help="CPUs of the local cluster")
    ap.add_argument("--child", choices=VARIANTS, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.child:
        print(json.dumps(child(a.child, a.cpus)), flush=True)
        return
    print(f"# {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
          f"python {platform.python_version()}, {time.strftime('%Y-%m-%d %H:%M')}")
    rows = []
    for _ in range(a.repeat):
        for variant in VARIANTS:
            done = subprocess.run(
                [sys.executable, __file__, "--child", variant, "--cpus", str(a.cpus)],
                cwd=REPO, capture_output=True, text=True, check=False,
                env={**os.environ, "PYTHONPATH": str(REPO)})
            lines = [ln for ln in done.stdout.splitlines() if ln.startswith("{")]
            if done.returncode or not lines:
                # an overloaded host can time Ray's own start out: say so, go on
                last = (done.stderr.strip().splitlines() or ["no output"])[-1]
                print(f"# {variant} failed ({done.returncode}): {last[:300]}", flush=True)
                continue
            rows.append(json.loads(lines[-1]))
            print(lines[-1], flush=True)
    cols = ("import_s", "init_s", "start_s", "warm_s", "first_message_s", "first_trial_s")
    print("# medians over runs (min-max), s")
    for variant in VARIANTS:
        mine = [r for r in rows if r["variant"] == variant]
        same = sum(bool(r["same_worker"]) for r in mine)
        print(f"{variant} ({len(mine)} of {a.repeat} runs; launch in the warmed worker: "
              f"{same}):")
        for c in cols:
            vals = [r[c] for r in mine if r[c] is not None]
            if vals:
                print(f"  {c:16s} {statistics.median(vals):8.2f}  "
                      f"({min(vals):.2f}-{max(vals):.2f})")


if __name__ == "__main__":
    main()
