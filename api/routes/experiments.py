"""``/api/v1/experiments``: read experiments and their trials; cancel, resume, extend."""

from __future__ import annotations

from typing import Annotated, Literal

from fastapi import APIRouter, Query
from fastapi.responses import Response

from api.deps import NurseryDep
from api.schemas import (
    ExperimentId,
    ExperimentPublic,
    ExperimentsPublic,
    ExtendRequest,
    GridIdFilter,
    Offset,
    State,
    TrialsPublic,
)
from service import experiments

router = APIRouter(prefix="/experiments", tags=["experiments"])


@router.get("", response_model=ExperimentsPublic, summary="List the experiments",
            responses={404: {"description": "No such grid (grid_id)."}})
def list_experiments(
    nursery: NurseryDep,
    grid_id: GridIdFilter = None,
    state: State | None = None,
    variant: Annotated[str | None, Query(max_length=40)] = None,
    offset: Offset = 0,
    limit: Annotated[int, Query(ge=1, le=10_000)] = 1000,
) -> ExperimentsPublic:
    data, count = experiments.list_experiments(
        nursery.db, grid_id=grid_id, state=state, variant=variant, offset=offset, limit=limit
    )
    return ExperimentsPublic(data=data, count=count)


@router.get("/{experiment_id}", response_model=ExperimentPublic, summary="Read an experiment",
            responses={404: {"description": "No such experiment."}})
def get_experiment(experiment_id: ExperimentId, nursery: NurseryDep) -> ExperimentPublic:
    return ExperimentPublic(**experiments.get_experiment(nursery.db, experiment_id))


@router.get(
    "/{experiment_id}/trials",
    response_model=TrialsPublic,
    summary="An experiment's trials, as JSON or CSV",
    responses={200: {"content": {"text/csv": {"schema": {"type": "string"}}}},
               404: {"description": "No such experiment."}},
)
def get_trials(
    experiment_id: ExperimentId,
    nursery: NurseryDep,
    format: Literal["json", "csv"] = "json",  # noqa: A002 - the query parameter's name
    offset: Offset = 0,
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


@router.post("/{experiment_id}/cancel", response_model=ExperimentPublic,
             summary="Cancel an experiment",
             responses={404: {"description": "No such experiment."},
                        409: {"description": "Neither queued nor running."}})
def cancel(experiment_id: ExperimentId, nursery: NurseryDep) -> ExperimentPublic:
    out = experiments.cancel(nursery.db, experiment_id)
    nursery.wake()
    return ExperimentPublic(**out)


@router.post("/{experiment_id}/resume", response_model=ExperimentPublic,
             summary="Resume a failed or cancelled experiment",
             responses={404: {"description": "No such experiment."},
                        409: {"description": "Neither failed nor cancelled."}})
def resume(experiment_id: ExperimentId, nursery: NurseryDep) -> ExperimentPublic:
    out = experiments.resume(nursery.db, experiment_id)
    nursery.wake()
    return ExperimentPublic(**out)


@router.post("/{experiment_id}/extend", response_model=ExperimentPublic,
             summary="Add trials to an experiment",
             responses={404: {"description": "No such experiment."},
                        409: {"description": "The experiment changed state meanwhile."}})
def extend(
    experiment_id: ExperimentId, body: ExtendRequest, nursery: NurseryDep
) -> ExperimentPublic:
    out = experiments.extend(nursery.db, experiment_id, body.trials)
    nursery.wake()
    return ExperimentPublic(**out)


@router.get(
    "/{experiment_id}/gait.gif",
    response_class=Response,
    summary="An animation of the best trial (GIF)",
    responses={200: {"content": {"image/gif": {"schema": {"type": "string",
                                                          "format": "binary"}}}},
               404: {"description": "No such experiment."},
               409: {"description": "The experiment has no trial yet."},
               503: {"description": "Cannot render on this server."}},
)
def get_gait(experiment_id: ExperimentId, nursery: NurseryDep) -> Response:
    """An animation of the best trial so far, replayed without noise (cached)."""
    gif = experiments.gait(nursery.db, experiment_id, nursery.settings.media_path())
    return Response(gif, media_type="image/gif")
