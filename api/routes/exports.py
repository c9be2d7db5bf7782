"""Tidy trial exports: one row per trial of a grid (``/grids/{id}/trials``) or of several
grids (``/compare/trials?grids=1,4``), as CSV or Parquet (streamed) or JSON pages.

The columns are those of ``service.exports`` (docs/service.md, "Exports").
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Query
from fastapi.responses import StreamingResponse
from pydantic import BaseModel

from api.deps import NurseryDep
from api.schemas import MAX_ID, GridId, check_ids
from service import exports

router = APIRouter(tags=["exports"])

Format = Literal["json", "csv", "parquet"]
Offset = Annotated[int, Query(ge=0, le=MAX_ID, description="JSON only: the first row")]
Limit = Annotated[
    int,
    Query(ge=1, le=exports.PAGE_MAX, description="JSON only: rows in the page"),
]

_MEDIA = {"csv": "text/csv; charset=utf-8", "parquet": "application/vnd.apache.parquet"}
_RESPONSES: dict[int | str, dict[str, Any]] = {
    200: {"content": {"text/csv": {"schema": {"type": "string"}},
                      "application/vnd.apache.parquet": {"schema": {"type": "string",
                                                                    "format": "binary"}}}},
    404: {"description": "A grid is not stored."},
}


class TidyTrialsPage(BaseModel):
    """Rows ``offset..`` of a tidy export: each row a list of values in ``columns``
    order (null where missing); ``count`` = rows of the whole export."""

    columns: list[str]
    data: list[list[Any]]
    count: int


def _export(nursery: Any, grid_ids: Sequence[int], stem: str, format: str, offset: int,
            limit: int) -> Any:
    # Planned here, before any byte is sent: a missing grid is a 404, not a broken stream.
    plan = exports.plan_export(nursery.db, grid_ids)
    if format == "json":
        return TidyTrialsPage(**exports.json_page(nursery.db, plan, offset=offset, limit=limit))
    chunks = (exports.iter_csv if format == "csv" else exports.iter_parquet)(nursery.db, plan)
    return StreamingResponse(
        chunks,
        media_type=_MEDIA[format],
        headers={"Content-Disposition": f'attachment; filename="{stem}.{format}"'},
    )


@router.get("/grids/{grid_id}/trials", response_model=TidyTrialsPage, responses=_RESPONSES,
            summary="A grid's trials, one row each (JSON, CSV or Parquet)")
def grid_trials(
    grid_id: GridId,
    nursery: NurseryDep,
    format: Format = "json",  # noqa: A002 - the query parameter's name
    offset: Offset = 0,
    limit: Limit = exports.PAGE_DEFAULT,
):
    """Every trial of the grid, one row each: the experiment's factors, the trial's
    number and metrics, extra fields and named parameters. CSV and Parquet stream the
    whole grid; JSON is paged (``offset``, ``limit``)."""
    return _export(nursery, [grid_id], f"grid-{grid_id}-trials", format, offset, limit)


@router.get("/compare/trials", response_model=TidyTrialsPage, responses=_RESPONSES,
            summary="Several grids' trials in one table (JSON, CSV or Parquet)")
def compare_trials(
    nursery: NurseryDep,
    grids: Annotated[
        str, Query(max_length=400, description="1 to 20 distinct grid ids, comma-separated",
                   examples=["1,4"])
    ],
    format: Format = "json",  # noqa: A002 - the query parameter's name
    offset: Offset = 0,
    limit: Limit = exports.PAGE_DEFAULT,
):
    """The trials of several grids in one table (grids in the order given), with the
    union of their parameter columns; otherwise as ``/grids/{id}/trials``."""
    ids = check_ids(exports.parse_grid_ids(grids), ("query", "grids"))
    stem = f"grids-{'-'.join(map(str, ids))}-trials"
    return _export(nursery, ids, stem, format, offset, limit)
