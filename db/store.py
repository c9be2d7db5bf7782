"""Data access: every query and state change the service makes, as plain functions.

Every function takes an open :class:`~sqlalchemy.orm.Session` (from
``Database.session()``) and leaves committing to it. State changes are compare-and-set
(``UPDATE ... WHERE state IN (...)``): a function that changes a state returns whether
it did, so two actors can never both move one experiment.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from sqlalchemy import String, and_, bindparam, cast, delete, func, select, update
from sqlalchemy.orm import Session

from db.models import (
    COMPLETED,
    FAILED,
    QUEUED,
    RUNNING,
    TRIAL_METRICS,
    CustomBody,
    Experiment,
    Grid,
    Retest,
    ServiceLease,
    Trial,
    pack_params,
    unpack_params,
    utcnow,
)

# --------------------------------------------------------------------------- grids


def create_grid(
    session: Session,
    *,
    name: str,
    seed: int,
    spec: Mapping[str, Any],
    experiments: Sequence[Mapping[str, Any]],
) -> Grid:
    """Adds a grid and its experiments (all ``queued``) and returns the grid (ids set)."""
    now = utcnow()
    grid = Grid(name=name, seed=seed, spec=dict(spec), created_at=now)
    session.add(grid)
    session.flush()
    for e in experiments:
        session.add(Experiment(grid_id=grid.id, state=QUEUED, queued_at=now, created_at=now, **e))
    session.flush()
    return grid


def get_grid(session: Session, grid_id: int) -> Grid | None:
    return session.get(Grid, grid_id)


def list_grids(
    session: Session, *, offset: int = 0, limit: int = 100, newest_first: bool = False
) -> tuple[list[Grid], int]:
    """A page of the grids by id, oldest first (or newest first), and their count."""
    count = session.scalar(select(func.count()).select_from(Grid)) or 0
    order = Grid.id.desc() if newest_first else Grid.id
    rows = session.scalars(select(Grid).order_by(order).offset(offset).limit(limit)).all()
    return list(rows), int(count)


def grid_summary(session: Session, grid_id: int) -> dict[str, Any]:
    """State counts and trial totals of one grid: ``{states, trials_done, trials_total}``."""
    rows = session.execute(
        select(
            Experiment.state,
            func.count(),
            func.coalesce(func.sum(Experiment.trials_done), 0),
            func.coalesce(func.sum(Experiment.trials_total), 0),
        )
        .where(Experiment.grid_id == grid_id)
        .group_by(Experiment.state)
    ).all()
    states = {s: 0 for s in ("queued", "running", "completed", "failed", "cancelled")}
    done = total = 0
    for state, n, d, t in rows:
        states[state] = int(n)
        done += int(d)
        total += int(t)
    return {"states": states, "trials_done": done, "trials_total": total}


def grid_experiment_ids(session: Session, grid_id: int) -> list[int]:
    return list(
        session.scalars(
            select(Experiment.id).where(Experiment.grid_id == grid_id).order_by(Experiment.id)
        )
    )


# --------------------------------------------------------------------- experiments


def get_experiment(session: Session, experiment_id: int) -> Experiment | None:
    return session.get(Experiment, experiment_id)


#: The columns ``list_experiments`` sorts by (``-name``: descending).
EXPERIMENT_SORTS = (
    "id", "body", "controller", "learner", "variant", "run", "seed", "state",
    "trials_done", "best_fitness",
)


def _sort_order(model: Any, sort: str, names: tuple[str, ...], key: str) -> list[Any]:
    """ORDER BY of a sort name of ``names``: the column (``-`` descending), NULLs last
    either way (an experiment without a best fitness sorts after every one with it),
    then the unique column ``key`` (which alone needs no tie-break)."""
    name = sort.removeprefix("-")
    if name not in names:
        raise ValueError(f"unknown sort {sort!r}; known: {', '.join(names)}")
    col = getattr(model, name)
    ordered = col.desc() if sort.startswith("-") else col
    return [ordered] if name == key else [col.is_(None), ordered, getattr(model, key)]


def _experiment_order(sort: str) -> list[Any]:
    return _sort_order(Experiment, sort, EXPERIMENT_SORTS, "id")


def list_experiments(
    session: Session,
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
) -> tuple[list[Experiment], int]:
    """A page of the experiments matching every filter given, in ``sort`` order (a name
    of :data:`EXPERIMENT_SORTS`, ``-`` first for descending), and how many match."""
    cond = []
    if grid_id is not None:
        cond.append(Experiment.grid_id == grid_id)
    if variant is not None:
        cond.append(Experiment.variant == variant)
    if state is not None:
        cond.append(Experiment.state == state)
    if body is not None:
        cond.append(Experiment.body == body)
    if controller is not None:
        cond.append(Experiment.controller == controller)
    if learner is not None:
        cond.append(Experiment.learner == learner)
    where = and_(True, *cond)
    count = session.scalar(select(func.count()).select_from(Experiment).where(where)) or 0
    rows = session.scalars(
        select(Experiment).where(where).order_by(*_experiment_order(sort))
        .offset(offset).limit(limit)
    ).all()
    return list(rows), int(count)


def queued_experiment_ids(session: Session, limit: int) -> list[int]:
    """Queued experiments, oldest queue entry first (a resumed one keeps its place)."""
    return list(
        session.scalars(
            select(Experiment.id)
            .where(Experiment.state == QUEUED)
            .order_by(Experiment.queued_at, Experiment.id)
            .limit(limit)
        )
    )


def experiment_states(session: Session, ids: Iterable[int]) -> dict[int, tuple[str, str | None]]:
    """``{id: (state, run_token)}`` for the given experiments."""
    ids = list(ids)
    if not ids:
        return {}
    rows = session.execute(
        select(Experiment.id, Experiment.state, Experiment.run_token).where(Experiment.id.in_(ids))
    ).all()
    return {i: (s, t) for i, s, t in rows}


def transition(
    session: Session,
    experiment_id: int,
    from_states: Sequence[str],
    to_state: str,
    **values: Any,
) -> bool:
    """Compare-and-set of an experiment's state; returns whether the row changed."""
    res = session.execute(
        update(Experiment)
        .where(Experiment.id == experiment_id, Experiment.state.in_(list(from_states)))
        .values(state=to_state, **values)
        .execution_options(synchronize_session=False)
    )
    return res.rowcount == 1


