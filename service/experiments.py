"""Experiments: reads, trial export and the cancel / resume / extend actions.

Actions are compare-and-set on the experiment's state:

* cancel: ``queued | running -> cancelled`` (the dispatcher then stops the worker);
* resume: ``failed | cancelled -> queued`` (the retry count starts again; the run
  continues from its last committed trial);
* extend by N: ``trials_total += N``; a ``completed`` experiment goes back to
  ``queued`` and continues from its last trial; a running one continues when its
  current stream ends; a failed or cancelled one keeps its state until resumed.

An action the state does not allow raises :class:`Conflict` (HTTP 409).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from db import (
    CANCELLED,
    COMPLETED,
    FAILED,
    QUEUED,
    RUNNING,
    TRIAL_METRICS,
    Database,
    Experiment,
    evolution_store,
    store,
)
from db.models import utcnow
from service import lookup, trial_rows
from service.errors import Conflict, InvalidInput, RenderUnavailable
from service.exports import parameter_names
from service.spec_mapping import experiment_spec
from service.trial_rows import flatten
from service.vocabulary import TRIALS

PUBLIC_FIELDS = (
    "id",
    "grid_id",
    "body",
    "controller",
    "learner",
    "variant",
    "run",
    "seed",
    "state",
    "reason",
    "trials_done",
    "trials_total",
    "trial_seconds",
    "target_direction",
    "best_fitness",
    "best_trial",
    "learner_options",
    "controller_options",
    "servo",
    "servo_options",
    "physics",
    "launches",
    "failures",
    "worker_node",
    "provenance",
    "created_at",
    "started_at",
    "finished_at",
)


def public(exp: Experiment) -> dict[str, Any]:
    out = {k: getattr(exp, k) for k in PUBLIC_FIELDS}
    out["servo"] = exp.servo or "position"  # rows from before the servo was a factor
    out["servo_options"] = exp.servo_options or {}
    out["physics"] = exp.physics or "thesis"  # rows from before the preset was a factor
    return out


def get_experiment(db: Database, experiment_id: int) -> dict[str, Any]:
    """An experiment's public fields and its ``parameter_names`` (the names of its
    trials' parameters, in their flat order; see ``robots.body.Body.parameter_names``)."""
    with db.session(write=False) as s:
        return _view(s, experiment_id)


def _view(s: Any, experiment_id: int) -> dict[str, Any]:
    """The experiment as this session sees it. The actions below read it inside their own
    write transaction, so their answer is the state they set, not whatever the
    dispatcher made of it a moment after the commit."""
    s.expire_all()  # the compare-and-set updates bypass the identity map
    exp = lookup.experiment(s, experiment_id)
    out = public(exp)
    out["parameter_names"] = parameter_names(exp.body, exp.body_yaml)
    born = evolution_store.individual_of_experiment(s, experiment_id)
    out["individual"] = None if born is None else {
        "evolution_id": born.evolution_id, "id": born.id, "generation": born.generation}
    return out


def list_experiments(
    db: Database,
    *,
    grid_id: int | None = None,
    state: str | None = None,
    variant: str | None = None,
    body: str | None = None,
    controller: str | None = None,
    learner: str | None = None,
    sort: str = "id",
    offset: int = 0,
    limit: int = 1000,
) -> tuple[list[dict[str, Any]], int]:
    """A page of the experiments that match every filter given, in ``sort`` order (see
    ``db.store.list_experiments``), and how many match."""
    if sort.removeprefix("-") not in store.EXPERIMENT_SORTS:
        raise InvalidInput(("query", "sort"), f"unknown sort {sort!r}; known: "
                           f"{', '.join(store.EXPERIMENT_SORTS)} (- first: descending)")
    with db.session(write=False) as s:
        if grid_id is not None:
            lookup.grid(s, grid_id)
        rows, count = store.list_experiments(
            s, grid_id=grid_id, state=state, variant=variant, body=body,
            controller=controller, learner=learner, sort=sort, offset=offset, limit=limit,
        )
        return [public(e) for e in rows], count


# ------------------------------------------------------------------------ trials


def trial_columns(n_params: int) -> list[str]:
    """Export columns: ``number``, the metrics, then ``params_0..params_{n-1}``."""
    return trial_rows.trial_columns(TRIAL_METRICS, n_params)


def trials(
    db: Database, experiment_id: int, *, offset: int = 0, limit: int | None = None,
    sort: str = "number",
) -> tuple[list[dict[str, Any]], int]:
    """Flat trial rows of one experiment, in ``sort`` order (see
    ``db.store.trial_rows``), and how many it has."""
    if sort.removeprefix("-") not in store.TRIAL_SORTS:
        raise InvalidInput(("query", "sort"), f"unknown sort {sort!r}; known: "
                           f"{', '.join(store.TRIAL_SORTS)} (- first: descending)")
    with db.session(write=False) as s:
        exp = lookup.experiment(s, experiment_id)
        rows = store.trial_rows(s, experiment_id, offset=offset, limit=limit, sort=sort)
        return [flatten(r) for r in rows], int(exp.trials_done)


