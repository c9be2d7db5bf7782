"""``nursery reproduce``: the thesis' grid, its retest and its report, in one command.

Default: the full grid (6 bodies x 3 controllers x 10 runs x 300 trials of 60 s). With no
``--url`` the service runs embedded in this process (local Ray, the SQLite file of
``NURSERY_DB_URL`` or ``nursery.db``) for as long as the command runs; an interrupted
run resumes where it stopped when started again with the same database (the grid is
found again by its name).
"""

from __future__ import annotations

import argparse
import contextlib
import socket
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from api.cli.analysis import follow_job
from api.cli.client import Client, ClientSettings
from api.cli.errors import CliError, UsageError
from api.cli.parsing import add_command
from api.cli.progress import ProgressBar
from service import vocabulary

API = "/api/v1"
THESIS_BODIES = list(vocabulary.THESIS_BODIES)
THESIS_CONTROLLERS = ["open_loop", "imc_vanilla", "imc_reservoir"]
FIGURES = ("curves", "end_values", "retest")


def register(subs: argparse._SubParsersAction) -> None:
    p = add_command(subs, "reproduce", "run the thesis' grid, its noise retest and report",
                    "Runs the thesis' grid (6 bodies x 3 controllers x 10 runs x 300 trials "
                    "of 60 s by default), its noise retest and its report, into --out. "
                    "Without --url the service runs in this process (NURSERY_DB_URL, else "
                    "nursery.db); run again with the same database, it resumes the grid.")
    p.add_argument("--bodies", nargs="+", default=THESIS_BODIES, help="the bodies")
    p.add_argument("--controllers", nargs="+", default=THESIS_CONTROLLERS,
                   help="the controllers")
    p.add_argument("--learners", nargs="+", default=["bo"], help="the learners")
    p.add_argument("--runs", type=int, default=10, help="runs (seeds) per condition")
    p.add_argument("--trials", type=int, default=300, help="trials per experiment")
    p.add_argument("--trial-seconds", type=float, default=60.0,
                   help="simulated seconds per trial")
    p.add_argument("--seed", type=int, default=0, help="the grid's seed")
    p.add_argument("--servo", default="position",
                   help="servo model: position or revolve (the thesis' simulator)")
    p.add_argument("--physics", default="thesis", choices=vocabulary.PHYSICS_PRESETS,
                   help="physics preset: thesis (0.005 s steps) or fast (12 steps per "
                        "control period; docs/reproduce.md checks its conclusions)")
    p.add_argument("--sigma", type=float, default=0.05, help="retest noise, 0..1")
    p.add_argument("--repeats", type=int, default=5,
                   help="noise streams per retested trial, 1-50")
    p.add_argument("--retest-all", action="store_true",
                   help="retest all controllers, not only open loop and the better IMC")
    p.add_argument("--name", help="grid name (default: derived from the settings)")
    p.add_argument("--out", default="reproduce", help="folder for the report")
    p.add_argument("--url", help="use a running service instead of an embedded one")
    p.set_defaults(handler=_reproduce)


def grid_request(args: argparse.Namespace) -> dict[str, Any]:
    """The grid to submit; its default name encodes its settings so a rerun finds it."""
    if args.runs < 1 or args.trials < 1 or args.trial_seconds <= 0:
        raise UsageError("--runs, --trials and --trial-seconds must be positive")
    if not 0 <= args.sigma <= 1:
        raise UsageError("--sigma must lie within 0..1")
    if not 1 <= args.repeats <= 50:
        raise UsageError("--repeats must lie within 1..50")
    name = args.name or (
        f"reproduce b{len(args.bodies)} c{len(args.controllers)} r{args.runs} "
        f"t{args.trials}x{args.trial_seconds:g}s seed{args.seed}"
        + ("" if args.servo == "position" else f" servo {args.servo}")
        + ("" if args.physics == "thesis" else f" physics {args.physics}")
    )
    return {"name": name, "bodies": args.bodies, "controllers": args.controllers,
            "learners": args.learners, "runs": args.runs, "trials": args.trials,
            "trial_seconds": args.trial_seconds, "seed": args.seed, "servo": args.servo,
            "physics": args.physics}


