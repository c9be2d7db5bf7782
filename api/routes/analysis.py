"""``/api/v1/grids/{id}/...``: learning curves, statistics, the noise retest, figures and
the report (``service.analysis`` over the grid's stored trials)."""

from __future__ import annotations

from typing import Annotated, Literal

from fastapi import APIRouter, Query, Request
from fastapi.responses import HTMLResponse, PlainTextResponse, Response
from pydantic import AliasChoices, BaseModel, ConfigDict, Field

from api.deps import NurseryDep
from service import grid_analysis

router = APIRouter(prefix="/grids", tags=["analysis"])


class RetestCreate(BaseModel):
    """``sigma``: std of the noise on the normalised servo command (the thesis: 0.05);
    ``controllers``: which experiments to replay (default: all)."""

    model_config = ConfigDict(extra="forbid", populate_by_name=True)

    sigma: float = Field(default=grid_analysis.DEFAULT_NOISE_SIGMA, ge=0, le=1,
                         validation_alias=AliasChoices("sigma", "noise_sigma"))
    controllers: list[str] | None = Field(default=None, min_length=1, max_length=10)
    noise_seed: int = Field(default=0, ge=0, le=2**31 - 1)


@router.get("/{grid_id}/curves")
def get_curves(
    grid_id: int, nursery: NurseryDep, kind: Literal["best", "raw"] = "best"
) -> dict:
    """Mean best-so-far (or raw) fitness per trial and its 95% band, per condition."""
    return grid_analysis.curves(nursery.db, grid_id, kind).to_dict()


@router.get("/{grid_id}/stats")
def get_stats(grid_id: int, nursery: NurseryDep, complete_only: bool = False) -> dict:
    """End-value statistics (the thesis' section 3.4 tests)."""
    return grid_analysis.stats(nursery.db, grid_id, complete_only).to_dict()


@router.post("/{grid_id}/retest")
def post_retest(
    grid_id: int, nursery: NurseryDep, body: RetestCreate | None = None
) -> dict:
    """Replays each completed experiment's best trial with noise (blocks until done)."""
    body = body or RetestCreate()
    rows = grid_analysis.run_retest(
        nursery.db, nursery.settings, grid_id,
        noise_sigma=body.sigma, noise_seed=body.noise_seed, controllers=body.controllers,
    )
    return {"data": rows, "count": len(rows)}


@router.get("/{grid_id}/retest")
def get_retest(
    grid_id: int,
    nursery: NurseryDep,
    noise_sigma: Annotated[float | None, Query(ge=0, le=1)] = None,
) -> dict:
    """The stored retest rows and their analysis (deltas, the thesis' Table 5)."""
    rows = grid_analysis.retest_rows(nursery.db, grid_id, noise_sigma)
    return {
        "data": rows,
        "count": len(rows),
        "analysis": grid_analysis.retest(nursery.db, grid_id, noise_sigma).to_dict(),
    }


@router.get("/{grid_id}/figures/{name}.{ext}")
def get_figure_file(
    grid_id: int,
    name: Literal["curves", "end_values", "retest"],
    ext: Literal["png", "svg"],
    nursery: NurseryDep,
) -> Response:
    """The thesis' Figures 9-11 as files: ``curves.png``, ``end_values.svg``, ..."""
    return get_figure(grid_id, name, nursery, ext)


@router.get("/{grid_id}/figures/{name}")
def get_figure(
    grid_id: int,
    name: Literal["curves", "end_values", "retest"],
    nursery: NurseryDep,
    format: Literal["png", "svg"] = "png",  # noqa: A002
) -> Response:
    data = grid_analysis.figure(nursery.db, grid_id, name, format)
    media = "image/png" if format == "png" else "image/svg+xml"
    return Response(data, media_type=media)


@router.get("/{grid_id}/report")
def get_report(
    grid_id: int,
    request: Request,
    nursery: NurseryDep,
    format: Literal["markdown", "html"] = "markdown",  # noqa: A002
    figures: Literal["api", "relative"] = "api",
) -> Response:
    """Markdown or HTML with the thesis' Tables 4 and 5 and the figures (linked to this
    API, or ``figures=relative``: to ``curves.png`` etc. in the report's folder)."""
    base = str(request.base_url).rstrip("/")
    text = grid_analysis.report(nursery.db, grid_id, format, base_url=base,
                                relative_figures=figures == "relative")
    if format == "html":
        return HTMLResponse(text)
    return PlainTextResponse(text, media_type="text/markdown")