def requeue_running(session: Session) -> list[int]:
    """Puts every ``running`` experiment back in the queue (service start-up)."""
    ids = list(session.scalars(select(Experiment.id).where(Experiment.state == RUNNING)))
    if ids:
        session.execute(
            update(Experiment)
            .where(Experiment.id.in_(ids), Experiment.state == RUNNING)
            .values(state=QUEUED, run_token=None)
            .execution_options(synchronize_session=False)
        )
    return ids


def claim(session: Session, experiment_id: int, token: str) -> bool:
    """``queued -> running`` under a fresh launch token."""
    return transition(
        session,
        experiment_id,
        [QUEUED],
        RUNNING,
        run_token=token,
        launches=Experiment.launches + 1,
        started_at=utcnow(),
    )


def record_worker(
    session: Session,
    experiment_id: int,
    token: str,
    *,
    node: str | None,
    pid: int | None,
    provenance: Mapping[str, Any] | None = None,
) -> bool:
    """Notes where the current launch runs, and merges the worker's provenance."""
    exp = session.get(Experiment, experiment_id)
    if exp is None or exp.run_token != token or exp.state != RUNNING:
        return False
    exp.worker_node = node
    exp.worker_pid = pid
    if provenance:
        prov = dict(exp.provenance or {})
        prov.update(provenance)
        nodes = list(prov.get("nodes", []))
        if node and node not in nodes:
            nodes.append(node)
        prov["nodes"] = nodes
        exp.provenance = prov
    return True


