"""A Python client for the nursery service's REST API (``/api/v1``).

::

    from api.client import Client

    with Client("http://127.0.0.1:8000") as nursery:
        created = nursery.submit("examples/small_grid.yaml")
        nursery.wait(created["id"])
        trials = nursery.trials(created["id"])      # a pandas DataFrame, one row a trial

Every method is one request (or one request a page) and returns the service's answer as
plain Python: dicts and lists as the JSON reads, text, bytes, or a DataFrame for trials.
A service error raises a :class:`NurseryError` subclass whose text is the service's own
message in one line (``HTTP 404: no grid 7``); see docs/client.md.

``url`` and ``token`` default to ``NURSERY_URL`` and ``NURSERY_TOKEN``, as for the
``nursery`` command line.
"""

from __future__ import annotations

import io
import os
import sys
import time
import warnings
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import httpx

if TYPE_CHECKING:
    import pandas as pd

__all__ = [
    "API",
    "AuthError",
    "Client",
    "ClientSettings",
    "ConflictError",
    "InvalidRequest",
    "JobFailed",
    "NotFoundError",
    "NurseryError",
    "NurseryWarning",
    "ServiceUnreachable",
    "describe_error",
    "error_for",
    "read_grid_file",
]

#: The REST API's prefix on the service.
API = "/api/v1"
#: Page sizes for the listing endpoints (within the service's own maxima).
_GRID_PAGE = 1000
_EXPERIMENT_PAGE = 1000


#: Where a client looks for the service when neither it nor ``NURSERY_URL`` says.
DEFAULT_URL = "http://127.0.0.1:8000"


def _environment(name: str) -> str | None:
    """``NURSERY_<NAME>`` from the environment, the variable's name in any case."""
    key = f"NURSERY_{name}".upper()
    if key in os.environ:
        return os.environ[key]
    return next((v for k, v in os.environ.items() if k.upper() == key), None)


@dataclass
class ClientSettings:
    """Where a client finds the service: ``NURSERY_URL`` (else :data:`DEFAULT_URL`) and
    ``NURSERY_TOKEN``, read from the environment when made.

    A plain dataclass, not a settings model: a client (and the ``nursery`` command line)
    starts without importing pydantic.
    """

    url: str = field(default_factory=lambda: _environment("url") or DEFAULT_URL)
    token: str | None = field(default_factory=lambda: _environment("token"))


# --------------------------------------------------------------------------- errors


class NurseryWarning(UserWarning):
    """A warning the service gave with its answer (e.g. a grid's budget warnings)."""


class NurseryError(Exception):
    """The service answered an error, or could not be reached.

    Attributes:
        status: the HTTP status (``None`` when no answer came).
        detail: the service's ``detail``: a text, or a list of ``{loc, msg, ...}``.

    ``str(error)`` is one line: ``HTTP 404: no grid 7``.
    """

    def __init__(self, message: str, status: int | None = None, detail: Any = None) -> None:
        super().__init__(message)
        self.status = status
        self.detail = detail


class NotFoundError(NurseryError):
    """HTTP 404: no such grid, experiment, body or stored retest."""


class InvalidRequest(NurseryError):
    """HTTP 422: a field of the request is wrong.

    Attributes:
        errors: one ``{"loc": [...], "msg": "..."}`` per problem; ``loc`` is where in the
            request, e.g. ``["body", "bodies", 0]`` or ``["query", "sigma"]``.
    """

    def __init__(self, message: str, status: int | None = None, detail: Any = None) -> None:
        super().__init__(message, status, detail)
        items = detail if isinstance(detail, list) else [{"loc": [], "msg": str(detail)}]
        self.errors: list[dict[str, Any]] = [
            {"loc": list(item.get("loc", ())), "msg": str(item.get("msg", ""))}
            if isinstance(item, dict) else {"loc": [], "msg": str(item)}
            for item in items
        ]


