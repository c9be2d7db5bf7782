"""Does the ``fast`` physics preset reach the thesis physics' conclusions?

Runs one small grid twice, at ``physics: thesis`` and ``physics: fast`` (the same bodies,
controllers, runs and paired seeds, ``service.grids.derive_seed``), each experiment in
this process (``service.local_run``, the records a service run would give). Then, per
body:

* end values: is each preset's mean end value (best fitness) of every controller
  within the other preset's 95 % t confidence interval?
* significance: within each preset, which pairs of controllers differ (the service's
  end-value statistics, ``service.analysis.end_value_stats``: t-test, Holm-corrected
  over the per-body pairs, p < 0.05)? Are they the same pairs in both presets?

Prints one line per group and pair, and the verdict ("agree" when both checks hold on
every body).

    .venv/bin/python bench/science_physics.py [--bodies spider gecko] [--runs 5]

``--stored THESIS.db FAST.db`` runs nothing and compares two grids already run (e.g. by
``nursery reproduce`` and ``nursery reproduce --physics fast``): each file's first grid,
read-only, its experiments' physics preset as recorded.
"""

from __future__ import annotations

import argparse
import math
import sqlite3
import time
from typing import Any

import numpy as np
from scipy import stats as sps

from service.analysis import end_value_stats
from service.grids import derive_seed
from service.local_run import make_spec, run_local

PRESETS = ("thesis", "fast")
ALPHA = 0.05


def run_grid(args: argparse.Namespace) -> list[dict[str, Any]]:
    """Trial rows of every (preset, body, controller, run), the preset as the variant."""
    rows: list[dict[str, Any]] = []
    eid = 0
    for body in args.bodies:
        for run in range(args.runs):
            seed = derive_seed(args.seed, body, run)
            for controller in args.controllers:
                for preset in PRESETS:
                    eid += 1
                    spec = make_spec(body=body, controller=controller, learner="bo", seed=seed,
                                     trials=args.trials, trial_seconds=args.trial_seconds,
                                     learner_options={"n_init": args.n_init}, physics=preset)
                    t0 = time.perf_counter()
                    summary = run_local(spec)
                    rows += [{"experiment_id": eid, "body": body, "controller": controller,
                              "learner": "bo", "variant": preset, "run": run,
                              "number": r.number, "fitness": r.fitness}
                             for r in summary.records]
                    print(f"  {body} {controller} run {run} {preset}: best "
                          f"{summary.best.fitness:.3f} m^2 ({time.perf_counter() - t0:.0f} s)",
                          flush=True)
    return rows


def stored_rows(thesis_db: str, fast_db: str) -> list[dict[str, Any]]:
    """Trial rows of the first grid of each file, the file's preset as the variant."""
    rows: list[dict[str, Any]] = []
    for preset, path in zip(PRESETS, (thesis_db, fast_db), strict=True):
        con = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
        recorded = {p or "thesis" for (p,) in con.execute(
            "SELECT DISTINCT physics FROM experiments WHERE grid_id = "
            "(SELECT min(id) FROM grids)")}
        if recorded != {preset}:
            raise SystemExit(f"{path}: its first grid ran physics {sorted(recorded)}, "
                             f"expected {preset}")
        rows += [{"experiment_id": f"{preset}:{eid}", "body": body, "controller": controller,
                  "learner": learner, "variant": preset, "run": run, "number": number,
                  "fitness": fitness}
                 for eid, body, controller, learner, run, number, fitness in con.execute(
                     "SELECT e.id, e.body, e.controller, e.learner, e.run, t.number, "
                     "t.fitness FROM trials t JOIN experiments e ON e.id = t.experiment_id "
                     "WHERE e.grid_id = (SELECT min(id) FROM grids) AND e.state = 'completed'")]
        con.close()
    return rows


def ci95(values: list[float]) -> tuple[float, float, float]:
    """Mean and two-sided 95 % t interval."""
    v = np.asarray(values, dtype=float)
    mean = float(v.mean())
    half = float(sps.t.ppf(0.975, len(v) - 1) * v.std(ddof=1) / math.sqrt(len(v)))
    return mean, mean - half, mean + half