def _owned_run(experiment_id: int, token: str):
    """The row of a running experiment as launched with ``token`` (stale launches miss)."""
    return (
        Experiment.id == experiment_id,
        Experiment.run_token == token,
        Experiment.state == RUNNING,
    )


def finish_stream(session: Session, experiment_id: int, token: str) -> str | None:
    """A launch's stream ended normally: ``completed``, or back to ``queued`` if extended.

    Returns the new state, or None if the launch was stale.
    """
    exp_done = select(Experiment.trials_done, Experiment.trials_total).where(
        *_owned_run(experiment_id, token)
    )
    row = session.execute(exp_done).first()
    if row is None:
        return None
    done, total = row
    now = utcnow()
    if done >= total:
        values: dict[str, Any] = {"finished_at": now, "reason": None}
        new = COMPLETED
    else:
        values = {"queued_at": now}
        new = QUEUED
    res = session.execute(
        update(Experiment)
        .where(*_owned_run(experiment_id, token))
        .values(state=new, run_token=None, **values)
        .execution_options(synchronize_session=False)
    )
    return new if res.rowcount == 1 else None


def fail_or_retry(
    session: Session, experiment_id: int, token: str, reason: str, *, max_retries: int
) -> str | None:
    """A launch died: back to ``queued`` while retries remain, else ``failed``.

    Returns the new state, or None if the launch was stale (cancelled meanwhile).
    """
    exp = session.execute(
        select(Experiment.failures).where(*_owned_run(experiment_id, token))
    ).first()
    if exp is None:
        return None
    failures = int(exp[0]) + 1
    now = utcnow()
    if failures <= max_retries:
        new, values = QUEUED, {"queued_at": now, "reason": f"retry {failures}: {reason}"}
    else:
        new, values = FAILED, {"finished_at": now, "reason": reason}
    res = session.execute(
        update(Experiment)
        .where(*_owned_run(experiment_id, token))
        .values(state=new, run_token=None, failures=failures, **values)
        .execution_options(synchronize_session=False)
    )
    return new if res.rowcount == 1 else None


def running_launches(session: Session) -> dict[int, str | None]:
    """``{id: run_token}`` of every ``running`` experiment."""
    rows = session.execute(
        select(Experiment.id, Experiment.run_token).where(Experiment.state == RUNNING)
    ).all()
    return {int(i): t for i, t in rows}


def requeue_launch(session: Session, experiment_id: int, token: str | None, reason: str) -> bool:
    """The launch ``token`` is gone without an outcome of its own (a lost message, a
    dead stream, a lost cluster): back to ``queued``, to resume from the last committed
    trial. Not counted as a failure. Returns False if the launch was stale."""
    cond = [Experiment.id == experiment_id, Experiment.state == RUNNING]
    cond.append(Experiment.run_token.is_(None) if token is None else Experiment.run_token == token)
    res = session.execute(
        update(Experiment)
        .where(*cond)
        .values(state=QUEUED, run_token=None, queued_at=utcnow(), reason=reason)
        .execution_options(synchronize_session=False)
    )
    return res.rowcount == 1


# ---------------------------------------------------------------- the service lease

LEASE_ID = 1
_LEASE_COLUMNS = ("holder", "host", "pid", "started_at", "heartbeat_at")


def get_lease(session: Session) -> dict[str, Any] | None:
    """The lease row as a dict (``holder, host, pid, started_at, heartbeat_at``), or None."""
    cols = [getattr(ServiceLease, k) for k in _LEASE_COLUMNS]
    row = session.execute(select(*cols).where(ServiceLease.id == LEASE_ID)).first()
    return None if row is None else dict(zip(_LEASE_COLUMNS, row, strict=True))


