"""``nursery compare GRID GRID...``: several grids' conditions side by side.

Prints what ``GET /api/v1/compare`` answers: the grids and their labels, the mean
best-so-far curve at a few trial numbers, the end values per body and condition and
the comparisons over bodies and per body (t-test with Holm's correction).
"""

from __future__ import annotations

import argparse
import json
from typing import Any

from api.cli.errors import UsageError
from api.cli.parsing import add_command
from api.client import DEFAULT_URL

API = "/api/v1"
#: Where along the budget the curve table samples the mean best-so-far fitness.
CURVE_FRACTIONS = (0.1, 0.25, 0.5, 0.75, 1.0)


def register(subs: argparse._SubParsersAction) -> None:
    p = add_command(subs, "compare", "compare the conditions of several grids, by body",
                    "Compares the conditions (controller, learner, variant) of several grids "
                    "body by body: mean best-so-far curves, end values, and t-tests over "
                    "bodies and per body with Holm's correction (GET /api/v1/compare).")
    p.add_argument("grids", nargs="+", type=int, metavar="GRID", help="two or more grid ids")
    p.add_argument("--bodies", nargs="+", help="bodies to match (default: those every grid has)")
    p.add_argument("--truncate", action="store_true",
                   help="grids with different trial counts: compare the first trials of each")
    p.add_argument("--kind", choices=["best", "raw"], default="best",
                   help="curves of the best so far, or of each trial's own fitness")
    p.add_argument("-f", "--format", choices=["table", "json"], default="table",
                   help="output format")
    p.add_argument("--url", help=f"the service (default: NURSERY_URL, else {DEFAULT_URL})")
    p.set_defaults(handler=_compare)


def _num(x: Any) -> str:
    from service.analysis.numbers import format_number

    return format_number(x)


def _condition(c: dict[str, Any]) -> str:
    return f"{c['controller']}/{c['learner']}/{c.get('variant') or '-'}"


def _curve_lines(curves: dict[str, Any], trials: int) -> list[str]:
    marks = sorted({max(1, round(f * trials)) for f in CURVE_FRACTIONS})
    head = f"  {'body':10} {'condition':36}" + "".join(f"{'t=' + str(m):>10}" for m in marks)
    lines = ["Mean best-so-far fitness at trial t:" if curves["kind"] == "best"
             else "Mean fitness at trial t:", head]
    for c in curves["curves"]:
        at = dict(zip(c["trials"], c["mean"], strict=True))
        cells = "".join(f"{_num(at.get(m)):>10}" for m in marks)
        lines.append(f"  {c['body']:10} {_condition(c):36}{cells}")
    return lines


def _test_cells(result: dict[str, Any]) -> str:
    t = result.get("t_test", {})
    if t.get("status") != "ok":
        return f"{'not enough data':>40}"
    d = result.get("cohens_d_pooled") or result.get("cohens_d") or {}
    return (f"{_num(t['t']):>8} {_num(t['p']):>9} {_num(t.get('p_holm')):>9}"
            f"{t.get('holm_stars', ''):>4} {_num(d.get('d')):>8}")


def compare_lines(got: dict[str, Any]) -> list[str]:
    """The comparison as text, as ``nursery compare`` prints it."""
    lines = ["Grids:"]
    for g in got["grids"]:
        variants = f", variants {', '.join(g['variants'])}" if g["variants"] else ""
        lines.append(f"  {g['label']:5} grid {g['id']} {g['name']!r}: {g['trials']} trials of "
                     f"{g['trial_seconds']:g} s, learners {', '.join(g['learners'])}, "
                     f"servo {g['servo']}{variants}")
    cut = " (truncated to the shortest grid)" if got["truncated"] else ""
    lines += [f"Bodies: {', '.join(got['bodies'])}; trials compared: {got['trials']}{cut}", ""]
    lines += _curve_lines(got["curves"], got["trials"]) + [""]
    stats = got["stats"]
    lines.append("End value per body and condition (mean ± SD, n):")
    for g in stats["groups"]:
        lines.append(f"  {g['body']:10} {_condition(g):36} {_num(g['mean']):>9} ± "
                     f"{_num(g['std']):<9} n={g['n']}")
    header = (f"  {'a':36} {'b':36} {'t':>8} {'p':>9} {'p Holm':>9}{'':4} {'d':>8}")
    lines += ["", "Over bodies (paired t-test on per-body means):", header]
    for c in stats["grouped"]:
        lines.append(f"  {_condition(c['a']):36} {_condition(c['b']):36} {_test_cells(c)}")
    lines += ["", "Per body (independent t-test):", "  body       " + header.strip()]
    for c in stats["per_body"]:
        lines.append(f"  {c['body']:10} {_condition(c['a']):36} {_condition(c['b']):36} "
                     f"{_test_cells(c)}")
    if stats.get("partial"):
        lines += ["", "partial: some experiments have not finished their trials yet"]
    return lines


def _compare(args: argparse.Namespace) -> int:
    from api.cli.client import Client, ClientSettings

    if len(set(args.grids)) != len(args.grids):
        raise UsageError("compare: a grid is named twice")
    if len(args.grids) < 2:
        raise UsageError("compare: name at least two grids")
    settings = ClientSettings()
    client = Client(args.url or settings.url, settings.token, timeout=300.0)
    params: dict[str, Any] = {"grids": ",".join(map(str, args.grids)), "kind": args.kind}
    if args.bodies:
        params["bodies"] = ",".join(args.bodies)
    if args.truncate:
        params["truncate"] = "true"
    got = client.get(f"{API}/compare", **params)
    if args.format == "json":
        print(json.dumps(got, indent=2))
    else:
        print("\n".join(compare_lines(got)))
    return 0
