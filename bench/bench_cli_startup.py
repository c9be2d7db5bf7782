"""Start-up of the ``nursery`` verbs that talk to a service, as ratios to the floor they
cannot go below: ``python -c "import httpx, yaml"`` (the two packages such a verb needs).

    .venv/bin/python bench/bench_cli_startup.py [--repeat 15]

Each command runs as a fresh process of this interpreter (``-m api.cli``), with
NURSERY_URL at a port nothing listens on, so a client verb ends right after its first
request is refused: what is timed is start-up (imports, parsing, reading a grid file),
not the service. The commands take turns, ``repeat`` rounds, so that a slow moment of
the machine falls on all of them alike; the median wall time of each is printed, and
its ratio to the baseline's. Target: every client verb under 1.5x.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
UNREACHABLE = "http://127.0.0.1:9"
GRID = "name: g\nbodies: [spider, bodies/crab.yaml]\ncontrollers: [open_loop]\n"
CRAB = "core:\n  front: {type: hinge}\n"
TARGET = 1.5


def commands(grid: Path) -> dict[str, list[str]]:
    cli = [sys.executable, "-m", "api.cli"]
    return {
        'python -c "import httpx, yaml"': [sys.executable, "-c", "import httpx, yaml"],
        "nursery --help": [*cli, "--help"],
        "nursery grids --help": [*cli, "grids", "--help"],
        "nursery grids": [*cli, "grids"],
        "nursery status 1": [*cli, "status", "1"],
        "nursery experiments -f json": [*cli, "experiments", "-f", "json"],
        "nursery bodies list --remote": [*cli, "bodies", "list", "--remote"],
        "nursery submit grid.yaml (a body file)": [*cli, "submit", str(grid)],
    }


def time_once(argv: list[str]) -> float:
    env = {**os.environ, "NURSERY_URL": UNREACHABLE, "PYTHONPATH": str(ROOT)}
    t0 = time.perf_counter()
    subprocess.run(argv, cwd=ROOT, env=env, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL, check=False)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=15, help="rounds over the commands")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "bodies").mkdir()
        (Path(tmp) / "bodies" / "crab.yaml").write_text(CRAB)
        grid = Path(tmp) / "grid.yaml"
        grid.write_text(GRID)
        cmds = commands(grid)
        for argv in cmds.values():  # warm the file cache and the bytecode
            time_once(argv)
        times: dict[str, list[float]] = {name: [] for name in cmds}
        for _ in range(args.repeat):
            for name, argv in cmds.items():
                times[name].append(time_once(argv))
    medians = {name: statistics.median(ts) for name, ts in times.items()}
    base = next(iter(medians.values()))
    print(f"python {platform.python_version()}, {os.cpu_count()} CPUs, "
          f"{args.repeat} rounds, medians")
    width = max(map(len, medians))
    for name, m in medians.items():
        ratio = m / base
        mark = "" if name == next(iter(medians)) else (
            "  ok" if ratio < TARGET else f"  over the {TARGET}x target")
        print(f"{name:{width}}  {m * 1000:7.1f} ms  {ratio:5.2f}x{mark}")


if __name__ == "__main__":
    main()
