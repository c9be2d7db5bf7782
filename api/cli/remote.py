"""The CLI commands that talk to a running service over REST.

``serve`` starts one; ``submit``, ``status``, ``grids``, ``experiments``, ``trials``, ``export``,
``cancel``, ``resume``, ``extend``, ``curves``, ``stats``, ``retest`` and ``report`` use it.
Importing this module imports httpx and PyYAML, nothing of the service's numerics or
physics (``serve`` imports the service when it runs).
"""

from __future__ import annotations

import argparse
import csv
import datetime as dt
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import httpx
import yaml

from api.bodyfiles import upload_body_files
from api.cli.client import Client, ClientSettings
from api.cli.errors import CliError, UsageError
from api.cli.parsing import add_command
from api.cli.progress import LiveLines, ProgressBar, format_seconds
from api.client import DEFAULT_URL, ConflictError, JobFailed
from service.analysis.numbers import format_number  # plain Python: the package loads lazily
from service.yamlfiles import RepeatedKey, load_unique_yaml

API = "/api/v1"
#: The most replays per experiment a retest may ask for (as the service checks).
MAX_REPEATS = 50
STATES = ("queued", "running", "completed", "failed", "cancelled")
#: ``nursery export``: the format a file's suffix stands for.
EXPORT_SUFFIXES = {".csv": "csv", ".parquet": "parquet", ".pq": "parquet", ".json": "json"}
#: The most grids one export may cover (as the service checks).
MAX_EXPORT_GRIDS = 20
#: Rows per JSON page an export asks for (the service's largest page).
EXPORT_PAGE = 10_000
#: Seconds between two looks at the service while following a grid.
POLL_SECONDS = 2.0
URL_HELP = f"the service (default: NURSERY_URL, else {DEFAULT_URL})"


