"""``/api/v1/grids``: create, list and read grids."""

from __future__ import annotations

import json
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Depends, Query, Request

from api.deps import NurseryDep
from api.query import UNKNOWN_QUERY_RESPONSE, known_query_only
from api.schemas import GridCreate, GridCreated, GridId, GridPublic, GridsPublic, Offset
from service import grids
from service.errors import InvalidInput

router = APIRouter(prefix="/grids", tags=["grids"])


def _no_repeated_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    keys = [k for k, _ in pairs]
    twice = next((k for k in keys if keys.count(k) > 1), None)
    if twice is not None:
        raise InvalidInput(("body",), f"key {twice!r} appears twice in one object (a variant "
                                      "name or an option given twice); name each once")
    return dict(pairs)


async def reject_repeated_keys(request: Request) -> None:
    """A JSON object with a key given twice (two variants of one name, say) is refused:
    a plain parse keeps the last silently and the client would lose a condition."""
    raw = await request.body()
    try:
        json.loads(raw, object_pairs_hook=_no_repeated_keys)
    except ValueError:
        return  # not JSON: the body's own validation says so


@router.post("", status_code=201, response_model=GridCreated,
             dependencies=[Depends(reject_repeated_keys)], summary="Queue a grid")
def create_grid(body: GridCreate, nursery: NurseryDep) -> GridCreated:
    """Queues one experiment per (body, controller, learner, variant, run); seeds derive
    from ``seed`` and the body and run (see ``service.grids.derive_seed``), so the
    conditions of one run are paired. ``warnings`` names settings that make a learner
    other than it reads (a BO budget within its initial samples)."""
    grid_id, ids = grids.create_grid(nursery.db, nursery.settings, **body.model_dump())
    nursery.wake()
    return GridCreated(id=grid_id, experiment_ids=ids,
                       warnings=grids.grid_public(nursery.db, grid_id)["warnings"])


@router.get("", response_model=GridsPublic, summary="List the grids",
            dependencies=[Depends(known_query_only)], responses=UNKNOWN_QUERY_RESPONSE)
def list_grids(
    nursery: NurseryDep,
    offset: Offset = 0,
    limit: Annotated[int, Query(ge=1, le=1000)] = 100,
    order: Annotated[Literal["newest", "oldest"], Query(
        description="newest (the default) or oldest first, by id; page with `oldest` "
                    "where grids may be added meanwhile")] = "newest",
) -> GridsPublic:
    data, count = grids.list_grids(nursery.db, offset=offset, limit=limit, order=order)
    return GridsPublic(data=data, count=count)


@router.get("/{grid_id}", response_model=GridPublic, summary="Read a grid",
            responses={404: {"description": "No such grid."}})
def get_grid(grid_id: GridId, nursery: NurseryDep) -> GridPublic:
    return GridPublic(**grids.grid_public(nursery.db, grid_id))
