"""Evolution store figures: 1,000 individuals stored, then the per-generation
statistics read back (target: under 200 ms).

    .venv/bin/python bench/bench_evolution_store.py [--generations 50] [--size 20]

An evolution of ``generations`` x ``size`` individuals (random bodies of up to 12
modules, each with its queued experiment) is written one generation per transaction
through ``db.evolution_store.add_generation`` into a SQLite file; then
``service.evolution.evolution_public`` (the query of every individual's generation,
fitness, module and hinge count and experiment state, and the quartiles per
generation: what ``GET /evolutions/{id}`` answers) is timed ``--repeat`` times.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from db import Database
from db import evolution_store as es
from robots.variation import BodyLimits, random_body
from service import evolution as ev

SPEC = {"name": "bench", "seed": 1, "initial": {"random": 20}, "mu": 10, "lambda": 20,
        "generations": 50,
        "learning": {"controller": "open_loop", "learner": "random", "trials": 10,
                     "trial_seconds": 10.0}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--generations", type=int, default=50)
    ap.add_argument("--size", type=int, default=20)
    ap.add_argument("--repeat", type=int, default=20)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    with tempfile.TemporaryDirectory() as tmp:
        db = Database(f"sqlite:///{Path(tmp) / 'bench.db'}")
        db.migrate()
        spec = ev.validate_spec({**SPEC, "generations": args.generations})
        t0 = time.perf_counter()
        with db.session() as s:
            evo_id = es.create_evolution(s, name="bench", seed=1, spec=spec).id
        for g in range(args.generations):
            members = []
            for pos in range(args.size):
                o = random_body(rng, BodyLimits(max_modules=12), name=f"g{g}-{pos}")
                ind = {"position": pos, "body_yaml": o.yaml_text(), "mjcf_sha256": "0" * 64,
                       "module_count": len(o.body.modules), "hinge_count": o.body.hinge_count,
                       "parents": [], "operator": o.operator, "detail": ""}
                exp = {"body": f"evo{evo_id}-g{g}-{pos}", "body_yaml": o.yaml_text(),
                       "controller": "open_loop", "learner": "random", "seed": pos,
                       "trials_total": 10, "trial_seconds": 10.0}
                members.append((ind, exp))
            with db.session() as s:
                for row in es.add_generation(s, evo_id, g, members):
                    es.set_outcome(s, row.id, fitness=float(rng.normal()), fate="learned",
                                   reason=None)
        stored = time.perf_counter() - t0
        n = args.generations * args.size
        times = []
        for _ in range(args.repeat):
            t = time.perf_counter()
            out = ev.evolution_public(db, evo_id)
            times.append(time.perf_counter() - t)
        assert len(out["per_generation"]) == args.generations
        db.dispose()
    print(f"individuals stored: {n} in {stored:.2f} s (with their experiments; body draws "
          "included)")
    print(f"per-generation stats of {n} individuals, {args.generations} generations: median "
          f"{statistics.median(times) * 1000:.1f} ms, max {max(times) * 1000:.1f} ms over "
          f"{args.repeat} (target < 200 ms)")


if __name__ == "__main__":
    main()
