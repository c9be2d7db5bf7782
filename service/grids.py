"""Grids: one experiment per (body, controller, learner, variant, run).

Seeds: the experiment of run ``r`` (0-based) on ``body`` gets

    seed = int.from_bytes(sha256(f"nursery-grid:{grid_seed}:{body}:{r}").digest()[:4],
                          "big") & 0x7FFFFFFF

The seed depends on the grid seed, the body and the run, *not* on the controller, the
learner or the variant: within a grid, the conditions of one (body, run) share their
random streams (the same 50 Latin-hypercube samples, the same noise), common random
numbers that make the paired comparisons of the thesis fairer. Runs differ in seed.
"""

from __future__ import annotations

import hashlib
import itertools
import re
from collections.abc import Sequence
from typing import Any

from db import Database, store
from robots.mjcf import mjcf_hash
from service import catalog
from service.errors import InvalidInput, NotFound
from service.provenance import experiment_provenance
from service.settings import Settings
from service.variants import Variant, parse_variants

TRIALS_MAX = 10_000
TRIAL_SECONDS_MAX = 600.0
RUNS_MAX = 1000

SPEC_FIELDS = (
    "body",
    "controller",
    "learner",
    "seed",
    "trials",
    "trial_seconds",
    "learner_options",
    "controller_options",
    "target_direction",
    "body_yaml",
    "servo_options",
    "servo",
    "physics",
)


def derive_seed(grid_seed: int, body: str, run: int) -> int:
    """The seed of run ``run`` (0-based) of ``body`` in a grid seeded ``grid_seed``."""
    digest = hashlib.sha256(f"nursery-grid:{int(grid_seed)}:{body}:{int(run)}".encode()).digest()
    return int.from_bytes(digest[:4], "big") & 0x7FFFFFFF


def _spec_error(exc: ValueError) -> InvalidInput:
    """The worker spec's ValueError as a 422, located at the first field it names."""
    msg = str(exc)
    found = [(m.start(), f) for f in SPEC_FIELDS if (m := re.search(rf"\b{f}\b", msg))]
    field = min(found)[1] if found else "grid"
    field = {"body": "bodies", "controller": "controllers", "learner": "learners"}.get(
        field, field
    )
    return InvalidInput(("body", field), msg)


def _variant_error(err: InvalidInput, variant: Variant | None) -> InvalidInput:
    """A spec error of one variant's experiments, located at that variant."""
    if variant is None:
        return err
    field = err.loc[-1]
    where = field if field in variant.overrides else None
    loc = ("body", "variants", variant.name) + ((where,) if where else ())
    return InvalidInput(loc, f"variant {variant.name!r}: {err.msg}")


def _check_names(field: str, values: Sequence[str], known: Sequence[str]) -> None:
    if not values:
        raise InvalidInput(("body", field), "must name at least one")
    seen = set()
    for i, v in enumerate(values):
        if v in seen:
            raise InvalidInput(("body", field, i), f"{v!r} appears twice")
        seen.add(v)
        if v not in known:
            raise InvalidInput(
                ("body", field, i), f"unknown {field[:-1]} {v!r}; known: {', '.join(known)}"
            )


