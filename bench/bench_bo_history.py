"""One GP-UCB step on real histories: CPU time and how close it comes to its acquisition's
maximum, on experiments stored in a nursery SQLite file (e.g. a ``nursery reproduce`` run).

For each experiment (default: the first of every body and controller of the file's
first grid) and each history length n, the learner proposes trial n + 1 from the first
n stored trials. Prints the step's CPU time (best of 3, torch and the BLAS on one
thread), as a ratio to the MuJoCo time of a spider trial measured in the same run,
and, with ``--check``, the shortfall of its UCB from that of the much longer
search of ``workers.learners.acq_check`` (SciPy's L-BFGS-B from the best 64 of about
41,000 candidates), and the share of steps within 0.5 %.

    taskset -c 1 .venv/bin/python bench/bench_bo_history.py --db full.db --check
"""

from __future__ import annotations

import argparse
import json
import sqlite3
import statistics
import time

import numpy as np
import torch
from bench_bo import spider_physics_seconds
from threadpoolctl import threadpool_limits

from db.models import unpack_params
from workers.learners.acq_check import acquisition_gap
from workers.learners.bo import BOLearner, BOOptions


def history(con: sqlite3.Connection, eid: int,
            n: int) -> tuple[int, dict, np.ndarray, np.ndarray]:
    """``(seed, learner options, x (n, d), fitness (n,))`` of experiment ``eid``'s first
    ``n`` trials."""
    seed, options = con.execute("SELECT seed, learner_options FROM experiments WHERE id = ?",
                                (eid,)).fetchone()
    rows = con.execute("SELECT params, fitness FROM trials WHERE experiment_id = ? AND "
                       "number <= ? ORDER BY number", (eid, n)).fetchall()
    x = np.array([unpack_params(p) for p, _ in rows])
    y = np.array([np.nan if f is None else f for _, f in rows], dtype=np.float64)
    return int(seed), json.loads(options or "{}"), x, y


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--db", required=True)
    ap.add_argument("--experiments", type=int, nargs="*", help="ids (default: see above)")
    ap.add_argument("--n", type=int, nargs="*", default=[60, 150, 299])
    ap.add_argument("--check", action="store_true")
    a = ap.parse_args()
    torch.set_num_threads(1)
    threadpool_limits(1, user_api="blas")
    con = sqlite3.connect(f"file:{a.db}?mode=ro", uri=True)
    ids = a.experiments or [r[0] for r in con.execute(
        "SELECT min(id) FROM experiments WHERE learner = 'bo' AND grid_id = "
        "(SELECT min(grid_id) FROM experiments) GROUP BY body, controller ORDER BY 1")]
    print(f"# {a.db}, experiments {ids}, {time.strftime('%Y-%m-%d %H:%M')}, "
          f"cpu capability {torch.backends.cpu.get_cpu_capability()}")
    physics = spider_physics_seconds()
    print(f"spider 60 s trial: {physics * 1e3:.0f} ms inside mj_step (thesis physics)")
    times: dict[int, list[float]] = {n: [] for n in a.n}
    short = []
    for eid in ids:
        for n in a.n:
            seed, options, x, y = history(con, eid, n)
            if len(y) < n:
                continue
            learner = BOLearner(x.shape[1], seed, BOOptions.from_dict(options))
            cpu = []
            for _ in range(3):
                t0 = time.thread_time()
                learner.propose(n + 1, x, y)
                cpu.append(time.thread_time() - t0)
            times[n].append(min(cpu) * 1e3)
            line = f"experiment {eid:4d} d={x.shape[1]:2d} n={n:3d}: {min(cpu) * 1e3:6.1f} ms"
            if a.check:
                mine, best = acquisition_gap(learner, n + 1, x, y)
                short.append((best - mine) / abs(best))
                line += f", UCB {mine:.4f} vs {best:.4f} ({short[-1]:.3%} short)"
            print(line, flush=True)
    for n, v in times.items():
        if v:
            med = statistics.median(v)
            print(f"n={n}: median {med:.1f} ms ({med / 1e3 / physics:.2f}x the spider trial's "
                  f"physics), max {max(v):.1f} ms over {len(v)} experiments")
    if short:
        s = np.array(short)
        print(f"within 0.5 % of the long search: {np.mean(s <= 0.005):.0%} of {len(s)} steps; "
              f"median shortfall {np.median(s):.3%}, worst {s.max():.2%}")


if __name__ == "__main__":
    main()
