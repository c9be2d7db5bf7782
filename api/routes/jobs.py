"""``/api/v1/jobs/{id}``: work that runs after its request has been answered (the noise
retest, ``POST /grids/{id}/retest``), read while it runs and once it has ended.

Jobs are kept in the service's memory: a restart of the service forgets them (what a
completed job stored stays in the database); see ``service.jobs``.
"""

from __future__ import annotations

import datetime as dt
from typing import Annotated, Literal
from urllib.parse import urlencode

from fastapi import APIRouter, Depends, Request
from pydantic import BaseModel

from api.deps import NurseryDep
from service import jobs as svc

router = APIRouter(prefix="/jobs", tags=["jobs"])


def get_jobs(nursery: NurseryDep) -> svc.JobRunner:
    return svc.jobs_of(nursery)


JobsDep = Annotated[svc.JobRunner, Depends(get_jobs)]


class JobProgress(BaseModel):
    #: Units of work done (a retest: replays back from the workers) of ``total``.
    done: int
    total: int


class JobPublic(BaseModel):
    """A job. ``state``: ``queued`` (waiting for a free runner), ``running``,
    ``completed`` or ``failed`` (``error`` says why; nothing was stored).
    ``result_url``: where the result is once ``completed`` (a retest: ``GET
    /api/v1/grids/{id}/retest?sigma=...``), else null."""

    id: str
    kind: Literal["retest"]
    grid_id: int
    state: Literal["queued", "running", "completed", "failed"]
    progress: JobProgress
    request: dict
    created_at: dt.datetime
    started_at: dt.datetime | None
    finished_at: dt.datetime | None
    error: str | None
    result_url: str | None


def job_public(request: Request, job: svc.Job) -> JobPublic:
    """A job as the API answers it."""
    url = None
    if job.state == "completed" and job.kind == "retest" and job.result is not None:
        path = request.app.url_path_for("get_retest", grid_id=job.grid_id)
        url = f"{path}?{urlencode({'sigma': repr(float(job.result['sigma']))})}"
    return JobPublic(
        id=job.id, kind=job.kind, grid_id=job.grid_id, state=job.state,
        progress=JobProgress(done=job.done, total=job.total), request=job.request,
        created_at=job.created_at, started_at=job.started_at, finished_at=job.finished_at,
        error=job.error, result_url=url,
    )


@router.get("/{job_id}", response_model=JobPublic)
def get_job(job_id: str, request: Request, runner: JobsDep) -> JobPublic:
    """One job as it is now (404: no such job, or one from before a restart)."""
    return job_public(request, runner.get(job_id))
