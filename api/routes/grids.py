"""``/api/v1/grids``: create, list and read grids."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query

from api.deps import NurseryDep
from api.schemas import GridCreate, GridCreated, GridPublic, GridsPublic
from service import grids

router = APIRouter(prefix="/grids", tags=["grids"])


@router.post("", status_code=201, response_model=GridCreated)
def create_grid(body: GridCreate, nursery: NurseryDep) -> GridCreated:
    """Queues one experiment per (body, controller, learner, run); seeds derive from
    ``seed`` (see ``service.grids.derive_seed``)."""
    grid_id, ids = grids.create_grid(nursery.db, nursery.settings, **body.model_dump())
    nursery.wake()
    return GridCreated(id=grid_id, experiment_ids=ids)


@router.get("", response_model=GridsPublic)
def list_grids(
    nursery: NurseryDep,
    offset: Annotated[int, Query(ge=0)] = 0,
    limit: Annotated[int, Query(ge=1, le=1000)] = 100,
) -> GridsPublic:
    data, count = grids.list_grids(nursery.db, offset=offset, limit=limit)
    return GridsPublic(data=data, count=count)


@router.get("/{grid_id}", response_model=GridPublic)
def get_grid(grid_id: int, nursery: NurseryDep) -> GridPublic:
    return GridPublic(**grids.grid_public(nursery.db, grid_id))