def register(subs: argparse._SubParsersAction) -> None:
    serve = add_command(subs, "serve", "start the service (REST API, dashboard, dispatcher)",
                        "Starts the service in this process: the REST API under /api/v1, "
                        "the dashboard at /, and the dispatcher that runs queued experiments "
                        "on Ray. Its settings come from NURSERY_* variables (docs/service.md).")
    serve.add_argument("--host", help="listen address (default: NURSERY_HOST, else 127.0.0.1)")
    serve.add_argument("--port", type=int, help="port (default: NURSERY_PORT, else 8000)")
    serve.set_defaults(handler=_serve)

    def client_parser(name: str, summary: str, description: str) -> argparse.ArgumentParser:
        p = add_command(subs, name, summary, description)
        p.add_argument("--url", help=URL_HELP)
        return p

    p = client_parser("submit", "submit a grid from a YAML or JSON file",
                      "Queues a grid of experiments described by a YAML or JSON file "
                      "(examples/*.yaml). A bodies entry may be a body file beside it "
                      "(bodies/crab.yaml): it is registered under its stem first, or the body "
                      "stored under that name is used when its YAML is the same.")
    p.add_argument("file", help="the grid file (YAML or JSON)")
    p.add_argument("--wait", action="store_true",
                   help="follow its progress until it ends; then exit 1 if any experiment "
                        "failed, 3 if any was cancelled (and none failed), else 0")
    p.set_defaults(handler=_submit)

    p = client_parser("status", "progress of every grid, or of one grid and its experiments",
                      "The progress of every grid, or of one grid and each of its "
                      "experiments: trials done, states, and the time left while work "
                      "remains. --watch follows it: redrawn on a terminal, one timestamped "
                      "line per change when piped.")
    p.add_argument("grid", nargs="?", type=int, help="one grid's id (default: every grid)")
    p.add_argument("--watch", action="store_true", help="follow it until the grid(s) end")
    p.add_argument("--interval", type=float, default=POLL_SECONDS,
                   help="seconds between looks with --watch")
    p.set_defaults(handler=_status)

    p = client_parser("grids", "list the grids with their progress",
                      "Lists every grid (all pages), oldest first: its trials done, the "
                      "states of its experiments and, while work remains, the time left.")
    p.add_argument("-f", "--format", choices=["table", "json"], default="table",
                   help="output format")
    p.set_defaults(handler=_grids)

    p = client_parser("experiments", "list experiments",
                      "Lists experiments (all pages), of one grid or in one state.")
    p.add_argument("--grid", type=int, help="only this grid's")
    p.add_argument("--state", choices=STATES, help="only those in this state")
    p.add_argument("-f", "--format", choices=["table", "json", "csv"], default="table",
                   help="output format")
    p.set_defaults(handler=_experiments)

    p = client_parser("trials", "the trials of one experiment",
                      "The trials of one experiment: fitness, D_dir, D_dev, tracking error, "
                      "best so far and MuJoCo's unstable-physics count.")
    p.add_argument("experiment", type=int, help="the experiment's id")
    p.add_argument("-f", "--format", choices=["table", "json", "csv"], default="table",
                   help="output format (csv and json: every column, the parameters too)")
    p.set_defaults(handler=_trials)

    p = client_parser("export", "every trial of one or more grids as one table, one row a trial",
                      "Writes every trial of one or more grids as one tidy table, one row a "
                      "trial (CSV, Parquet or JSON), streamed to FILE.")
    p.add_argument("grids", nargs="+", type=int, metavar="GRID",
                   help=f"grid ids (at most {MAX_EXPORT_GRIDS})")
    p.add_argument("-o", "--out", required=True, metavar="FILE",
                   help="where to write it: FILE.csv, FILE.parquet or FILE.json")
    p.add_argument("-f", "--format", choices=["csv", "parquet", "json"],
                   help="the format (default: from FILE's suffix)")
    p.set_defaults(handler=_export)

    for action, text in (("cancel", "Cancels a queued or running experiment."),
                         ("resume", "Queues a cancelled or failed experiment again, from its "
                                    "last stored trial.")):
        p = client_parser(action, f"{action} an experiment", text)
        p.add_argument("experiment", type=int, help="the experiment's id")
        p.set_defaults(handler=_action, action=action)
    p = client_parser("extend", "add trials to an experiment",
                      "Adds trials to an experiment's budget; a finished one is queued again "
                      "and goes on from its last trial.")
    p.add_argument("experiment", type=int, help="the experiment's id")
    p.add_argument("trials", type=int, help="trials to add (at least 1)")
    p.set_defaults(handler=_extend)

    p = client_parser("curves", "learning curves of a grid (JSON)",
                      "The learning curves of a grid, as JSON: per body and condition the "
                      "mean over runs at each trial, with its band.")
    p.add_argument("grid", type=int, help="the grid's id")
    p.add_argument("--kind", choices=["best", "raw"], default="best",
                   help="best so far, or each trial's own fitness")
    p.set_defaults(handler=_analysis, what="curves")
    p = client_parser("stats", "the thesis' statistics of a grid (JSON)",
                      "The thesis' statistics of a grid's end values, as JSON: per body and "
                      "condition, and the tests between conditions (Holm-corrected).")
    p.add_argument("grid", type=int, help="the grid's id")
    p.set_defaults(handler=_analysis, what="stats")
    p = client_parser("retest", "run (--sigma) or show (--at) the noise retest of a grid",
                      "The noise retest of a grid: replays each experiment's best "
                      "trial with sensor and actuator noise. --sigma starts one (a job on "
                      "the service, followed with a progress line); without it the stored "
                      "one is shown.")
    p.add_argument("grid", type=int, help="the grid's id")
    p.add_argument("--sigma", type=float, help="start a retest with this noise (0..1)")
    p.add_argument("--repeats", type=int,
                   help=f"replays per experiment with --sigma (1-{MAX_REPEATS}, default 5)")
    p.add_argument("--controllers", nargs="+", help="controllers to retest (default all)")
    p.add_argument("--at", type=float, metavar="SIGMA",
                   help="show the stored retest at this sigma (default: the newest)")
    p.add_argument("--no-wait", action="store_true",
                   help="with --sigma: print the retest job's id (-f json: the job) and "
                        "exit, instead of following the job (GET /api/v1/jobs/ID)")
    p.add_argument("-f", "--format", choices=["table", "json"], default="table",
                   help="output format")
    p.set_defaults(handler=_retest)
    p = client_parser("report", "the grid's report: settings, provenance, tables, figures "
                                "(Markdown, or HTML with --html)",
                      "The grid's report: its settings and provenance, the statistics' "
                      "tables and the figures, as Markdown (or HTML with --html), printed "
                      "or written with --out.")
    p.add_argument("grid", type=int, help="the grid's id")
    p.add_argument("--html", action="store_true",
                   help="HTML (one styled page) instead of Markdown")
    p.add_argument("--out", metavar="DIR|FILE",
                   help="a folder: report.md (report.html with --html) and curves.png, "
                        "end_values.png, retest.png beside it; FILE.md or FILE.html: that one "
                        "file, the HTML with its figures inside (default: print it)")
    p.add_argument("--sigma", type=float, help="the retest to show (default: the newest)")
    p.set_defaults(handler=_report)