def trials_page(
    db: Database, experiment_id: int, *, offset: int = 0, limit: int | None = None,
    sort: str = "number",
) -> dict[str, Any]:
    """One page of an experiment's trials as the trials view shows them: ``{columns,
    data, count}``, each row with ``best_so_far`` (the best fitness of the trials numbered
    up to its own, whatever the page's sort; null while none has a fitness), the columns
    in table order (``number``, ``fitness``, ``best_so_far``, the other metrics,
    ``params_0..``, any other field). A page that is not the first in trial order reads
    the experiment's fitness history for the best so far."""
    rows, count = trials(db, experiment_id, offset=offset, limit=limit, sort=sort)
    first_in_order = offset == 0 and sort == "number"
    history = rows if first_in_order else trials(db, experiment_id)[0]
    best_at = _best_so_far(history)
    metrics = list(TRIAL_METRICS)
    metrics.insert(metrics.index("fitness") + 1, "best_so_far")
    data = [{**r, "best_so_far": best_at.get(r["number"])} for r in rows]
    return {"columns": trial_rows.row_columns(metrics, data), "data": data, "count": count}


def _best_so_far(history: Iterable[dict[str, Any]]) -> dict[int, float | None]:
    """Trial number -> the best fitness up to and including it."""
    best_at: dict[int, float | None] = {}
    best: float | None = None
    for r in sorted(history, key=lambda r: r["number"]):
        f = r.get("fitness")
        if f is not None and (best is None or f > best):
            best = f
        best_at[r["number"]] = best
    return best_at


def trials_csv(rows: Iterable[dict[str, Any]]) -> str:
    """CSV of flat trial rows, same columns as the JSON (extra fields after params)."""
    return trial_rows.trials_csv(TRIAL_METRICS, rows)


# ----------------------------------------------------------------------- actions


def cancel(db: Database, experiment_id: int) -> dict[str, Any]:
    with db.session() as s:
        exp = lookup.experiment(s, experiment_id)
        if not store.transition(
            s,
            experiment_id,
            [QUEUED, RUNNING],
            CANCELLED,
            run_token=None,
            finished_at=utcnow(),
            reason="cancelled by request",
        ):
            raise Conflict(f"experiment {experiment_id} is {exp.state}; only queued or running "
                           "experiments can be cancelled")
        return _view(s, experiment_id)


def resume(db: Database, experiment_id: int) -> dict[str, Any]:
    with db.session() as s:
        exp = lookup.experiment(s, experiment_id)
        if exp.trials_done >= exp.trials_total and exp.state in (FAILED, CANCELLED):
            # Nothing left to run: it is complete.
            ok = store.transition(
                s, experiment_id, [exp.state], COMPLETED, reason=None, finished_at=utcnow()
            )
        else:
            ok = store.transition(
                s,
                experiment_id,
                [FAILED, CANCELLED],
                QUEUED,
                failures=0,
                reason=None,
                queued_at=utcnow(),
                finished_at=None,
            )
        if not ok:
            hint = "; extend it to run more trials" if exp.state == COMPLETED else ""
            raise Conflict(
                f"experiment {experiment_id} is {exp.state}; only failed or cancelled "
                f"experiments can be resumed{hint}"
            )
        return _view(s, experiment_id)


def extend(db: Database, experiment_id: int, extra_trials: int) -> dict[str, Any]:
    problem = TRIALS.problem(extra_trials)
    if problem is not None:
        raise InvalidInput(("body", "trials"), problem)
    with db.session() as s:
        exp = lookup.experiment(s, experiment_id)
        if exp.trials_total + int(extra_trials) > TRIALS.high:
            raise InvalidInput(
                ("body", "trials"),
                f"would make {exp.trials_total + int(extra_trials)} trials; at most {TRIALS.high}",
            )
        state = exp.state
        values: dict[str, Any] = {"trials_total": Experiment.trials_total + int(extra_trials)}
        if state == COMPLETED:
            values.update(queued_at=utcnow(), finished_at=None)
            ok = store.transition(s, experiment_id, [COMPLETED], QUEUED, **values)
        else:
            ok = store.transition(s, experiment_id, [state], state, **values)
        if not ok:
            raise Conflict(f"experiment {experiment_id} changed state meanwhile; try again")
        return _view(s, experiment_id)


def gait(db: Database, experiment_id: int, media_dir: Any) -> bytes:
    """An animated GIF of the experiment's best trial, replayed without noise from the
    checkpoint before it (rendered once per best trial, then cached).

    Raises:
        NotFound: no such experiment.
        Conflict: no trial yet.
        RenderUnavailable: offscreen rendering does not work here.
    """
    from db import unpack_params
    from service import media

    with db.session(write=False) as s:
        exp = lookup.experiment(s, experiment_id)
        if exp.best_trial is None:
            raise Conflict(f"experiment {experiment_id} has no trial yet")
        trial = store.get_trial(s, experiment_id, exp.best_trial)
        spec = experiment_spec(exp)
        params = unpack_params(trial.params)
        before = exp.checkpoint_before_best
        best = exp.best_trial
    try:
        return media.gait(media_dir, experiment_id, best, spec, params, before)
    except Exception as exc:  # noqa: BLE001 - no GL, no EGL, a driver problem
        raise RenderUnavailable(f"rendering failed: {type(exc).__name__}: {exc}") from None