def create_grid(
    db: Database,
    settings: Settings,
    *,
    name: str,
    bodies: Sequence[str],
    controllers: Sequence[str],
    runs: int,
    trials: int,
    trial_seconds: float,
    seed: int,
    learners: Sequence[str] = ("bo",),
    learner_options: dict[str, Any] | None = None,
    controller_options: dict[str, Any] | None = None,
    target_direction: float = 0.0,
    servo: str = "position",
    servo_options: dict[str, Any] | None = None,
    variants: Any = None,
    physics: str = "thesis",
) -> tuple[int, list[int]]:
    """Validates a grid and queues its experiments, all in one transaction.

    ``variants`` (see :mod:`service.variants`) adds a condition axis: one experiment per
    (body, controller, learner, variant, run), the variant's overrides applied over the
    grid's options; without it the grid has one unnamed variant.

    Returns:
        ``(grid_id, experiment_ids)``.

    Raises:
        InvalidInput: naming the field and the problem; nothing is written.
    """
    learner_options = dict(learner_options or {})
    controller_options = dict(controller_options or {})
    servo_options = dict(servo_options or {})
    if not 1 <= int(runs) <= RUNS_MAX:
        raise InvalidInput(("body", "runs"), f"must be 1..{RUNS_MAX}, got {runs}")
    if not 1 <= int(trials) <= TRIALS_MAX:
        raise InvalidInput(("body", "trials"), f"must be 1..{TRIALS_MAX}, got {trials}")
    if not 0 < float(trial_seconds) <= TRIAL_SECONDS_MAX:
        raise InvalidInput(
            ("body", "trial_seconds"),
            f"must be > 0 and <= {TRIAL_SECONDS_MAX}, got {trial_seconds}",
        )
    _check_names("controllers", controllers, catalog.controller_names())
    _check_names("learners", learners, catalog.learner_names())
    parsed = parse_variants(variants)
    n_exp = len(bodies) * len(controllers) * len(learners) * max(len(parsed), 1) * int(runs)
    if n_exp > settings.max_grid_experiments:
        raise InvalidInput(
            ("body", "runs"),
            f"grid of {n_exp} experiments exceeds the cap of {settings.max_grid_experiments} "
            "(NURSERY_MAX_GRID_EXPERIMENTS)",
        )
    if n_exp * int(trials) > settings.max_grid_trials:
        raise InvalidInput(
            ("body", "trials"),
            f"grid of {n_exp * int(trials)} trials exceeds the cap of {settings.max_grid_trials} "
            "(NURSERY_MAX_GRID_TRIALS)",
        )

    from workers.spec import ExperimentSpec

    with db.session() as s:
        if not bodies:
            raise InvalidInput(("body", "bodies"), "must name at least one")
        resolved = {}
        for i, b in enumerate(bodies):
            if b in resolved:
                raise InvalidInput(("body", "bodies", i), f"{b!r} appears twice")
            r = catalog.resolve_body(s, b)
            if r is None:
                known = catalog.builtin_names() + [c.name for c in store.list_custom_bodies(s)]
                raise InvalidInput(
                    ("body", "bodies", i), f"unknown body {b!r}; known: {', '.join(known)}"
                )
            resolved[b] = r
        rows = []
        hashes: dict[tuple[str, str], str] = {}
        base = {
            "learner_options": learner_options,
            "controller_options": controller_options,
            "target_direction": float(target_direction),
            "servo": servo,
            "servo_options": servo_options,
            "physics": physics,
        }
        conditions: list[Variant | None] = list(parsed) or [None]
        for b, c, lrn, variant in itertools.product(bodies, controllers, learners, conditions):
            settings_v = base if variant is None else variant.apply(base)
            spec = {
                "body": b,
                "controller": c,
                "learner": lrn,
                "seed": derive_seed(seed, b, 0),
                "trials": int(trials),
                "trial_seconds": float(trial_seconds),
                "body_yaml": resolved[b].yaml_text,
                **settings_v,
            }
            try:
                world = ExperimentSpec(**spec).validate().physics_params()
            except (ValueError, TypeError) as exc:
                raise _variant_error(_spec_error(ValueError(str(exc))), variant) from None
            key = (b, repr(world))
            if key not in hashes:
                hashes[key] = mjcf_hash(resolved[b].body, world)
            for run in range(int(runs)):
                es = derive_seed(seed, b, run)
                rows.append(
                    {
                        "body": b,
                        "body_yaml": resolved[b].yaml_text,
                        "controller": c,
                        "learner": lrn,
                        "variant": None if variant is None else variant.name,
                        "run": run,
                        "seed": es,
                        "trials_total": int(trials),
                        "trial_seconds": float(trial_seconds),
                        "target_direction": float(spec["target_direction"]),
                        "learner_options": spec["learner_options"],
                        "controller_options": spec["controller_options"],
                        "servo": spec["servo"],
                        "servo_options": spec["servo_options"],
                        "physics": spec["physics"],
                        "provenance": experiment_provenance(seed=es, mjcf_sha256=hashes[key]),
                    }
                )
        grid_spec = {
            "bodies": list(bodies),
            "controllers": list(controllers),
            "learners": list(learners),
            "runs": int(runs),
            "trials": int(trials),
            "trial_seconds": float(trial_seconds),
            "learner_options": learner_options,
            "controller_options": controller_options,
            "target_direction": float(target_direction),
            "servo": servo,
            "servo_options": servo_options,
            "physics": physics,
        }
        if parsed:
            grid_spec["variants"] = [v.to_dict() for v in parsed]
        grid = store.create_grid(s, name=name, seed=int(seed), spec=grid_spec, experiments=rows)
        return grid.id, store.grid_experiment_ids(s, grid.id)