def insert_lease(session: Session, *, holder: str, host: str, pid: int, now: Any) -> None:
    """Takes the free lease (no row). Raises ``IntegrityError`` (at flush or commit) if
    another process inserted it first."""
    session.execute(
        ServiceLease.__table__.insert().values(
            id=LEASE_ID, holder=holder, host=host, pid=pid, started_at=now, heartbeat_at=now
        )
    )


def replace_lease(
    session: Session,
    *,
    old_holder: str,
    old_heartbeat: Any,
    holder: str,
    host: str,
    pid: int,
    now: Any,
) -> bool:
    """Takes over the lease as read (compare-and-set on its holder and heartbeat)."""
    res = session.execute(
        update(ServiceLease)
        .where(
            ServiceLease.id == LEASE_ID,
            ServiceLease.holder == old_holder,
            ServiceLease.heartbeat_at == old_heartbeat,
        )
        .values(holder=holder, host=host, pid=pid, started_at=now, heartbeat_at=now)
        .execution_options(synchronize_session=False)
    )
    return res.rowcount == 1


def renew_lease(session: Session, holder: str, now: Any) -> bool:
    """The holder's heartbeat; False if the lease is no longer ``holder``'s."""
    res = session.execute(
        update(ServiceLease)
        .where(ServiceLease.id == LEASE_ID, ServiceLease.holder == holder)
        .values(heartbeat_at=now)
        .execution_options(synchronize_session=False)
    )
    return res.rowcount == 1


def release_lease(session: Session, holder: str) -> bool:
    """Gives the lease up (deletes the row if ``holder`` still holds it)."""
    res = session.execute(
        delete(ServiceLease)
        .where(ServiceLease.id == LEASE_ID, ServiceLease.holder == holder)
        .execution_options(synchronize_session=False)
    )
    return res.rowcount == 1


# -------------------------------------------------------------------------- trials

_COMMIT_OK = "ok"
_COMMIT_DUPLICATE = "duplicate"
_COMMIT_STALE = "stale"
_COMMIT_GAP = "gap"
_UNCHANGED = object()


def _finite_or_none(x: Any) -> float | None:
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


_SELECT_COUNTERS = select(
    Experiment.state,
    Experiment.run_token,
    Experiment.trials_done,
    Experiment.best_fitness,
    Experiment.best_trial,
).where(Experiment.id == bindparam("eid"))

_UPDATE_BASE = update(Experiment.__table__).where(
    Experiment.__table__.c.id == bindparam("eid"),
    Experiment.__table__.c.state == RUNNING,
    Experiment.__table__.c.run_token == bindparam("tok"),
    Experiment.__table__.c.trials_done == bindparam("done0"),
)
_UPDATE_VALUES = {
    "trials_done": bindparam("n"),
    "best_fitness": bindparam("bf"),
    "best_trial": bindparam("bn"),
    "checkpoint_last": bindparam("ck"),
}
_UPDATE_KEEP_BEFORE_BEST = _UPDATE_BASE.values(**_UPDATE_VALUES)
# SET expressions see the row's old values: the checkpoint stored before this batch.
_UPDATE_BEFORE_BEST_FROM_LAST = _UPDATE_BASE.values(
    **_UPDATE_VALUES, checkpoint_before_best=Experiment.__table__.c.checkpoint_last
)
_UPDATE_BEFORE_BEST_GIVEN = _UPDATE_BASE.values(
    **_UPDATE_VALUES, checkpoint_before_best=bindparam("bb")
)
_INSERT_TRIAL = Trial.__table__.insert()


def commit_trial(
    session: Session, experiment_id: int, token: str, record: Mapping[str, Any]
) -> str:
    """Stores one trial record of the launch ``token``; see :func:`commit_trials`.

    Returns:
        ``"ok"``, ``"duplicate"`` (number already stored), ``"gap"`` (a number skipped)
        or ``"stale"`` (not running under this token).
    """
    return commit_trials(session, experiment_id, token, [record])[0]


