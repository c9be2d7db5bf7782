"""``/api/v1/experiments``: read experiments and their trials; cancel, resume, extend."""

from __future__ import annotations

from typing import Annotated, Literal

from fastapi import APIRouter, Query
from fastapi.responses import Response

from api.deps import NurseryDep
from api.schemas import (
    ExperimentPublic,
    ExperimentsPublic,
    ExtendRequest,
    State,
    TrialsPublic,
)
from service import experiments

router = APIRouter(prefix="/experiments", tags=["experiments"])


@router.get("", response_model=ExperimentsPublic)
def list_experiments(
    nursery: NurseryDep,
    grid_id: int | None = None,
    state: State | None = None,
    variant: Annotated[str | None, Query(max_length=40)] = None,
    offset: Annotated[int, Query(ge=0)] = 0,
    limit: Annotated[int, Query(ge=1, le=10_000)] = 1000,
) -> ExperimentsPublic:
    data, count = experiments.list_experiments(
        nursery.db, grid_id=grid_id, state=state, variant=variant, offset=offset, limit=limit
    )
    return ExperimentsPublic(data=data, count=count)


@router.get("/{experiment_id}", response_model=ExperimentPublic)
def get_experiment(experiment_id: int, nursery: NurseryDep) -> ExperimentPublic:
    return ExperimentPublic(**experiments.get_experiment(nursery.db, experiment_id))


@router.get(
    "/{experiment_id}/trials",
    response_model=TrialsPublic,
    responses={200: {"content": {"text/csv": {}}}},
)
def get_trials(
    experiment_id: int,
    nursery: NurseryDep,
    format: Literal["json", "csv"] = "json",  # noqa: A002 - the query parameter's name
    offset: Annotated[int, Query(ge=0)] = 0,
    limit: Annotated[int | None, Query(ge=1, le=100_000)] = None,
):
    """One flat row per trial: ``number``, the metrics, ``params_0..``; JSON or CSV."""
    rows, count = experiments.trials(nursery.db, experiment_id, offset=offset, limit=limit)
    if format == "csv":
        return Response(
            experiments.trials_csv(rows),
            media_type="text/csv",
            headers={
                "Content-Disposition": f'attachment; filename="experiment-{experiment_id}.csv"'
            },
        )
    return TrialsPublic(data=rows, count=count)


@router.post("/{experiment_id}/cancel", response_model=ExperimentPublic)
def cancel(experiment_id: int, nursery: NurseryDep) -> ExperimentPublic:
    out = experiments.cancel(nursery.db, experiment_id)
    nursery.wake()
    return ExperimentPublic(**out)


@router.post("/{experiment_id}/resume", response_model=ExperimentPublic)
def resume(experiment_id: int, nursery: NurseryDep) -> ExperimentPublic:
    out = experiments.resume(nursery.db, experiment_id)
    nursery.wake()
    return ExperimentPublic(**out)


@router.post("/{experiment_id}/extend", response_model=ExperimentPublic)
def extend(experiment_id: int, body: ExtendRequest, nursery: NurseryDep) -> ExperimentPublic:
    out = experiments.extend(nursery.db, experiment_id, body.trials)
    nursery.wake()
    return ExperimentPublic(**out)


@router.get(
    "/{experiment_id}/gait.gif",
    response_class=Response,
    responses={200: {"content": {"image/gif": {}}}, 503: {"description": "cannot render"}},
)
def get_gait(experiment_id: int, nursery: NurseryDep) -> Response:
    """An animation of the best trial so far, replayed without noise (cached)."""
    gif = experiments.gait(nursery.db, experiment_id, nursery.settings.media_path())
    return Response(gif, media_type="image/gif")
