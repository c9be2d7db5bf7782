"""``/api/v1/evolutions``: start, read, page, trace and cancel/resume evolution runs.

The request's shape is checked here (types, ranges, unknown keys); what depends on the
catalogue and on the other fields (bodies, controllers, options, comma with lambda <
mu, the caps) is checked by ``service.evolution.validate_spec``: a 422 either way.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import APIRouter, Depends, Path, Query, Response
from pydantic import BaseModel, ConfigDict, Field

from api.deps import NurseryDep
from api.query import UNKNOWN_QUERY_RESPONSE, known_query_only
from api.schemas import MAX_ID, Offset, UtcDateTime
from db import evolution_store
from service import bodies, evolution, media
from service.errors import NotFound, RenderUnavailable

router = APIRouter(prefix="/evolutions", tags=["evolutions"])

EvolutionId = Annotated[int, Path(ge=1, le=MAX_ID, description="the evolution's id")]
IndividualId = Annotated[int, Path(ge=1, le=MAX_ID, description="the individual's id")]
NOT_FOUND = {404: {"description": "No such evolution."}}
STATE_CONFLICT = {409: {"description": "The evolution's state does not allow it."}}


#: An integer that is not a bool (``true`` is not 1 trial).
StrictCount = Annotated[int, Field(strict=True)]


class EvolutionCreate(BaseModel):
    """An evolution: ``initial`` bodies, then ``generations - 1`` generations of
    ``lambda`` newborns, each learning before (mu+lambda) or (mu,lambda) selection."""

    model_config = ConfigDict(extra="forbid", populate_by_name=True, json_schema_extra={
        "examples": [{
            "name": "small", "seed": 1, "initial": {"random": 4, "max_modules": 8},
            "mu": 2, "lambda": 2, "generations": 3,
            "learning": {"controller": "open_loop", "learner": "random", "trials": 5,
                         "trial_seconds": 5}}]})

    name: str = Field(min_length=1, max_length=200)
    seed: int = Field(default=0, ge=0, le=2**31 - 1, strict=True)
    initial: dict[str, Any] = Field(
        description="{random: N, and optional limits for these bodies} or {bodies: [names]}")
    mu: int = Field(ge=1, le=1000, strict=True, description="parents kept per generation")
    lambda_: int = Field(alias="lambda", ge=1, le=1000, strict=True,
                         description="newborns per generation")
    generations: int = Field(ge=1, le=1000, strict=True,
                             description="generations including the initial one")
    selection: Literal["plus", "comma"] = "plus"
    tournament: int = Field(default=2, ge=1, le=1000, strict=True)
    mutation_rates: dict[str, Annotated[float, Field(strict=True, ge=0,
                                                     allow_inf_nan=False)]] | None = Field(
        default=None, description="add_module, remove_subtree, rotate, swap_type (relative)")
    crossover_probability: float = Field(default=0.0, ge=0, le=1, allow_inf_nan=False,
                                         strict=True)
    limits: dict[str, Any] = Field(
        default_factory=dict,
        description="max_modules, min_hinges, max_hinges, max_depth, hinge_probability")
    learning: dict[str, Any] = Field(
        default_factory=dict,
        description="controller, learner, trials, trial_seconds, learner_options, "
                    "controller_options, servo, servo_options, physics")
    fitness: Literal["best"] | dict[Literal["mean_last"], StrictCount] = Field(
        default="best", description="best (the best trial) or {mean_last: k}")


class EvolutionCreated(BaseModel):
    id: int
    experiment_ids: list[int]


class EvolutionPublic(BaseModel):
    id: int
    name: str
    seed: int
    state: Literal["running", "completed", "cancelled"]
    generation: int
    generations: int
    parents: list[int]
    spec: dict[str, Any]
    created_at: UtcDateTime
    finished_at: UtcDateTime | None = None
    progress: dict[str, int] | None = None
    per_generation: list[dict[str, Any]] | None = None


class EvolutionsPublic(BaseModel):
    data: list[EvolutionPublic]
    count: int


class IndividualPublic(BaseModel):
    id: int
    generation: int
    position: int
    body_yaml: str
    mjcf_sha256: str
    module_count: int
    hinge_count: int
    parents: list[int]
    operator: str
    detail: str
    experiment_id: int | None
    experiment_state: str | None = None
    fitness: float | None
    fate: str | None
    reason: str | None


class IndividualsPublic(BaseModel):
    data: list[IndividualPublic]
    count: int


Limit = Annotated[int, Query(ge=1, le=1000)]


@router.post("", status_code=201, response_model=EvolutionCreated,
             summary="Start an evolution")
def create_evolution(body: EvolutionCreate, nursery: NurseryDep) -> EvolutionCreated:
    """Stores the evolution and its generation 0 and queues one experiment per
    individual; later generations are drawn as each one ends."""
    raw = body.model_dump(by_alias=True, exclude_none=True)
    eid = evolution.create_evolution(nursery.db, nursery.settings, raw)
    nursery.wake()
    first = evolution.individuals(nursery.db, eid, limit=1000)[0]
    return EvolutionCreated(id=eid, experiment_ids=[i["experiment_id"] for i in first])


@router.get("", response_model=EvolutionsPublic, summary="List the evolutions",
            dependencies=[Depends(known_query_only)], responses=UNKNOWN_QUERY_RESPONSE)
def list_evolutions(nursery: NurseryDep, offset: Offset = 0, limit: Limit = 100
                    ) -> EvolutionsPublic:
    data, count = evolution.list_evolutions(nursery.db, offset=offset, limit=limit)
    return EvolutionsPublic(data=data, count=count)


@router.get("/{evolution_id}", response_model=EvolutionPublic, responses=NOT_FOUND,
            summary="Read an evolution with its per-generation statistics")
def get_evolution(evolution_id: EvolutionId, nursery: NurseryDep) -> EvolutionPublic:
    return EvolutionPublic(**evolution.evolution_public(nursery.db, evolution_id))


@router.get("/{evolution_id}/individuals", response_model=IndividualsPublic,
            dependencies=[Depends(known_query_only)],
            responses={**NOT_FOUND, **UNKNOWN_QUERY_RESPONSE},
            summary="Page an evolution's individuals")
def list_individuals(
    evolution_id: EvolutionId, nursery: NurseryDep, offset: Offset = 0, limit: Limit = 100,
    generation: Annotated[int | None, Query(ge=0, le=1000, description="only this one")] = None,
) -> IndividualsPublic:
    data, count = evolution.individuals(nursery.db, evolution_id, generation=generation,
                                        offset=offset, limit=limit)
    return IndividualsPublic(data=data, count=count)


@router.get("/{evolution_id}/lineage", response_model=IndividualsPublic,
            dependencies=[Depends(known_query_only)],
            responses={**NOT_FOUND, **UNKNOWN_QUERY_RESPONSE},
            summary="An individual and its ancestors, with the operators that made them")
def lineage(
    evolution_id: EvolutionId, nursery: NurseryDep,
    individual: Annotated[int, Query(ge=1, le=MAX_ID, description="the individual's id")],
) -> IndividualsPublic:
    data = evolution.lineage(nursery.db, evolution_id, individual)
    return IndividualsPublic(data=data, count=len(data))


@router.get(
    "/{evolution_id}/individuals/{individual_id}/picture",
    response_class=Response,
    summary="A picture of an individual's body (PNG)",
    responses={200: {"content": {"image/png": {"schema": {"type": "string",
                                                          "format": "binary"}}}},
               404: {"description": "No such evolution or individual."},
               503: {"description": "Cannot render on this server."}},
)
def individual_picture(evolution_id: EvolutionId, individual_id: IndividualId,
                       nursery: NurseryDep) -> Response:
    """The settled body of one individual, from its stored YAML (its body is not a
    catalogue body, so /bodies/{name}/picture.png does not know it); cached."""
    with nursery.db.session(write=False) as s:
        if evolution_store.get_evolution(s, evolution_id) is None:
            raise NotFound(f"no evolution {evolution_id}")
        ind = evolution_store.get_individuals(s, evolution_id, [individual_id]).get(individual_id)
        if ind is None:
            raise NotFound(f"no individual {individual_id} in evolution {evolution_id}")
        name, text = evolution.body_name(ind.generation, ind.position), ind.body_yaml
    body = bodies.body_from(name, text)
    try:
        png = media.body_picture(nursery.settings.media_path(), body)
    except Exception as exc:  # noqa: BLE001 - no GL, no EGL, a driver problem
        raise RenderUnavailable(f"rendering failed: {type(exc).__name__}: {exc}") from None
    return Response(png, media_type="image/png")


@router.post("/{evolution_id}/cancel", response_model=EvolutionPublic,
             responses={**NOT_FOUND, **STATE_CONFLICT}, summary="Cancel an evolution")
def cancel(evolution_id: EvolutionId, nursery: NurseryDep) -> EvolutionPublic:
    out = evolution.cancel(nursery.db, evolution_id)
    nursery.wake()
    return EvolutionPublic(**out)


@router.post("/{evolution_id}/resume", response_model=EvolutionPublic,
             responses={**NOT_FOUND, **STATE_CONFLICT}, summary="Resume an evolution")
def resume(evolution_id: EvolutionId, nursery: NurseryDep) -> EvolutionPublic:
    out = evolution.resume(nursery.db, evolution_id)
    nursery.wake()
    return EvolutionPublic(**out)