def commit_trials(
    session: Session, experiment_id: int, token: str, records: Sequence[Mapping[str, Any]]
) -> list[str]:
    """Stores consecutive trial records of one launch in one compare-and-set.

    The experiment's row moves only if it is ``running`` under ``token`` and still has
    the ``trials_done`` read here; records must continue it without a gap (a number
    already stored is a duplicate and skipped). The newest checkpoint replaces the
    previous one, and the checkpoint taken before the best trial is kept as
    ``checkpoint_before_best`` (what the noise retest replays from). One UPDATE and one
    multi-row INSERT however many records: the write path of the dispatcher.

    Args:
        records: in order; each has ``number``, ``params`` (floats), ``fitness``, the
            other metrics of :data:`db.models.TRIAL_METRICS`, optional ``checkpoint``
            (bytes) and any further scalar fields (kept in ``extra``).

    Returns:
        One status per record: ``"ok"``, ``"duplicate"``, ``"gap"`` or ``"stale"``.
    """
    conn = session.connection()  # Core statements, built once: this is the hot path
    row = conn.execute(_SELECT_COUNTERS, {"eid": experiment_id}).first()
    if row is None or row[0] != RUNNING or row[1] != token:
        return [_COMMIT_STALE] * len(records)
    done0 = int(row[2])
    best_f, best_n = row[3], row[4]
    statuses: list[str] = []
    accepted: list[Mapping[str, Any]] = []
    expected = done0 + 1
    for rec in records:
        n = int(rec["number"])
        if n < expected:
            statuses.append(_COMMIT_DUPLICATE)
        elif n > expected or (statuses and statuses[-1] == _COMMIT_GAP):
            statuses.append(_COMMIT_GAP)
        else:
            statuses.append(_COMMIT_OK)
            accepted.append(rec)
            expected += 1
    if not accepted:
        return statuses
    before_best: Any = _UNCHANGED
    for i, rec in enumerate(accepted):
        f = _finite_or_none(rec.get("fitness"))
        if f is not None and (best_f is None or f > best_f):
            best_f, best_n = f, int(rec["number"])
            # The state this trial started from: the stored newest checkpoint, or the
            # checkpoint of the record before it in this batch.
            before_best = (
                Experiment.checkpoint_last if i == 0 else accepted[i - 1].get("checkpoint")
            )
    params = {
        "eid": experiment_id,
        "tok": token,
        "done0": done0,
        "n": int(accepted[-1]["number"]),
        "bf": best_f,
        "bn": best_n,
        "ck": accepted[-1].get("checkpoint"),
    }
    if before_best is _UNCHANGED:
        stmt = _UPDATE_KEEP_BEFORE_BEST
    elif before_best is Experiment.checkpoint_last:
        stmt = _UPDATE_BEFORE_BEST_FROM_LAST
    else:
        stmt = _UPDATE_BEFORE_BEST_GIVEN
        params["bb"] = before_best
    res = conn.execute(stmt, params)
    if res.rowcount != 1:  # moved meanwhile (another writer): nothing stored
        return [_COMMIT_STALE] * len(records)
    known = set(TRIAL_METRICS) | {"number", "params", "checkpoint", "kind"}
    rows = []
    for rec in accepted:
        r = {k: _finite_or_none(rec.get(k)) for k in TRIAL_METRICS}
        extra = {
            k: v
            for k, v in rec.items()
            if k not in known and (v is None or isinstance(v, (int, float, str, bool)))
        }
        r.update(
            experiment_id=experiment_id,
            number=int(rec["number"]),
            params=pack_params(rec.get("params") or ()),
            extra=extra or None,
        )
        rows.append(r)
    conn.execute(_INSERT_TRIAL, rows)
    return statuses


TRIAL_SORTS = ("number", *TRIAL_METRICS)
"""The orders of an experiment's trials: a column, ``-`` first for descending."""