class ConflictError(NurseryError):
    """HTTP 409: an action the object's state does not allow (resume a completed run)."""


class AuthError(NurseryError):
    """HTTP 401: a missing or wrong bearer token (``NURSERY_TOKEN``)."""


class ServiceUnreachable(NurseryError):
    """No answer: the service is not running there, or the connection failed."""


class JobFailed(NurseryError):
    """A job of the service (a noise retest) ended ``failed``.

    Attributes:
        job: the job as ``GET /api/v1/jobs/{id}`` last answered it (``error`` says why).
    """

    def __init__(self, message: str, job: dict[str, Any]) -> None:
        super().__init__(message, None, job.get("error"))
        self.job = job


_BY_STATUS: dict[int, type[NurseryError]] = {
    401: AuthError,
    404: NotFoundError,
    409: ConflictError,
    422: InvalidRequest,
}


def _detail(response: httpx.Response) -> Any:
    try:
        body = response.json()
    except ValueError:
        return response.text.strip()[:200]
    return body.get("detail", body) if isinstance(body, dict) else body


def _one_line(status: int, detail: Any) -> str:
    if isinstance(detail, list):
        parts = []
        for item in detail:
            if not isinstance(item, dict):
                parts.append(str(item))
                continue
            loc = ".".join(str(x) for x in item.get("loc", ()) if x != "body")
            parts.append(f"{loc}: {item.get('msg')}" if loc else str(item.get("msg")))
        detail = "; ".join(parts)
    return " ".join(f"HTTP {status}: {detail}".split())


def describe_error(response: httpx.Response) -> str:
    """The service's error in one line: the detail text, or ``field: problem`` pairs."""
    return _one_line(response.status_code, _detail(response))


def error_for(response: httpx.Response) -> NurseryError:
    """The typed error of an error answer (404, 409, 422, 401; other statuses the base)."""
    detail = _detail(response)
    kind = _BY_STATUS.get(response.status_code, NurseryError)
    return kind(_one_line(response.status_code, detail), response.status_code, detail)


def _ids(values: Iterable[int]) -> str:
    return ",".join(str(int(v)) for v in values)


# --------------------------------------------------------------------------- client


class _RefuseHttps(httpx.BaseTransport):
    """The https transport of a client made for a plain-http service, which has no TLS
    context to verify a certificate with: it refuses the request."""

    def __init__(self, service: str) -> None:
        self.service = service

    def handle_request(self, request: httpx.Request) -> httpx.Response:
        raise httpx.UnsupportedProtocol(
            f"{request.url}: an https URL, for a client of the plain-http service "
            f"{self.service}; make a Client for the https URL instead", request=request)