def compare_end_values(rows: list[dict[str, Any]]) -> bool:
    """Per (body, controller): each preset's mean within the other's 95 % CI."""
    groups = end_value_stats(rows).groups
    values = {(g.body, g.controller, g.variant): g.values for g in groups}
    ok = True
    print("\nend values (best F, m^2): mean [95 % CI]")
    for body, controller in sorted({(b, c) for b, c, _ in values}):
        if any(len(values.get((body, controller, p), ())) < 2 for p in PRESETS):
            ok = False
            print(f"  {body:7} {controller:12} fewer than 2 finished runs in a preset")
            continue
        t_mean, t_lo, t_hi = ci95(values[(body, controller, "thesis")])
        f_mean, f_lo, f_hi = ci95(values[(body, controller, "fast")])
        inside = t_lo <= f_mean <= t_hi and f_lo <= t_mean <= f_hi
        ok &= inside
        print(f"  {body:7} {controller:12} thesis {t_mean:6.3f} [{t_lo:6.3f}, {t_hi:6.3f}]  "
              f"fast {f_mean:6.3f} [{f_lo:6.3f}, {f_hi:6.3f}]  "
              f"{'each within the other' if inside else 'OUTSIDE'}")
    return ok


def significant_pairs(rows: list[dict[str, Any]], preset: str) -> dict[tuple, float | None]:
    """(body, controller a, controller b) -> Holm-corrected t-test p, within one preset."""
    mine = [r for r in rows if r["variant"] == preset]
    out = {}
    for c in end_value_stats(mine).per_body:
        out[(c.body, c.a[0], c.b[0])] = getattr(c.result.t_test, "p_holm", None)
    return out


def _p(p: float | None) -> str:
    return "n/a" if p is None else f"{p:.4f}"


def compare_significance(rows: list[dict[str, Any]]) -> bool:
    """Whether the same controller pairs differ (Holm p < 0.05) in both presets."""
    p = {preset: significant_pairs(rows, preset) for preset in PRESETS}
    ok = True
    print("\ncontroller pairs per body: t-test p (Holm), thesis vs fast")
    for key in sorted(p["thesis"]):
        pt, pf = p["thesis"][key], p["fast"].get(key)
        st, sf = (x is not None and x < ALPHA for x in (pt, pf))
        ok &= st == sf
        print(f"  {key[0]:7} {key[1]} vs {key[2]}: thesis {_p(pt)}{' *' if st else ''}, "
              f"fast {_p(pf)}{' *' if sf else ''}  {'same' if st == sf else 'DIFFERENT'}")
    return ok


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bodies", nargs="+", default=["spider", "gecko"])
    ap.add_argument("--controllers", nargs="+",
                    default=["open_loop", "imc_vanilla"])
    ap.add_argument("--runs", type=int, default=4)
    ap.add_argument("--trials", type=int, default=20)
    ap.add_argument("--n-init", type=int, default=8)
    ap.add_argument("--trial-seconds", type=float, default=10.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--stored", nargs=2, metavar=("THESIS_DB", "FAST_DB"),
                    help="compare two grids already run instead of running one")
    args = ap.parse_args()
    t0 = time.perf_counter()
    if args.stored:
        print(f"stored grids: thesis {args.stored[0]}, fast {args.stored[1]}")
        rows = stored_rows(*args.stored)
    else:
        print(f"grid: {args.bodies} x {args.controllers} x {args.runs} runs x {PRESETS}, "
              f"bo, {args.trials} trials (n_init {args.n_init}) of {args.trial_seconds:g} s, "
              f"seed {args.seed}")
        rows = run_grid(args)
    ends_ok = compare_end_values(rows)
    sig_ok = compare_significance(rows)
    verdict = "agree" if ends_ok and sig_ok else "disagree"
    print(f"\nverdict: the presets {verdict} (end values "
          f"{'within' if ends_ok else 'NOT all within'} each other's 95 % CI; significant "
          f"pairs {'the same' if sig_ok else 'NOT the same'}); wall "
          f"{time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