def trial_rows(
    session: Session, experiment_id: int, *, offset: int = 0, limit: int | None = None,
    sort: str = "number",
) -> list[dict[str, Any]]:
    """Trials of one experiment in ``sort`` order (trial number by default), as flat
    dicts (``params`` as a float list)."""
    cols = [Trial.number, Trial.params, *(getattr(Trial, k) for k in TRIAL_METRICS), Trial.extra]
    q = (select(*cols).where(Trial.experiment_id == experiment_id)
         .order_by(*_sort_order(Trial, sort, TRIAL_SORTS, "number")))
    if offset:
        q = q.offset(offset)
    if limit is not None:
        q = q.limit(limit)
    out = []
    for row in session.execute(q):
        d = {"number": row.number}
        for k in TRIAL_METRICS:
            d[k] = getattr(row, k)
        if row.extra:
            d.update(row.extra)
        d["params"] = unpack_params(row.params)
        out.append(d)
    return out


def trial_history(session: Session, experiment_id: int) -> list[tuple[list[float], float | None]]:
    """``(params, fitness)`` of every stored trial, in order: what a resume feeds back."""
    rows = session.execute(
        select(Trial.params, Trial.fitness)
        .where(Trial.experiment_id == experiment_id)
        .order_by(Trial.number)
    ).all()
    return [(unpack_params(p), f) for p, f in rows]


def trial_numbers(session: Session, experiment_id: int) -> list[int]:
    return list(
        session.scalars(
            select(Trial.number).where(Trial.experiment_id == experiment_id).order_by(Trial.number)
        )
    )


def grid_fitness_rows(
    session: Session, grid_id: int, *, tracking_error: bool = False
) -> list[tuple[Any, ...]]:
    """``(experiment_id, number, fitness)`` of every trial of a grid, ordered, with the
    trial's ``tracking_error`` as a fourth value when asked for.

    Without it the query is served from the covering index ``ix_trials_curve`` (the
    input of learning curves); with it each row is also read from the table.
    """
    columns = [Trial.experiment_id, Trial.number, Trial.fitness]
    if tracking_error:
        columns.append(Trial.tracking_error)
    # An IN over the grid's experiment ids lets SQLite walk the covering index in order
    # (no temporary B-tree for the ORDER BY, as a JOIN needs).
    q = (
        select(*columns)
        .where(
            Trial.experiment_id.in_(select(Experiment.id).where(Experiment.grid_id == grid_id))
        )
        .order_by(Trial.experiment_id, Trial.number)
    )
    return [tuple(r) for r in session.execute(q)]


def grid_unstable_trials(session: Session, grid_id: int) -> list[tuple[int, int, int]]:
    """``(experiment_id, number, unstable)`` of the grid's trials whose physics MuJoCo
    warned about (served by the partial index ``ix_trials_unstable``)."""
    q = (
        select(Trial.experiment_id, Trial.number, Trial.unstable)
        .where(
            Trial.experiment_id.in_(select(Experiment.id).where(Experiment.grid_id == grid_id)),
            Trial.unstable > 0,
        )
        .order_by(Trial.experiment_id, Trial.number)
    )
    return [tuple(r) for r in session.execute(q)]


def grid_best_so_far(session: Session, grid_id: int) -> dict[int, list[float | None]]:
    """Best-so-far fitness per experiment of a grid, trial 1..n: ``{experiment_id: curve}``."""
    curves: dict[int, list[float | None]] = {}
    best: dict[int, float | None] = {}
    for eid, _n, f in grid_fitness_rows(session, grid_id):
        cur = best.get(eid)
        if f is not None and (cur is None or f > cur):
            cur = f
        best[eid] = cur
        curves.setdefault(eid, []).append(cur)
    return curves


# ------------------------------------------------------------------ trial exports

#: The experiment columns a tidy export repeats on each trial row, and what it needs to
#: name the parameters (``body_yaml``).
EXPORT_EXPERIMENT_COLUMNS = (
    "id",
    "grid_id",
    "body",
    "body_yaml",
    "controller",
    "learner",
    "variant",
    "run",
    "seed",
    "servo",
)