class Client:
    """The service's REST API as Python methods.

    Args:
        url: the service, e.g. ``http://127.0.0.1:8000`` (default ``NURSERY_URL``, else
            that address).
        token: the bearer token, if the service has one (default ``NURSERY_TOKEN``).
        timeout: seconds to wait for an answer (a retest is a job: waited for by
            polling, however long its replays take).

    Use it as a context manager, or call :meth:`close` when done.
    """

    def __init__(self, url: str | None = None, token: str | None = None,
                 timeout: float = 30.0) -> None:
        if url is None or token is None:
            settings = ClientSettings()
            url = settings.url if url is None else url
            token = settings.token if token is None else token
        self.url = url.rstrip("/")
        self.timeout = timeout
        headers = {"Authorization": f"Bearer {token}"} if token else {}
        # A plain-http service needs no TLS: httpx would load its CA bundle for every
        # client (a good part of a command's start-up). Such a client refuses https URLs
        # instead of sending them unverified.
        tls: dict[str, Any] = {}
        if self.url.lower().startswith("http://"):
            tls = {"verify": False, "mounts": {"https://": _RefuseHttps(self.url)}}
        self.http = httpx.Client(base_url=self.url, headers=headers, timeout=timeout, **tls)

    def __enter__(self) -> Client:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Closes the connection pool."""
        self.http.close()

    def __repr__(self) -> str:
        return f"Client({self.url!r})"

    # ------------------------------------------------------------ plain requests

    def request(self, method: str, path: str, **kwargs: Any) -> httpx.Response:
        """One request to ``path`` (e.g. ``/api/v1/grids``); returns the 2xx response.

        Raises:
            NurseryError: an error answer (its subclass by status), or
                ServiceUnreachable when no answer came.
        """
        try:
            response = self.http.request(method, path, **kwargs)
        except httpx.HTTPError as exc:
            raise ServiceUnreachable(
                f"cannot reach the service at {self.url}: {exc}", None, str(exc)) from None
        if response.status_code >= 400:
            raise error_for(response)
        return response

    def get(self, path: str, **params: Any) -> Any:
        """GET ``path`` with the query ``params`` (``None`` left out); returns the JSON."""
        return self.request("GET", path, params=_clean(params)).json()

    def get_text(self, path: str, **params: Any) -> str:
        """GET ``path``; returns the body as text (CSV, Markdown, HTML)."""
        return self.request("GET", path, params=_clean(params)).text

    def get_bytes(self, path: str, **params: Any) -> bytes:
        """GET ``path``; returns the body as bytes (PNG, SVG, GIF)."""
        return self.request("GET", path, params=_clean(params)).content

    def post(self, path: str, body: Any = None, **kwargs: Any) -> Any:
        """POST ``body`` as JSON to ``path``; returns the JSON answer."""
        return self.request("POST", path, json=body, **kwargs).json()

    # ------------------------------------------------------------------- grids

    def submit(self, spec: dict[str, Any] | str | Path) -> dict[str, Any]:
        """Queues a grid: a dict of its fields, or the path of a YAML or JSON grid file.

        A file is read with the service's own loader, which refuses a key given twice
        (two variants of one name); a ``bodies`` entry that is a body file beside it
        (``bodies/crab.yaml``) is uploaded first, or matched to the stored body of that
        name (:mod:`api.bodyfiles`). Each of the service's ``warnings`` is also emitted
        with ``warnings.warn(..., NurseryWarning)``.

        Returns:
            ``{"id": grid id, "experiment_ids": [...], "warnings": [...]}``.

        Raises:
            InvalidRequest: a field of the grid is wrong (``.errors`` names it).
            ValueError: the file names a key twice, or is not a mapping.
            FileNotFoundError: no such file (or body file).
            ConflictError: a different body holds a body file's name.
        """
        if isinstance(spec, (str, Path)):
            from api.bodyfiles import upload_body_files

            grid = read_grid_file(spec)
            spec, _ = upload_body_files(self, grid, Path(spec).parent)
        elif not isinstance(spec, dict):
            raise TypeError(f"a grid is a dict or a file path, not {type(spec).__name__}")
        created = self.post(f"{API}/grids", spec)
        for text in created.get("warnings", []):
            warnings.warn(text, NurseryWarning, stacklevel=2)
        return created

    def wait(self, grid: int, progress: bool = True, interval: float = 2.0,
             timeout: float | None = None) -> dict[str, Any]:
        """Polls the grid until none of its experiments is queued or running.

        Args:
            grid: the grid's id.
            progress: draw one updating line on stderr (trials done, states).
            interval: seconds between polls.
            timeout: give up after this many seconds (default: never).

        Returns:
            The grid as :meth:`grid` answers it, once it has ended.

        Raises:
            TimeoutError: ``timeout`` passed with experiments still queued or running.
        """
        deadline = None if timeout is None else time.monotonic() + timeout
        shown = ""
        try:
            while True:
                g = self.grid(grid)
                if progress:
                    line = _progress_line(g)
                    if line != shown:
                        sys.stderr.write("\r" + line.ljust(len(shown)))
                        sys.stderr.flush()
                        shown = line
                active = g["states"]["queued"] + g["states"]["running"]
                if not active:
                    return g
                now = time.monotonic()
                if deadline is not None and now >= deadline:
                    raise TimeoutError(f"grid {grid}: {active} experiments still queued or "
                                       f"running after {timeout:g} s")
                pause = interval if deadline is None else min(interval, deadline - now)
                time.sleep(max(pause, 0.0))
        finally:
            if shown:
                sys.stderr.write("\n")
                sys.stderr.flush()

    def grids(self) -> list[dict[str, Any]]:
        """Every grid (all pages), oldest first, each with its state counts and trials."""
        return self._all_pages(f"{API}/grids", _GRID_PAGE, order="oldest")

    def grid(self, grid: int) -> dict[str, Any]:
        """One grid: its settings, ``states`` (experiments per state), ``trials_done``,
        ``trials_total``, ``warnings`` and ``experiment_ids``."""
        return self.get(f"{API}/grids/{int(grid)}")

    def experiments(self, grid: int | None = None, state: str | None = None,
                    variant: str | None = None) -> list[dict[str, Any]]:
        """Experiments (all pages), optionally of one grid, in one state (``queued``,
        ``running``, ``completed``, ``failed``, ``cancelled``) or of one variant."""
        return self._all_pages(f"{API}/experiments", _EXPERIMENT_PAGE,
                               grid_id=grid, state=state, variant=variant)

    def experiment(self, experiment: int) -> dict[str, Any]:
        """One experiment: body, controller, learner, variant, run, seed, state, trials
        done and total, best fitness and trial, options, timestamps."""
        return self.get(f"{API}/experiments/{int(experiment)}")

    def cancel(self, experiment: int) -> dict[str, Any]:
        """Cancels a queued or running experiment; returns it as :meth:`experiment` does.

        Raises:
            ConflictError: it has already ended.
        """
        return self.post(f"{API}/experiments/{int(experiment)}/cancel")

    def resume(self, experiment: int) -> dict[str, Any]:
        """Queues a failed or cancelled experiment again from its last trial; returns it.

        Raises:
            ConflictError: it is queued, running or completed.
        """
        return self.post(f"{API}/experiments/{int(experiment)}/resume")

    def extend(self, experiment: int, trials: int) -> dict[str, Any]:
        """Adds ``trials`` trials to an experiment (a finished one runs again); returns it."""
        return self.post(f"{API}/experiments/{int(experiment)}/extend", {"trials": int(trials)})

    def trials(self, grid: int | list[int]) -> pd.DataFrame:
        """The trials of a grid, or of several grids, as a DataFrame.

        One row per trial: ``grid_id``, ``experiment_id``, ``body``, ``controller``,
        ``learner``, ``variant``, ``run``, ``seed``, ``servo``, ``number``, the metrics
        (``fitness``, ``d_dir``, ``d_dev``, ...) and the named parameter columns; read
        from the service's CSV export with ``pandas.read_csv``.
        """
        import pandas as pd

        if isinstance(grid, (list, tuple)):
            text = self.get_text(f"{API}/compare/trials", grids=_ids(grid), format="csv")
        else:
            text = self.get_text(f"{API}/grids/{int(grid)}/trials", format="csv")
        if not text.strip():
            return pd.DataFrame()
        return pd.read_csv(io.StringIO(text))

    # ----------------------------------------------------------------- analysis

    def curves(self, grid: int, kind: str = "best", **params: Any) -> dict[str, Any]:
        """Learning curves per condition: best-so-far (``kind="best"``) or raw fitness
        per trial; ``band="ci95"|"se"|"iqr"|"none"`` (the 95 % t band by default; iqr
        draws the median) and ``runs=True`` (every run's own line) go to the query, as
        any other ``params``."""
        return self.get(f"{API}/grids/{int(grid)}/curves", kind=kind, **params)

    def stats(self, grid: int, complete_only: bool = False) -> dict[str, Any]:
        """End-value statistics (the thesis' tests); ``complete_only`` keeps only the
        experiments that ran all their trials."""
        return self.get(f"{API}/grids/{int(grid)}/stats", complete_only=complete_only)

    def retest(self, grid: int, sigma: float | None = None, repeats: int = 5,
               controllers: list[str] | None = None, *, at: float | None = None,
               wait: bool = True, progress: bool = False, interval: float = 1.0,
               timeout: float | None = None) -> dict[str, Any]:
        """The noise retest: each completed experiment's best trial replayed with noise.

        With ``sigma`` it starts one (``repeats`` replays per experiment, of
        ``controllers`` or all), a job on the service, and waits for it as
        :meth:`wait_job` does (``progress``, ``interval``, ``timeout``); ``wait=False``
        returns the job at once instead. Without ``sigma`` it reads the stored retest at
        sigma ``at`` (default: the newest).

        Returns:
            ``sigma``, ``repeats``, ``sigmas`` (every stored sigma) and ``analysis``
            (per experiment: original, noisy and delta metrics; the thesis' Table 5).
            ``sigma`` is ``None`` when the grid has no retest yet. With ``wait=False``:
            the job (``id``, ``state``, ``progress``, ...).

        Raises:
            InvalidRequest: a bad sigma, repeats or controller (no job is made).
            ConflictError: the grid has no completed experiment yet.
            JobFailed: a replay failed (or the service's time for them passed).
            TimeoutError: ``timeout`` passed first (the job goes on in the service).
        """
        path = f"{API}/grids/{int(grid)}/retest"
        if sigma is None:
            if controllers:
                raise ValueError("controllers choose what a new retest replays: give sigma")
            return self.get(path, sigma=at)
        if at is not None:
            raise ValueError("sigma runs a retest and at reads a stored one: give one of them")
        body: dict[str, Any] = {"sigma": sigma, "repeats": repeats}
        if controllers:
            body["controllers"] = list(controllers)
        job = self.post(path, body)
        if not wait:
            return job
        done = self.wait_job(job, progress=progress, interval=interval, timeout=timeout)
        return self.get(done["result_url"])

    def job(self, job: str | dict[str, Any]) -> dict[str, Any]:
        """A job (a noise retest) as it is now: ``id``, ``kind``, ``grid_id``, ``state``
        (``queued``, ``running``, ``completed``, ``failed``), ``progress`` (``done`` of
        ``total``), ``error``, ``result_url`` and timestamps.

        Raises:
            NotFoundError: no such job (jobs live in the service's memory: a restart
                loses them).
        """
        job_id = job["id"] if isinstance(job, dict) else str(job)
        return self.get(f"{API}/jobs/{job_id}")

    def wait_job(self, job: str | dict[str, Any],
                 progress: bool | Callable[[dict[str, Any]], None] = True,
                 interval: float = 1.0, timeout: float | None = None) -> dict[str, Any]:
        """Polls a job until it has ended; returns it once ``completed``.

        Args:
            job: the job, or its id.
            progress: draw one updating line on stderr (``retest of grid 3: 12/20``), or
                a function called with the job at every poll.
            interval: seconds between polls.
            timeout: give up after this many seconds (default: never).

        Raises:
            JobFailed: the job ended ``failed``.
            TimeoutError: ``timeout`` passed with the job still queued or running.
        """
        deadline = None if timeout is None else time.monotonic() + timeout
        shown = ""
        try:
            while True:
                got = self.job(job)
                if callable(progress):
                    progress(got)
                elif progress:
                    line = _job_line(got)
                    if line != shown:
                        sys.stderr.write("\r" + line.ljust(len(shown)))
                        sys.stderr.flush()
                        shown = line
                if got["state"] == "completed":
                    return got
                if got["state"] == "failed":
                    raise JobFailed(f"{got['kind']} job {got['id']} of grid {got['grid_id']} "
                                    f"failed: {got.get('error')}", got)
                now = time.monotonic()
                if deadline is not None and now >= deadline:
                    raise TimeoutError(f"{got['kind']} job {got['id']} still {got['state']} "
                                       f"after {timeout:g} s")
                pause = interval if deadline is None else min(interval, deadline - now)
                time.sleep(max(pause, 0.0))
        finally:
            if shown:
                sys.stderr.write("\n")
                sys.stderr.flush()

    def compare(self, grids: list[int], bodies: list[str] | None = None,
                truncate: bool = False, kind: str = "best") -> dict[str, Any]:
        """Several grids side by side: ``{"grids": [...], "bodies": [...], "trials": n,
        "truncated": bool, "curves": {...}, "stats": {...}}``, each condition's variant
        its grid's label (``g4``, ``g4.<variant>``); optionally of some ``bodies`` only;
        ``kind`` ``best`` (best-so-far curves) or ``raw``.

        Raises:
            InvalidRequest: the grids' trial counts or lengths differ; ``truncate=True``
                cuts them to the shortest instead.
        """
        return self.get(f"{API}/compare", grids=_ids(grids),
                        bodies=",".join(bodies) if bodies else None,
                        truncate="true" if truncate else None, kind=kind)

    def report(self, grid: int, html: bool = False, sigma: float | None = None) -> str:
        """The grid's report as Markdown (or HTML): its settings and provenance, then the
        thesis' Tables 4 and 5; HTML embeds the figures, Markdown links ``curves.png``
        etc. beside it; the retest at ``sigma`` (default the newest)."""
        return self.get_text(f"{API}/grids/{int(grid)}/report",
                             format="html" if html else "markdown", sigma=sigma)

    def figure(self, grid: int, name: str, sigma: float | None = None) -> bytes:
        """A figure's file: ``name`` is ``curves``, ``end_values`` or ``retest`` (PNG), or
        one of them with ``.png`` or ``.svg``; ``retest`` shows sigma ``sigma``."""
        return self.get_bytes(f"{API}/grids/{int(grid)}/figures/{name}", sigma=sigma)

    # ------------------------------------------------------------------ helpers

    def _all_pages(self, path: str, page: int, **params: Any) -> list[dict[str, Any]]:
        rows: list[dict[str, Any]] = []
        while True:
            got = self.get(path, offset=len(rows), limit=page, **params)
            rows.extend(got["data"])
            if not got["data"] or len(rows) >= got["count"]:
                return rows


def _clean(params: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in params.items() if v is not None}


def _progress_line(g: dict[str, Any], width: int = 24) -> str:
    done, total = g["trials_done"], g["trials_total"]
    filled = int(width * done / total) if total else width
    states = ", ".join(f"{n} {state}" for state, n in g["states"].items() if n)
    return (f"grid {g['id']} [{'#' * filled}{'-' * (width - filled)}] "
            f"{done}/{total} trials ({states})")


def _job_line(job: dict[str, Any]) -> str:
    done, total = job["progress"]["done"], job["progress"]["total"]
    return f"{job['kind']} of grid {job['grid_id']}: {job['state']} {done}/{total}"


def read_grid_file(path: str | Path) -> dict[str, Any]:
    """A grid's fields from a YAML or JSON file (JSON is YAML: one parser reads both).

    Raises:
        FileNotFoundError: no such file.
        ValueError: a key given twice (``RepeatedKey``), or not a mapping.
        yaml.YAMLError: not YAML or JSON.
    """
    from service.yamlfiles import load_unique_yaml  # PyYAML only, no physics

    file = Path(path)
    data = load_unique_yaml(file.read_text())
    if not isinstance(data, dict):
        raise ValueError(f"{file}: a grid file must be a mapping (name, bodies, controllers...)")
    return data