def _client(args: argparse.Namespace) -> Client:
    settings = ClientSettings()
    return Client(args.url or settings.url, settings.token)


def _serve(args: argparse.Namespace) -> int:
    from api.app import serve
    from service.settings import Settings

    overrides = {k: v for k, v in (("host", args.host), ("port", args.port)) if v is not None}
    try:
        settings = Settings(**overrides)
    except ValueError as exc:
        raise UsageError(" ".join(str(exc).split())) from None
    serve(settings)  # says where it serves once its port is bound
    return 0


def load_grid_file(path: str) -> dict[str, Any]:
    """A grid request from a YAML or JSON file (JSON is YAML, so one parser reads both)."""
    file = Path(path)
    if not file.is_file():
        raise UsageError(f"no such file: {path}")
    try:
        data = load_unique_yaml(file.read_text())
    except RepeatedKey as exc:
        raise UsageError(f"{path}: {exc}; name each variant and option once") from None
    except yaml.YAMLError as exc:
        raise UsageError(f"{path}: not YAML or JSON ({' '.join(str(exc).split())})") from None
    if not isinstance(data, dict):
        raise UsageError(f"{path}: a grid file must be a mapping (name, bodies, controllers...)")
    return data


def _submit(args: argparse.Namespace) -> int:
    grid = load_grid_file(args.file)
    client = _client(args)
    try:
        grid, notes = upload_body_files(client, grid, Path(args.file).parent)
    except FileNotFoundError as exc:
        raise UsageError(f"{args.file}: {exc}") from None
    except ConflictError as exc:  # a different body holds a body file's name: nothing sent
        raise UsageError(f"{args.file}: {exc}") from None
    except OSError as exc:
        raise UsageError(f"{args.file}: cannot read a body file: {exc}") from None
    for note in notes:
        print(note)
    created = client.post(f"{API}/grids", grid)
    print(f"grid {created['id']}: {len(created['experiment_ids'])} experiments queued")
    for warning in created.get("warnings", []):
        print(f"warning: {warning}", file=sys.stderr)
    if args.wait:
        sys.stdout.flush()
        return _ended(_watch(client, created["id"], interval=POLL_SECONDS,
                             experiments=False)[0])
    return 0


#: ``submit --wait``: the exit status of a grid that ended with failed or cancelled
#: experiments (any failed: 1; else any cancelled: 3).
EXIT_FAILED, EXIT_CANCELLED = 1, 3


def _ended(g: dict[str, Any]) -> int:
    """The exit status of a grid that has ended, with one line on stderr unless 0."""
    failed, cancelled = g["states"]["failed"], g["states"]["cancelled"]
    if not failed and not cancelled:
        return 0
    parts = [f"{n} {what}" for n, what in ((failed, "failed"), (cancelled, "cancelled")) if n]
    print(f"error: grid {g['id']} ended with {' and '.join(parts)} of {g['experiments']} "
          f"experiments (nursery status {g['id']})", file=sys.stderr)
    return EXIT_FAILED if failed else EXIT_CANCELLED


def _bar(done: int, total: int, width: int = 24) -> str:
    filled = int(width * done / total) if total else width
    return "#" * filled + "-" * (width - filled)


def _active(g: dict[str, Any]) -> bool:
    """Whether work remains: an experiment of the grid is queued or running."""
    return bool(g["states"].get("queued") or g["states"].get("running"))


def _grid_line(g: dict[str, Any], elapsed_rate: float | None = None) -> str:
    """A grid in one line; its name whole (padded, never cut), and the time left from
    ``elapsed_rate`` (trials a second) only while work remains."""
    states = ", ".join(f"{v} {k}" for k, v in g["states"].items() if v)
    left = ""
    if elapsed_rate and _active(g) and g["trials_done"] < g["trials_total"]:
        left = f" left {format_seconds((g['trials_total'] - g['trials_done']) / elapsed_rate)}"
    return (f"grid {g['id']:>4} {g['name']:24} [{_bar(g['trials_done'], g['trials_total'])}]"
            f" {g['trials_done']}/{g['trials_total']} trials ({states}){left}")