def retest_controllers(stats: dict[str, Any], controllers: list[str], everyone: bool) -> list[str]:
    """Open loop against the better IMC (higher mean end value over bodies), as the thesis."""
    if everyone or "open_loop" not in controllers:
        return list(controllers)
    imcs = [c for c in controllers if c.startswith("imc_")]
    if len(imcs) <= 1:
        return list(controllers)
    means: dict[str, list[float]] = {c: [] for c in imcs}
    for group in stats.get("groups", []):
        c = group.get("controller")
        if c in means and group.get("mean") is not None:
            means[c].append(group["mean"])
    best = max(imcs, key=lambda c: sum(means[c]) / len(means[c]) if means[c] else float("-inf"))
    return ["open_loop", best]


@contextlib.contextmanager
def embedded_service() -> Iterator[str]:
    """The service in this process on a free loopback port, for the command's duration."""
    import uvicorn

    from api.app import create_app
    from service.settings import Settings

    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    port = sock.getsockname()[1]
    sock.close()
    app = create_app(Settings())
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port,
                                           log_level="warning"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 120
    while not server.started:
        if not thread.is_alive() or time.monotonic() > deadline:
            raise CliError("the embedded service did not start")
        time.sleep(0.1)
    try:
        yield f"http://127.0.0.1:{port}"
    finally:
        server.should_exit = True
        thread.join(60)


def _find_or_submit(client: Client, request: dict[str, Any]) -> int:
    for g in client.grids():  # every page: a grid past the first page is found too
        if g["name"] == request["name"]:
            print(f"grid {g['id']} ({request['name']}) found: resuming it")
            return int(g["id"])
    created = client.post(f"{API}/grids", request)
    print(f"grid {created['id']} ({request['name']}): {len(created['experiment_ids'])} "
          "experiments queued")
    return int(created["id"])


def _follow(client: Client, grid_id: int) -> dict[str, Any]:
    start = time.monotonic()
    first = client.get(f"{API}/grids/{grid_id}")
    bar = ProgressBar(first["trials_total"])
    done0 = first["trials_done"]
    try:
        while True:
            g = client.get(f"{API}/grids/{grid_id}")
            elapsed = time.monotonic() - start
            # time left from this run's own rate (trials already done do not count)
            rate_done = max(g["trials_done"] - done0, 0)
            scaled = elapsed * (g["trials_done"] / rate_done) if rate_done else elapsed
            active = bool(g["states"]["queued"] or g["states"]["running"])
            bar.update(g["trials_done"], scaled, None, label=f"grid {grid_id}: ", active=active)
            if not active:
                return g
            time.sleep(2.0)
    finally:
        bar.close()


def _reproduce(args: argparse.Namespace) -> int:
    request = grid_request(args)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    settings = ClientSettings()
    with contextlib.ExitStack() as stack:
        url = args.url or stack.enter_context(embedded_service())
        # the figures and reports of a large grid take a while to make
        client = Client(url, settings.token, timeout=600.0)
        grid_id = _find_or_submit(client, request)
        grid = _follow(client, grid_id)
        states = grid["states"]
        if states["failed"] or states["cancelled"]:
            print(f"warning: {states['failed']} failed and {states['cancelled']} cancelled "
                  "experiments are left out of the analysis")
        stats = client.get(f"{API}/grids/{grid_id}/stats")
        chosen = retest_controllers(stats, args.controllers, args.retest_all)
        print(f"retest: {', '.join(chosen)} with sigma {args.sigma}, {args.repeats} repeats")
        job = client.post(f"{API}/grids/{grid_id}/retest", {"sigma": args.sigma,
                                                             "controllers": chosen,
                                                             "repeats": args.repeats})
        follow_job(client, job)  # a job on the service: waited for, its replays counted
        for name in FIGURES:
            for fmt in ("png", "svg"):
                data = client.get_bytes(f"{API}/grids/{grid_id}/figures/{name}.{fmt}")
                (out / f"{name}.{fmt}").write_bytes(data)
        (out / "report.md").write_text(
            client.get_text(f"{API}/grids/{grid_id}/report", format="markdown",
                            figures="relative"))
        (out / "report.html").write_text(
            client.get_text(f"{API}/grids/{grid_id}/report", format="html",
                            figures="relative"))
    print(f"report written to {out}/report.md and {out}/report.html")
    return 0
