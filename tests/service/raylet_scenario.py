"""Run by test_service_supervisor.py in its own process (its own local Ray, apart from
the test session's): a service runs a small grid of real experiments; once they are
running, the local raylet is killed with SIGKILL. The service must notice (health
degraded), restart its local Ray, and complete every experiment without counting a
failure, its trials equal to an uninterrupted run. Prints one JSON line
``RESULT {...}`` and exits."""

from __future__ import annotations

import json
import os
import signal
import tempfile
import time
from pathlib import Path

TRIALS = 60


def main() -> None:
    os.environ["RAY_USAGE_STATS_ENABLED"] = "0"
    from db import store
    from service import experiments, grids
    from service.nursery import Nursery
    from service.runtime import dead_local_processes, ray
    from tests.service.support import reference_trials, settings_for

    tmp = Path(tempfile.mkdtemp())
    n = Nursery(settings_for(tmp, max_retries=0, ray_check_seconds=1.0,
                             ray_backoff_seconds=1.0, orphan_seconds=5.0))
    _, ids = grids.create_grid(
        n.db, n.settings, name="raylet", bodies=["spider"], controllers=["open_loop"],
        runs=2, trials=TRIALS, trial_seconds=20.0, seed=12,
    )
    n.start()
    out: dict = {"trials": TRIALS, "degraded": None, "recovered": False, "experiments": []}
    try:
        deadline = time.monotonic() + 180
        while time.monotonic() < deadline:
            with n.db.session(write=False) as s:
                exps = [store.get_experiment(s, e) for e in ids]
            if all(e.state == "running" and e.trials_done >= 1 for e in exps):
                break
            time.sleep(0.01)
        node = ray._private.worker._global_node
        raylet = node.all_processes["raylet"][0].process
        os.kill(raylet.pid, signal.SIGKILL)
        out["killed_pid"] = raylet.pid
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and out["degraded"] is None:
            out["degraded"] = n.health()
            time.sleep(0.1)
        deadline = time.monotonic() + 400
        while time.monotonic() < deadline:
            states = [experiments.get_experiment(n.db, e)["state"] for e in ids]
            if all(s in ("completed", "failed", "cancelled") for s in states):
                break
            time.sleep(0.5)
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not out["recovered"]:
            out["recovered"] = n.health() is None and not dead_local_processes()
            time.sleep(0.2)
        for eid in ids:
            e = experiments.get_experiment(n.db, eid)
            rows, _ = experiments.trials(n.db, eid)
            ref = reference_trials(e) if e["state"] == "completed" else []
            out["experiments"].append({
                "id": eid,
                "state": e["state"],
                "reason": e["reason"],
                "failures": e["failures"],
                "launches": e["launches"],
                "numbers": [r["number"] for r in rows],
                "equal_to_reference": [r["fitness"] for r in rows] == [r["fitness"] for r in ref]
                and [r["params_0"] for r in rows] == [r["params"][0] for r in ref],
            })
    finally:
        print("RESULT " + json.dumps(out), flush=True)
        n.close()


if __name__ == "__main__":
    main()