def _experiment_line(e: dict[str, Any]) -> str:
    best = format_number(e["best_fitness"])
    reason = f"  {e['reason']}" if e.get("reason") else ""
    return (f"  exp {e['id']:>5} {e['body']:8} {e['controller']:13} {e['learner']:6} "
            f"run {e['run']:<3} {e['state']:9} [{_bar(e['trials_done'], e['trials_total'], 16)}]"
            f" {e['trials_done']}/{e['trials_total']} best {best}{reason}")


def rate_since_created(g: dict[str, Any], now: dt.datetime | None = None) -> float | None:
    """Trials per second since the grid was created: a snapshot's estimate of the rate
    (``--watch`` measures it instead)."""
    created = dt.datetime.fromisoformat(g["created_at"])
    if created.tzinfo is None:
        created = created.replace(tzinfo=dt.UTC)
    elapsed = ((now or dt.datetime.now(dt.UTC)) - created).total_seconds()
    return g["trials_done"] / elapsed if g["trials_done"] and elapsed > 0 else None


def _print_status(client: Client, grid: int | None, rates: dict[int, float] | None = None) -> bool:
    """Prints the status; True while something is queued or running."""
    rates = rates or {}
    if grid is None:
        grids = client.grids()  # every page
        if not grids:
            print("no grids yet: nursery submit GRID.yaml")
        for g in grids:
            print(_grid_line(g, rates.get(g["id"]) or rate_since_created(g)))
        return any(_active(g) for g in grids)
    g = client.get(f"{API}/grids/{grid}")
    print(_grid_line(g, rates.get(g["id"]) or rate_since_created(g)))
    for e in client.experiments(grid=grid):  # every page
        print(_experiment_line(e))
    return _active(g)


def _watch(client: Client, grid: int | None, interval: float, *,
           experiments: bool = True) -> list[dict[str, Any]]:
    """Follows the grid(s) until nothing is left to run (:class:`LiveLines`: redrawn on
    a terminal, else a timestamped line per change); the time left from the trial rate
    seen while following. With ``experiments`` (and one grid) its experiments' lines too.
    Returns the grids as they ended."""
    first: dict[int, tuple[float, int]] = {}
    view = LiveLines(sys.stdout)
    try:
        return _follow(client, grid, interval, view, first, experiments)
    finally:
        view.close()


def _follow(client: Client, grid: int | None, interval: float, view: LiveLines,
            first: dict[int, tuple[float, int]], experiments: bool) -> list[dict[str, Any]]:
    while True:
        grids = [client.grid(grid)] if grid is not None else client.grids()
        now = time.monotonic()
        lines: list[tuple[object, str, str]] = []
        for g in grids:
            t0, n0 = first.setdefault(g["id"], (now, g["trials_done"]))
            rate = None
            if now > t0 and g["trials_done"] > n0:
                rate = (g["trials_done"] - n0) / (now - t0)
            lines.append((("grid", g["id"]), _grid_line(g), _grid_line(g, rate)))
        if grid is not None and experiments:
            for e in client.experiments(grid=grid):  # every page
                line = _experiment_line(e)
                lines.append((("experiment", e["id"]), line, line))
        if not grids:
            lines.append(("none", "no grids yet", "no grids yet: nursery submit GRID.yaml"))
        view.show(lines)
        if not any(_active(g) for g in grids):
            return grids
        time.sleep(interval)


def _status(args: argparse.Namespace) -> int:
    client = _client(args)
    if args.watch:
        _watch(client, args.grid, args.interval)
    else:
        _print_status(client, args.grid)
    return 0


def _grids(args: argparse.Namespace) -> int:
    if args.format == "json":
        print(json.dumps(_client(args).grids(), indent=2))
    else:
        _print_status(_client(args), None)
    return 0


#: Columns of ``experiments -f csv`` when the listing is empty (else the listing's own).
EXPERIMENT_CSV_COLUMNS = ("id", "grid_id", "body", "controller", "learner", "variant", "run",
                          "seed", "state", "trials_done", "trials_total", "best_fitness")


