"""Wall time of a grid from its own records: when its experiments ran and where the time went.

Reads a nursery SQLite file read-only (no service needed, safe while the grid runs) and
prints, for one grid: the experiments by state; the active wall time, the union of the
intervals in which any of its experiments ran (so a grid run in several segments, with
the service stopped in between, is timed without the pauses, each segment listed); the
sum of the experiments' own durations; and per controller the mean experiment duration
and the trials' physics, controller and learner seconds as ratios to the physics.

    .venv/bin/python bench/grid_wall.py --db nursery.db --grid "reproduce b6 c3 r10 t300x60s seed0"

A finished grid's active wall time is the figure for "the full grid measured"; for a
grid still running, ``--projected`` adds the time its remaining trials would take at
the rate of its finished experiments of the same body and controller.
"""

from __future__ import annotations

import argparse
import sqlite3
from collections import defaultdict
from datetime import datetime

GAP_S = 120.0
"""Intervals further apart than this are separate segments (the service was stopped)."""


def _t(stamp: str | None) -> datetime | None:
    return None if stamp is None else datetime.fromisoformat(stamp)


def segments(intervals: list[tuple[datetime, datetime]]) -> list[tuple[datetime, datetime]]:
    """The union of ``intervals``, merged where they overlap or lie within :data:`GAP_S`."""
    merged: list[list[datetime]] = []
    for start, end in sorted(intervals):
        if merged and (start - merged[-1][1]).total_seconds() <= GAP_S:
            merged[-1][1] = max(merged[-1][1], end)
        else:
            merged.append([start, end])
    return [(a, b) for a, b in merged]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--db", required=True, help="the SQLite file")
    ap.add_argument("--grid", required=True, help="the grid's name or id")
    ap.add_argument("--running", action="store_true",
                    help="the grid's service is running now: its running experiments run "
                         "until now (without it they end at the grid's last start or finish, "
                         "which is right for a stopped service to within one experiment)")
    ap.add_argument("--projected", action="store_true",
                    help="also project the remaining trials at the measured rates")
    a = ap.parse_args()
    con = sqlite3.connect(f"file:{a.db}?mode=ro", uri=True)
    row = con.execute("select id, name from grids where id = ? or name = ?",
                      (a.grid if a.grid.isdigit() else -1, a.grid)).fetchone()
    if row is None:
        raise SystemExit(f"no grid {a.grid!r} in {a.db}")
    grid_id, name = row
    exps = con.execute(
        "select id, body, controller, state, trials_total, trials_done, started_at, "
        "finished_at from experiments where grid_id = ?", (grid_id,)).fetchall()
    print(f"grid {grid_id} ({name}): {len(exps)} experiments")
    by_state: dict[str, int] = defaultdict(int)
    for e in exps:
        by_state[e[3]] += 1
    print("  states: " + ", ".join(f"{k} {v}" for k, v in sorted(by_state.items())))
    stamps = [_t(x) for e in exps for x in (e[6], e[7]) if x is not None]
    now = datetime.now() if a.running or not stamps else max(stamps)
    intervals = []
    for e in exps:
        start, end = _t(e[6]), _t(e[7])
        if start is not None:
            intervals.append((start, end or now))
    segs = segments(intervals)
    active = sum((b - a).total_seconds() for a, b in segs)
    for a_, b_ in segs:
        print(f"  segment {a_:%Y-%m-%d %H:%M:%S} - {b_:%H:%M:%S}: "
              f"{(b_ - a_).total_seconds() / 60:.1f} min")
    print(f"  active wall time {active / 3600:.3f} h ({active / 60:.1f} min)")
    done = [e for e in exps if e[3] == "completed" and e[6] and e[7]]
    own = sum((_t(e[7]) - _t(e[6])).total_seconds() for e in done)
    print(f"  completed experiments' own durations: {own / 3600:.3f} h in all "
          f"({len(done)} experiments)")
    parts = con.execute(
        "select e.controller, count(*), sum(t.wall_physics), sum(t.wall_controller), "
        "sum(coalesce(t.wall_learner, 0)) from trials t join experiments e on "
        "e.id = t.experiment_id where e.grid_id = ? group by e.controller", (grid_id,)).fetchall()
    durations: dict[str, list[float]] = defaultdict(list)
    for e in done:
        durations[e[2]].append((_t(e[7]) - _t(e[6])).total_seconds())
    print("  per controller: experiments' mean duration; trials' controller and learner "
          "seconds over their physics")
    for controller, n, phys, ctrl, learn in parts:
        d = durations.get(controller, [])
        mean = f"{sum(d) / len(d):6.1f} s" if d else "     -"
        print(f"    {controller:24s} {mean} ({len(d)} done), {n} trials, physics "
              f"{phys / n:.3f} s a trial, controller {ctrl / phys:.3f}x, "
              f"learner {learn / phys:.3f}x")
    if a.projected and not done:
        print("  projected: no experiment has finished yet, nothing to project from")
    elif a.projected:
        rate: dict[tuple[str, str], list[float]] = defaultdict(list)
        for e in done:
            rate[(e[1], e[2])].append((_t(e[7]) - _t(e[6])).total_seconds() / e[4])
        left = 0.0
        for e in exps:
            if e[3] == "completed":
                continue
            per = rate.get((e[1], e[2])) or [x for (b, _), v in rate.items() if b == e[1]
                                             for x in v] or [x for v in rate.values() for x in v]
            left += (e[4] - (e[5] or 0)) * sum(per) / len(per)
        busy = sum((b - a_).total_seconds() for a_, b in intervals)
        workers = max(1, round(busy / active)) if active else 1
        print(f"  projected: {left / 3600 / workers:.2f} h more on {workers} workers "
              f"(each remaining trial at the mean rate of finished experiments like it)")


if __name__ == "__main__":
    main()
