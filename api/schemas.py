"""Request and response schemas, after FastAPI's full-stack template:
``XCreate`` (a request), ``XPublic`` (one object), ``XsPublic`` (``{data, count}``)."""

from __future__ import annotations

import datetime as dt
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

State = Literal["queued", "running", "completed", "failed", "cancelled"]


class GridCreate(BaseModel):
    """A grid: one experiment per (body, controller, learner, variant, run)."""

    model_config = ConfigDict(extra="forbid")

    name: str = Field(min_length=1, max_length=200)
    bodies: list[str] = Field(min_length=1, max_length=100)
    controllers: list[str] = Field(min_length=1, max_length=10)
    learners: list[str] = Field(default_factory=lambda: ["bo"], min_length=1, max_length=10)
    runs: int = Field(default=10, ge=1, le=1000)
    trials: int = Field(default=300, ge=1, le=10_000)
    trial_seconds: float = Field(default=60.0, gt=0, le=600)
    seed: int = Field(default=0, ge=0, le=2**31 - 1)
    learner_options: dict[str, Any] = Field(default_factory=dict)
    controller_options: dict[str, Any] = Field(default_factory=dict)
    target_direction: float = Field(default=0.0, allow_inf_nan=False)
    servo: Literal["position", "revolve"] = Field(
        default="position",
        description="servo model: position (kp 3, the default) or revolve (velocity "
                    "P (target - angle), the thesis' simulator)")
    servo_options: dict[str, Any] = Field(
        default_factory=dict, description="position: {kp}; revolve: {p} (default 1.0)")
    variants: dict[str, dict[str, Any] | None] | list[dict[str, Any]] | None = Field(
        default=None,
        description="named option sets compared as conditions: {name: {controller_options, "
                    "learner_options, servo, servo_options, target_direction}}; options merge "
                    "over the grid's, seeds are shared (paired)")


class GridCreated(BaseModel):
    id: int
    experiment_ids: list[int]
    warnings: list[str] = Field(default_factory=list)


class StateCounts(BaseModel):
    queued: int = 0
    running: int = 0
    completed: int = 0
    failed: int = 0
    cancelled: int = 0


class GridPublic(BaseModel):
    id: int
    name: str
    seed: int
    bodies: list[str]
    controllers: list[str]
    learners: list[str]
    runs: int
    trials: int
    trial_seconds: float
    learner_options: dict[str, Any]
    controller_options: dict[str, Any]
    target_direction: float = 0.0
    servo: str = "position"
    servo_options: dict[str, Any] = Field(default_factory=dict)
    variants: list[dict[str, Any]] = Field(default_factory=list)
    created_at: dt.datetime
    experiments: int
    states: StateCounts
    trials_done: int
    trials_total: int
    warnings: list[str] = Field(default_factory=list)
    experiment_ids: list[int] | None = None


class GridsPublic(BaseModel):
    data: list[GridPublic]
    count: int


class ExperimentPublic(BaseModel):
    id: int
    grid_id: int | None
    body: str
    controller: str
    learner: str
    variant: str | None = None
    run: int
    seed: int
    state: State
    reason: str | None
    trials_done: int
    trials_total: int
    trial_seconds: float
    target_direction: float
    best_fitness: float | None
    best_trial: int | None
    learner_options: dict[str, Any]
    controller_options: dict[str, Any]
    servo: str | None = "position"
    servo_options: dict[str, Any] | None = None
    launches: int
    failures: int
    worker_node: str | None
    provenance: dict[str, Any]
    created_at: dt.datetime
    started_at: dt.datetime | None
    finished_at: dt.datetime | None
    #: Names of the trials' parameters in their flat order (only on a single experiment).
    parameter_names: list[str] = []


class ExperimentsPublic(BaseModel):
    data: list[ExperimentPublic]
    count: int


class ExtendRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")

    trials: int = Field(ge=1, le=10_000)


class TrialsPublic(BaseModel):
    """Flat trial rows: ``number``, the metrics, ``params_0..``; ``count`` = trials done."""

    data: list[dict[str, Any]]
    count: int


class BodyCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")

    name: str = Field(min_length=1, max_length=64)
    yaml: str = Field(min_length=1, max_length=200_000)


class BodyPublic(BaseModel):
    model_config = ConfigDict(extra="allow")

    name: str
    builtin: bool
    hinges: int | None = None
    mjcf_sha256: str | None = None


class BodiesPublic(BaseModel):
    data: list[BodyPublic]
    count: int


class Health(BaseModel):
    status: Literal["ok"]
    dispatcher: bool
    version: str