def existing_grid_ids(session: Session, grid_ids: Iterable[int]) -> set[int]:
    """Which of ``grid_ids`` are stored."""
    ids = list(grid_ids)
    if not ids:
        return set()
    return set(session.scalars(select(Grid.id).where(Grid.id.in_(ids))))


def export_experiments(session: Session, grid_id: int) -> list[tuple[Any, ...]]:
    """The experiments of a grid by id, as tuples of :data:`EXPORT_EXPERIMENT_COLUMNS`
    (no checkpoints or provenance are read)."""
    cols = [getattr(Experiment, k) for k in EXPORT_EXPERIMENT_COLUMNS]
    q = select(*cols).where(Experiment.grid_id == grid_id).order_by(Experiment.id)
    return [tuple(r) for r in session.execute(q)]


def _grid_trials(grid_ids: Sequence[int]) -> Any:
    return Trial.experiment_id.in_(select(Experiment.id).where(Experiment.grid_id.in_(grid_ids)))


def grid_trial_counts(session: Session, grid_ids: Sequence[int]) -> dict[int, int]:
    """``{experiment_id: stored trials}`` over the experiments of the grids (those with
    at least one trial; served from the trials' primary key)."""
    q = (
        select(Trial.experiment_id, func.count())
        .where(_grid_trials(list(grid_ids)))
        .group_by(Trial.experiment_id)
    )
    return {int(e): int(n) for e, n in session.execute(q)}


def grid_trial_extras(
    session: Session, grid_ids: Sequence[int], *, chunk: int = 1000
) -> Iterable[dict[str, Any]]:
    """The non-empty ``extra`` mappings of the grids' trials, read in chunks of
    ``chunk`` rows (trials without extra fields, stored as SQL or JSON null, are
    skipped by the query)."""
    q = (
        select(Trial.extra)
        .where(
            _grid_trials(list(grid_ids)),
            Trial.extra.is_not(None),
            cast(Trial.extra, String) != "null",
        )
        .execution_options(yield_per=chunk)
    )
    for extra in session.scalars(q):
        if extra:
            yield extra


def trial_export_page(
    session: Session,
    experiment_id: int,
    *,
    after: int = 0,
    offset: int = 0,
    limit: int = 5000,
) -> list[tuple[Any, ...]]:
    """One keyset page of an experiment's trials: those numbered above ``after`` (then
    skipping ``offset`` of them), in number order, at most ``limit``. Each row is
    ``(number, params blob, *TRIAL_METRICS, extra)``; the primary key serves it."""
    cols = [Trial.number, Trial.params, *(getattr(Trial, k) for k in TRIAL_METRICS), Trial.extra]
    q = (
        select(*cols)
        .where(Trial.experiment_id == experiment_id, Trial.number > after)
        .order_by(Trial.number)
        .limit(limit)
    )
    if offset:
        q = q.offset(offset)
    return [tuple(r) for r in session.execute(q)]


def first_trial_params(session: Session, experiment_id: int) -> list[float] | None:
    """The parameters of an experiment's first stored trial (None without trials)."""
    blob = session.scalars(
        select(Trial.params)
        .where(Trial.experiment_id == experiment_id)
        .order_by(Trial.number)
        .limit(1)
    ).first()
    return None if blob is None else unpack_params(blob)


# -------------------------------------------------------------------------- bodies


def add_body(
    session: Session,
    *,
    name: str,
    yaml_text: str,
    hinge_count: int | None = None,
    mjcf_sha256: str | None = None,
) -> CustomBody:
    body = CustomBody(
        name=name, yaml_text=yaml_text, hinge_count=hinge_count, mjcf_sha256=mjcf_sha256
    )
    session.add(body)
    session.flush()
    return body