def _experiments_csv(client: Client, grid: int | None, state: str | None) -> None:
    """Every listed experiment (all pages) as CSV, one column per field of the listing;
    options and provenance as JSON text."""
    rows: list[dict[str, Any]] = []
    while True:
        page = client.get(f"{API}/experiments", grid_id=grid, state=state, offset=len(rows),
                          limit=EXPORT_PAGE)
        rows += page["data"]
        if not page["data"] or len(rows) >= page["count"]:
            break
    # parameter_names is only filled in on a single experiment: not a listing field
    columns = [k for k in rows[0] if k != "parameter_names"] if rows else EXPERIMENT_CSV_COLUMNS
    writer = csv.writer(sys.stdout, lineterminator="\n")
    writer.writerow(columns)
    for e in rows:
        writer.writerow(
            [json.dumps(v) if isinstance(v, dict | list) else v for v in map(e.get, columns)]
        )


def _experiments(args: argparse.Namespace) -> int:
    if args.format == "csv":
        _experiments_csv(_client(args), args.grid, args.state)
        return 0
    rows = _client(args).experiments(grid=args.grid, state=args.state)  # every page
    if args.format == "json":
        print(json.dumps(rows, indent=2))
    else:
        for e in rows:
            print(_experiment_line(e).strip())
        print(f"{len(rows)} experiments")
    return 0


def _trials(args: argparse.Namespace) -> int:
    client = _client(args)
    path = f"{API}/experiments/{args.experiment}/trials"
    if args.format == "csv":
        sys.stdout.write(client.get_text(path, format="csv"))
        return 0
    rows = client.get(path)["data"]
    if args.format == "json":
        print(json.dumps(rows, indent=2))
        return 0
    print(f"{'trial':>5} {'fitness':>10} {'d_dir':>8} {'d_dev':>8} {'track':>7} {'best':>10} "
          f"{'unstable':>8}")
    best = None
    for r in rows:
        f = r.get("fitness")  # None: not stored (non-finite); best-so-far skips it
        if f is not None:
            best = f if best is None else max(best, f)
        cells = [format_number(r.get(k)) for k in ("fitness", "d_dir", "d_dev", "tracking_error")]
        # unstable: MuJoCo's bad-physics warnings in the trial (a dash: not counted then)
        print(f"{r['number']:>5} {cells[0]:>10} {cells[1]:>8} {cells[2]:>8} {cells[3]:>7} "
              f"{format_number(best):>10} {format_number(r.get('unstable')):>8}")
    return 0


def _export_format(args: argparse.Namespace) -> str:
    if args.format:
        return args.format
    fmt = EXPORT_SUFFIXES.get(Path(args.out).suffix.lower())
    if fmt is None:
        raise UsageError(f"cannot tell the format of {args.out!r} from its suffix: name it "
                         "FILE.csv, FILE.parquet or FILE.json, or give -f csv|parquet|json")
    return fmt


def _download(client: Client, path: str, params: dict[str, Any], dest: Path) -> None:
    """Writes a streamed GET's body to ``dest``, chunk by chunk as it arrives."""
    try:
        with client.http.stream("GET", path, params=params) as response:
            if response.status_code >= 400:
                response.read()
                raise CliError(f"HTTP {response.status_code}: {response.text.strip()[:200]}")
            with dest.open("wb") as f:
                for chunk in response.iter_bytes():
                    f.write(chunk)
    except httpx.HTTPError as exc:
        raise CliError(f"export from {client.url} broke off: {exc}") from None


def _write_json_pages(client: Client, path: str, params: dict[str, Any], dest: Path) -> int:
    """Every JSON page of an export into one document ``{"columns", "data", "count"}``,
    written page by page; returns the rows written."""
    rows = 0
    with dest.open("w") as f:
        while True:
            page = client.get(path, **params, format="json", offset=rows, limit=EXPORT_PAGE)
            if rows == 0:
                f.write('{"columns": ' + json.dumps(page["columns"]) + ', "data": [')
            for row in page["data"]:
                f.write((",\n" if rows else "\n") + json.dumps(row, allow_nan=False))
                rows += 1
            if len(page["data"]) < EXPORT_PAGE:
                break
        f.write(f'\n], "count": {rows}}}\n')
    return rows


def _count_rows(dest: Path, fmt: str) -> int:
    if fmt == "parquet":
        import pyarrow.parquet as pq

        return int(pq.ParquetFile(dest).metadata.num_rows)
    with dest.open(newline="") as f:
        return max(sum(1 for _ in csv.reader(f)) - 1, 0)  # less the header


