"""Tidy export figures: peak memory and time of streaming a 54,000-trial grid as CSV and
as Parquet through the real FastAPI app.

    .venv/bin/python bench/bench_export.py [--runs 10] [--trials 300] [--dir DIR]

1. A grid of 6 bodies x 3 controllers x ``runs`` x ``trials`` (180 experiments x 300
   trials = 54,000 by default) is created through ``service.grids.create_grid``; its
   trials are inserted directly (SQLAlchemy Core, one multi-row INSERT an experiment),
   each with random parameters of its body's length (13-22) and random metrics. A
   second grid of one experiment and 20 trials serves as the warm-up.
2. For each of CSV and Parquet a fresh Python process builds the app (``create_app``,
   no dispatcher), streams the warm-up grid once through Starlette's ``TestClient``
   (imports, caches), then resets its peak RSS (``/proc/self/clear_refs``), records its
   RSS and streams ``GET /api/v1/grids/{id}/trials?format=...`` with
   ``client.stream(...)``, writing each chunk to a file as it arrives. The peak RSS
   growth is ``VmHWM`` after the stream minus ``VmRSS`` before it (the app and the
   client share the process, so it covers both). The file's rows are then counted.
3. The JSON page at the end of the grid (``offset`` = rows - 1000, ``limit`` = 1000).
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import platform
import random
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

BODIES = ["spider", "gecko", "snake", "babyA", "babyB", "6677"]
CONTROLLERS = ["open_loop", "imc_vanilla", "imc_reservoir"]
TARGET_MB = 100.0


def cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def status_kb(field: str) -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1])
    raise RuntimeError(f"no {field} in /proc/self/status")


def settings_for(db_url: str):
    from service.settings import Settings

    return Settings(db_url=db_url, dispatch=False, dashboard=False,
                    max_grid_experiments=10_000, max_grid_trials=10_000_000)


def build(folder: Path, runs: int, trials: int) -> tuple[str, int, int, int]:
    """The database: ``(url, grid id, warm-up grid id, trials)``."""
    from db import TRIAL_METRICS, Database, Experiment, Trial, pack_params, store
    from robots.body import load_body
    from service import grids

    db_path = folder / "export-bench.db"
    for suffix in ("", "-wal", "-shm"):
        Path(f"{db_path}{suffix}").unlink(missing_ok=True)
    url = f"sqlite:///{db_path}"
    settings = settings_for(url)
    db = Database(url)
    db.migrate()
    gid, ids = grids.create_grid(db, settings, name="bench", bodies=BODIES,
                                 controllers=CONTROLLERS, runs=runs, trials=trials,
                                 trial_seconds=60.0, seed=1)
    warm, warm_ids = grids.create_grid(db, settings, name="warm-up", bodies=["spider"],
                                       controllers=["open_loop"], runs=1, trials=20,
                                       trial_seconds=60.0, seed=2)
    rng = random.Random(1)
    sizes = {b: load_body(b).weight_count for b in BODIES}
    insert = Trial.__table__.insert()
    total = 0
    for eid, n_trials in [(e, trials) for e in ids] + [(warm_ids[0], 20)]:
        with db.session() as s:
            body = store.get_experiment(s, eid).body
            rows = []
            for number in range(1, n_trials + 1):
                r = {k: rng.gauss(0, 1) for k in TRIAL_METRICS}
                r.update(experiment_id=eid, number=number, extra=None,
                         params=pack_params([rng.random() for _ in range(sizes[body])]))
                rows.append(r)
            s.execute(insert, rows)
            s.execute(Experiment.__table__.update()
                      .where(Experiment.__table__.c.id == eid)
                      .values(trials_done=n_trials, state="completed"))
        total += n_trials if eid != warm_ids[0] else 0
    db.engine.dispose()
    db.read_engine.dispose()
    return url, gid, warm, total


def measure(db_url: str, grid: int, warm: int, fmt: str, out: str) -> dict:
    """In this (fresh) process: the peak RSS growth and time of one streamed export."""
    from fastapi.testclient import TestClient

    from api.app import create_app

    app = create_app(settings_for(db_url))
    with TestClient(app) as client:
        def stream(grid_id: int, path: str) -> tuple[int, int, float]:
            t0 = time.perf_counter()
            n_bytes = n_chunks = 0
            with open(path, "wb") as f, client.stream(
                "GET", f"/api/v1/grids/{grid_id}/trials", params={"format": fmt}
            ) as r:
                r.raise_for_status()
                for chunk in r.iter_bytes():
                    f.write(chunk)
                    n_bytes += len(chunk)
                    n_chunks += 1
            return n_bytes, n_chunks, time.perf_counter() - t0

        stream(warm, out)  # imports (pyarrow), body caches, SQLite pages
        reset = True
        try:
            Path("/proc/self/clear_refs").write_text("5")  # resets VmHWM to VmRSS
        except OSError:
            reset = False
        before = status_kb("VmRSS")
        n_bytes, n_chunks, seconds = stream(grid, out)
        peak = status_kb("VmHWM")
        if fmt == "csv":
            with open(out, "rb") as f:
                rows = sum(1 for _ in f) - 1
        else:
            import pyarrow.parquet as pq

            meta = pq.ParquetFile(out).metadata
            rows = meta.num_rows
        return {
            "format": fmt, "rows": rows, "bytes": n_bytes, "chunks": n_chunks,
            "seconds": seconds, "rss_before_mb": before / 1024,
            "peak_growth_mb": (peak - before) / 1024, "hwm_reset": reset,
        }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--trials", type=int, default=300)
    ap.add_argument("--dir", default=None, help="folder for the database (default: a temp dir)")
    ap.add_argument("--measure", nargs=4, metavar=("DB_URL", "GRID", "WARM", "FORMAT"),
                    help=argparse.SUPPRESS)  # the child process's part
    args = ap.parse_args()
    folder = Path(args.dir or tempfile.mkdtemp(prefix="nursery-export-bench-"))
    if args.measure:
        url, grid, warm, fmt = args.measure
        got = measure(url, int(grid), int(warm), fmt, str(folder / f"export.{fmt}"))
        print(json.dumps(got))
        return

    print(f"# bench_export: {dt.date.today()}, {cpu_name()}, {os.cpu_count()} CPUs "
          f"(nproc {len(os.sched_getaffinity(0))}), Python {platform.python_version()}")
    t0 = time.perf_counter()
    url, gid, warm, total = build(folder, args.runs, args.trials)
    size = sum(Path(str(folder / "export-bench.db") + s).stat().st_size
               for s in ("", "-wal") if Path(str(folder / "export-bench.db") + s).exists())
    print(f"built {total} trials ({len(BODIES)} bodies x {len(CONTROLLERS)} controllers x "
          f"{args.runs} runs x {args.trials}) in {time.perf_counter() - t0:.1f} s; "
          f"database {size / 1e6:.1f} MB")
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0"}
    for fmt in ("csv", "parquet"):
        proc = subprocess.run(
            [sys.executable, __file__, "--dir", str(folder), "--measure", url, str(gid),
             str(warm), fmt],
            capture_output=True, text=True, env=env, check=True,
        )
        r = json.loads(proc.stdout.strip().splitlines()[-1])
        per_k = r["seconds"] / (r["rows"] / 1000)
        verdict = "met" if r["peak_growth_mb"] < TARGET_MB else "MISSED"
        print(f"{fmt:8} {r['rows']} rows, {r['bytes'] / 1e6:.1f} MB in {r['chunks']} chunks, "
              f"{r['seconds']:.2f} s = {per_k * 1000:.1f} ms per 1,000 rows; peak RSS growth "
              f"{r['peak_growth_mb']:.1f} MB over {r['rss_before_mb']:.0f} MB "
              f"(target < {TARGET_MB:.0f} MB: {verdict}"
              f"{'' if r['hwm_reset'] else '; VmHWM could not be reset'})")

    from db import Database
    from service import exports

    db = Database(url)
    times = []
    for _ in range(5):
        t1 = time.perf_counter()
        page = exports.json_page(db, [gid], offset=max(total - 1000, 0), limit=1000)
        times.append(time.perf_counter() - t1)
    print(f"json     last page of 1,000 rows (offset {max(total - 1000, 0)}): median "
          f"{sorted(times)[2] * 1000:.0f} ms over 5 ({len(page['data'])} rows, "
          f"{len(page['columns'])} columns)")


if __name__ == "__main__":
    main()