def get_body(session: Session, name: str) -> CustomBody | None:
    return session.get(CustomBody, name)


def list_custom_bodies(session: Session) -> list[CustomBody]:
    return list(session.scalars(select(CustomBody).order_by(CustomBody.name)))


def body_usage(session: Session, name: str) -> tuple[int, list[int]]:
    """How many experiments run the body named ``name``, and their grids' ids (sorted):
    what keeps a custom body from being deleted."""
    rows = session.execute(
        select(Experiment.grid_id, func.count()).where(Experiment.body == name)
        .group_by(Experiment.grid_id).order_by(Experiment.grid_id)
    ).all()
    return sum(int(n) for _, n in rows), [int(g) for g, _ in rows]


def delete_body(session: Session, name: str) -> bool:
    """Removes a custom body; False when none has that name."""
    body = session.get(CustomBody, name)
    if body is None:
        return False
    session.delete(body)
    session.flush()
    return True


# ------------------------------------------------------------------------- retests

#: Stored sigmas this close are one sigma: they are floats that came through JSON, and a
#: retest is asked for again by the number it was shown as.
SIGMA_TOLERANCE = 1e-12


def add_retest(session: Session, **values: Any) -> Retest:
    r = Retest(**values)
    session.add(r)
    session.flush()
    return r


def _near(sigma: float) -> Any:
    return Retest.noise_sigma.between(sigma - SIGMA_TOLERANCE, sigma + SIGMA_TOLERANCE)


def _of_grid(q: Any, grid_id: int) -> Any:
    return q.join(Experiment, Experiment.id == Retest.experiment_id).where(
        Experiment.grid_id == grid_id
    )


def list_retests(
    session: Session,
    *,
    experiment_ids: Iterable[int] | None = None,
    grid_id: int | None = None,
    sigma: float | None = None,
) -> list[Retest]:
    """Retest rows by experiment and repeat (a row from before repeats counts as 0);
    ``sigma`` keeps those within :data:`SIGMA_TOLERANCE` of it."""
    q = select(Retest).order_by(
        Retest.experiment_id, func.coalesce(Retest.repeat, 0), Retest.id
    )
    if experiment_ids is not None:
        q = q.where(Retest.experiment_id.in_(list(experiment_ids)))
    if grid_id is not None:
        q = _of_grid(q, grid_id)
    if sigma is not None:
        q = q.where(_near(sigma))
    return list(session.scalars(q))


def retest_sigmas(session: Session, grid_id: int) -> list[float]:
    """The distinct noise sigmas a grid's retests used, ascending (near ones merged)."""
    q = _of_grid(select(Retest.noise_sigma).distinct(), grid_id).order_by(Retest.noise_sigma)
    out: list[float] = []
    for value in session.scalars(q):
        if not out or value - out[-1] > SIGMA_TOLERANCE:
            out.append(float(value))
    return out


def newest_retest_sigma(session: Session, grid_id: int) -> float | None:
    """The sigma of the grid's most recently stored retest row: the one a reader who
    names no sigma most likely wants to see."""
    q = _of_grid(select(Retest.noise_sigma), grid_id).order_by(
        Retest.created_at.desc(), Retest.id.desc()
    )
    value = session.scalars(q.limit(1)).first()
    return None if value is None else float(value)


def replace_retests(
    session: Session,
    *,
    experiment_ids: Iterable[int],
    sigma: float,
    rows: Iterable[Mapping[str, Any]],
) -> int:
    """Deletes these experiments' retests at ``sigma`` (every repeat) and adds ``rows``,
    in the caller's transaction: a retest run again replaces the old one whole, so a
    sigma never mixes repeats of two runs. Returns how many rows were added."""
    ids = list(experiment_ids)
    if ids:
        session.execute(delete(Retest).where(Retest.experiment_id.in_(ids), _near(sigma)))
    added = [Retest(**r) for r in rows]
    session.add_all(added)
    session.flush()
    return len(added)