def _export(args: argparse.Namespace) -> int:
    fmt = _export_format(args)
    ids = list(args.grids)
    twice = next((g for i, g in enumerate(ids) if g in ids[:i]), None)
    if twice is not None:
        raise UsageError(f"grid {twice} is given twice")
    if len(ids) > MAX_EXPORT_GRIDS:
        raise UsageError(f"{len(ids)} grids; at most {MAX_EXPORT_GRIDS} at once")
    if len(ids) == 1:
        path, params = f"{API}/grids/{ids[0]}/trials", {}
    else:
        path, params = f"{API}/compare/trials", {"grids": ",".join(map(str, ids))}
    out = Path(args.out)
    if not out.parent.is_dir():
        raise UsageError(f"no such folder: {out.parent}")
    client = _client(args)
    part = out.with_name(out.name + ".part")  # the file appears only when complete
    try:
        if fmt == "json":
            rows = _write_json_pages(client, path, params, part)
        else:
            # One row of JSON first: a missing grid is the service's one-line error.
            client.get(path, **params, format="json", limit=1)
            _download(client, path, {**params, "format": fmt}, part)
            rows = _count_rows(part, fmt)
        part.replace(out)
    finally:
        part.unlink(missing_ok=True)
    print(f"wrote {rows} rows to {args.out}")
    return 0


def _action(args: argparse.Namespace) -> int:
    e = _client(args).post(f"{API}/experiments/{args.experiment}/{args.action}")
    print(_experiment_line(e).strip())
    return 0


def _extend(args: argparse.Namespace) -> int:
    if args.trials < 1:
        raise UsageError("trials to add must be at least 1")
    e = _client(args).post(f"{API}/experiments/{args.experiment}/extend", {"trials": args.trials})
    print(_experiment_line(e).strip())
    return 0


def _analysis(args: argparse.Namespace) -> int:
    params = {"kind": args.kind} if args.what == "curves" else {}
    print(json.dumps(_client(args).get(f"{API}/grids/{args.grid}/{args.what}", **params),
                     indent=2))
    return 0


def _sigma_arg(flag: str, value: float) -> float:
    if not math.isfinite(value) or not 0 <= value <= 1:
        raise UsageError(f"{flag} must be a number 0..1, got {value}")
    return value


def _retest_lines(grid: int, got: dict[str, Any]) -> list[str]:
    """A retest as text: first the sigma and repeats it is of, then one experiment a
    line (means over its repeats)."""
    if got.get("sigma") is None:
        return [f"grid {grid}: no noise retest stored yet "
                f"(nursery retest {grid} --sigma 0.05 starts one)"]
    exps = got["analysis"]["experiments"]

    def many(n: int, word: str) -> str:
        return f"{n} {word}" if n == 1 else f"{n} {word}s"

    others = ", ".join(str(s) for s in got["sigmas"])
    lines = [f"grid {grid}: noise retest at sigma {got['sigma']}, "
             f"{many(got['repeats'], 'repeat')}, {many(len(exps), 'experiment')} "
             f"(stored sigmas: {others}); means over each experiment's repeats"]
    lines.append(f"  {'exp':>5} {'body':8} {'controller':13} {'learner':7} {'run':>3} "
                 f"{'repeats':>7} {'fitness':>9} {'noisy':>9} {'Δfitness':>9} "
                 f"{'Δd_dir':>8} {'Δd_dev':>8}")

    def cell(v: float | None, width: int) -> str:
        return f"{format_number(v):>{width}}"

    for e in exps:
        run = "-" if e["run"] is None else e["run"]
        lines.append(
            f"  {e['experiment_id']:>5} {e['body']:8} {e['controller']:13} {e['learner']:7} "
            f"{run:>3} {e['replays']:>7} {cell(e['original']['fitness'], 9)} "
            f"{cell(e['noisy']['fitness'], 9)} {cell(e['delta']['fitness'], 9)} "
            f"{cell(e['delta']['d_dir'], 8)} {cell(e['delta']['d_dev'], 8)}"
        )
    return lines