def budget_warnings(spec: dict[str, Any]) -> list[str]:
    """What a grid's settings make of its learners that a reader would not guess: a BO
    or local-search learner whose trials all fall within its initial Latin hypercube
    never models or steps, so it is the same sampling as every other learner there."""
    from workers.learners import initial_samples

    variants = [Variant(v["name"], {k: x for k, x in v.items() if k != "name"})
                for v in spec.get("variants") or []] or [None]
    trials = int(spec["trials"])
    out = []
    for learner in spec.get("learners", []):
        for variant in variants:
            options = dict(spec.get("learner_options") or {})
            if variant is not None:
                options = variant.apply({"learner_options": options})["learner_options"]
            n_init = initial_samples(learner, options)
            if n_init is not None and trials <= n_init:
                where = "" if variant is None else f" (variant {variant.name!r})"
                out.append(
                    f"learner {learner!r}{where}: trials {trials} <= n_init {n_init}, so it "
                    "never leaves its initial Latin hypercube and samples exactly as random "
                    "search; set learner_options.n_init below trials"
                )
    return out


def grid_public(db: Database, grid_id: int) -> dict[str, Any]:
    """A grid with its state counts and trial totals.

    Raises:
        NotFound: no such grid.
    """
    with db.session(write=False) as s:
        grid = store.get_grid(s, grid_id)
        if grid is None:
            raise NotFound(f"no grid {grid_id}")
        return _public(s, grid, with_ids=True)


def _public(s: Any, grid: Any, *, with_ids: bool) -> dict[str, Any]:
    summary = store.grid_summary(s, grid.id)
    d = {
        "id": grid.id,
        "name": grid.name,
        "seed": grid.seed,
        **grid.spec,
        "variants": list(grid.spec.get("variants") or []),
        "created_at": grid.created_at,
        "states": summary["states"],
        "experiments": sum(summary["states"].values()),
        "trials_done": summary["trials_done"],
        "trials_total": summary["trials_total"],
        "warnings": budget_warnings(grid.spec),
    }
    if with_ids:
        d["experiment_ids"] = store.grid_experiment_ids(s, grid.id)
    return d


def list_grids(
    db: Database, *, offset: int = 0, limit: int = 100, order: str = "newest"
) -> tuple[list[dict], int]:
    """A page of the grids, ``order`` ``"newest"`` or ``"oldest"`` first, and the count."""
    if order not in ("newest", "oldest"):
        raise InvalidInput(("query", "order"), f"order must be newest or oldest, not {order!r}")
    with db.session(write=False) as s:
        grids, count = store.list_grids(
            s, offset=offset, limit=limit, newest_first=order == "newest"
        )
        return [_public(s, g, with_ids=False) for g in grids], count


def require_grid(db: Database, grid_id: int) -> None:
    with db.session(write=False) as s:
        if store.get_grid(s, grid_id) is None:
            raise NotFound(f"no grid {grid_id}")