def follow_job(client: Client, job: dict[str, Any], interval: float = 1.0) -> dict[str, Any]:
    """Waits for a job (a retest) with a progress line on stderr; returns it completed.

    Raises:
        CliError: the job failed (its error in the line).
    """
    bar = ProgressBar(job["progress"]["total"], unit="replay")
    label = f"retest of grid {job['grid_id']}: "
    started: list[float] = []

    def show(j: dict[str, Any]) -> None:
        if j["state"] == "queued":
            bar.update(0, 0.0, None, label=label + "queued, ")
            return
        if not started:
            started.append(time.monotonic())
        bar.total = j["progress"]["total"]
        bar.update(j["progress"]["done"], time.monotonic() - started[0], None, label=label)

    try:
        return client.wait_job(job, progress=show, interval=interval)
    except JobFailed as exc:
        raise CliError(str(exc)) from None
    finally:
        bar.close()


def _retest(args: argparse.Namespace) -> int:
    starting = args.sigma is not None
    if not starting and (args.repeats is not None or args.controllers):
        raise UsageError("--repeats and --controllers start a retest: give --sigma too")
    if starting and args.at is not None:
        raise UsageError("--sigma starts a retest and --at shows a stored one: use one of them")
    if starting:
        body: dict[str, Any] = {"sigma": _sigma_arg("--sigma", args.sigma)}
        if args.repeats is not None:
            if not 1 <= args.repeats <= MAX_REPEATS:
                raise UsageError(f"--repeats must be 1..{MAX_REPEATS}, got {args.repeats}")
            body["repeats"] = args.repeats
        if args.controllers:
            body["controllers"] = args.controllers
        client = _client(args)
        job = client.post(f"{API}/grids/{args.grid}/retest", body)  # a job: 202 at once
        if args.no_wait:
            print(json.dumps(job, indent=2) if args.format == "json" else job["id"])
            return 0
        done = follow_job(client, job)
        got = client.get(done["result_url"])
    else:
        if args.no_wait:
            raise UsageError("--no-wait goes with --sigma (a retest to start)")
        at = None if args.at is None else _sigma_arg("--at", args.at)
        got = _client(args).get(f"{API}/grids/{args.grid}/retest", sigma=at)
    if args.format == "json":
        print(json.dumps(got, indent=2))
    else:
        print("\n".join(_retest_lines(args.grid, got)))
    return 0


#: The figures ``nursery report --out DIR`` writes beside the report.
REPORT_FIGURES = ("curves", "end_values", "retest")
#: ``nursery report --out FILE``: the suffixes that name one file (else: a folder).
REPORT_SUFFIXES = {".md": "markdown", ".html": "html"}


def _report(args: argparse.Namespace) -> int:
    """Prints the report, or writes it: into a folder with its figures beside it
    (relative links), or as one file (HTML: the figures inside as data URIs)."""
    sigma = None if args.sigma is None else _sigma_arg("--sigma", args.sigma)
    fmt = "html" if args.html else "markdown"
    path = f"{API}/grids/{args.grid}/report"
    if not args.out:
        sys.stdout.write(_client(args).get_text(path, format=fmt, sigma=sigma))
        return 0
    out = Path(args.out)
    one_file = REPORT_SUFFIXES.get(out.suffix.lower())
    if one_file is not None:
        if args.html and one_file != "html":
            raise UsageError(f"--html writes HTML: name the file {out.stem}.html, "
                             "or leave --html out")
        if not out.parent.is_dir():
            raise UsageError(f"no such folder: {out.parent}")
        figures = "embedded" if one_file == "html" else "relative"
        text = _client(args).get_text(path, format=one_file, figures=figures, sigma=sigma)
        out.write_text(text, encoding="utf-8")
        print(f"wrote {out}")
        if one_file == "markdown":
            print(f"note: {out.name} links curves.png, end_values.png and retest.png beside "
                  "it; --out DIR writes them too", file=sys.stderr)
        return 0
    if out.exists() and not out.is_dir():
        raise UsageError(f"{out} is a file: give a folder, or a FILE.md or FILE.html")
    client = _client(args)
    text = client.get_text(path, format=fmt, figures="relative", sigma=sigma)
    images = {
        name: client.get_bytes(f"{API}/grids/{args.grid}/figures/{name}.png",
                               sigma=sigma if name == "retest" else None)
        for name in REPORT_FIGURES
    }
    out.mkdir(parents=True, exist_ok=True)
    for name, data in images.items():
        (out / f"{name}.png").write_bytes(data)
    report = out / ("report.html" if args.html else "report.md")
    report.write_text(text, encoding="utf-8")
    print(f"wrote {report} with {', '.join(f'{n}.png' for n in REPORT_FIGURES)} beside it")
    return 0
