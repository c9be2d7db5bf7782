"""Tidy exports of trials: one row per trial of one grid or of several grids, streamed as
CSV or Parquet, or read as JSON pages.

Columns, in this order (:attr:`ExportPlan.columns`):

1. ``grid_id, experiment_id, body, controller, learner, variant, run, seed, servo,
   number`` (:data:`FIXED_COLUMNS`): the trial's experiment and its number. ``variant``
   is missing (CSV empty, JSON and Parquet null) in grids without variants.
2. The metrics of :data:`db.models.TRIAL_METRICS`, in that order.
3. The extra fields workers reported (``Trial.extra``), one column per key, sorted by
   name. The keys are decided before the first row by one pass over the grids' trials
   that carry extra fields (those without are skipped by the query); a key that would
   repeat a column above is exported as ``extra_<key>``. Their Parquet type is the
   values' common type: bool, int64, float64 (ints and floats mixed), else string. A
   trial stored after the export began with a key not seen then loses that field.
4. The learned parameters, one column per name of ``Body.parameter_names``
   (``w_osc[<hinge path>]`` for each hinge, then ``w_pair[<path a>|<path b>]`` for each
   neighbour pair): the union over the bodies of the grids, in order of first
   appearance (grids in the order asked for, experiments by id). A body without one of
   these parameters leaves it missing. The values are the learner's parameters in
   [0, 1] (the CPG weight is ``2 p - 1``). An experiment whose body can no longer be
   built gets ``params_<i>`` columns, as many as its first trial has.

Rows come grid by grid (in the order asked for), experiment by experiment (by id),
trial by trial (by number). Every non-finite float (NaN, inf) is missing: an empty CSV
cell, a JSON ``null``, a Parquet null.

Memory stays flat whatever the grid's size: trials are read in keyset pages of
:data:`CHUNK_ROWS` per experiment (the trials' primary key serves them), each in its own
short read session, and each chunk of rows is written out (one CSV chunk, one Parquet
row group) before the next one is read.
"""

from __future__ import annotations

import csv
import functools
import io
import json
import math
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

from db import TRIAL_METRICS, Database, store, unpack_params
from service.bodies import body_from
from service.errors import InvalidInput, NotFound

FIXED_COLUMNS = (
    "grid_id",
    "experiment_id",
    "body",
    "controller",
    "learner",
    "variant",
    "run",
    "seed",
    "servo",
    "number",
)
#: Rows per read from the database, per CSV chunk and per Parquet row group.
CHUNK_ROWS = 5000
#: The most grids one export may cover.
MAX_GRIDS = 20
#: JSON pages: default and largest ``limit``.
PAGE_DEFAULT = 1000
PAGE_MAX = 10_000

_STRING_FIXED = ("body", "controller", "learner", "variant", "servo")


# ------------------------------------------------------------------ parameter names


@functools.lru_cache(maxsize=256)
def _body_parameter_names(body: str, body_yaml: str | None) -> tuple[str, ...] | None:
    try:
        return tuple(body_from(body, body_yaml).parameter_names)
    except Exception:  # noqa: BLE001 - a body that no longer builds: no names
        return None


def parameter_names(body: str, body_yaml: str | None = None) -> list[str]:
    """The parameter names of an experiment's body (``Body.parameter_names``): a builtin
    body by name, a custom one from its stored YAML; empty if it cannot be built."""
    return list(_body_parameter_names(body, body_yaml) or ())


# --------------------------------------------------------------------------- plan


@dataclass(frozen=True)
class _Experiment:
    id: int
    #: The values of FIXED_COLUMNS but ``number``.
    values: tuple[Any, ...]
    #: Position among the parameter columns of the experiment's parameter i.
    slots: tuple[int, ...]
    #: Trials stored when the export was planned.
    count: int


@dataclass(frozen=True)
class ExportPlan:
    """What an export writes, decided before its first row (see the module's text)."""

    grid_ids: tuple[int, ...]
    columns: tuple[str, ...]
    #: The ``Trial.extra`` key of each extra column, and its type
    #: (``bool`` | ``int`` | ``float`` | ``string``).
    extra_keys: tuple[str, ...]
    extra_types: tuple[str, ...]
    parameter_names: tuple[str, ...]
    experiments: tuple[_Experiment, ...]

    @property
    def count(self) -> int:
        """Rows (trials) stored when the export was planned."""
        return sum(e.count for e in self.experiments)


def parse_grid_ids(text: str | None) -> list[int]:
    """``"1,4"`` -> ``[1, 4]``: 1..20 distinct positive integers, comma-separated.

    Raises:
        InvalidInput: at ``("query", "grids")``, saying what is wrong.
    """
    loc = ("query", "grids")
    parts = [p.strip() for p in (text or "").split(",")]
    if not any(parts):
        raise InvalidInput(loc, "give 1 to 20 grid ids, comma-separated, e.g. grids=1,4")
    ids: list[int] = []
    for p in parts:
        if not (p.isascii() and p.isdigit()) or int(p) < 1:
            raise InvalidInput(loc, f"{p!r} is not a positive integer grid id")
        if int(p) in ids:
            raise InvalidInput(loc, f"grid {int(p)} is given twice")
        ids.append(int(p))
    if len(ids) > MAX_GRIDS:
        raise InvalidInput(loc, f"{len(ids)} grids; at most {MAX_GRIDS} at once")
    return ids


def _extra_type(kinds: set[type]) -> str:
    if kinds <= {bool}:
        return "bool"
    if kinds <= {int}:
        return "int"
    if kinds <= {int, float}:
        return "float"
    return "string"


def plan_export(db: Database, grid_ids: Sequence[int]) -> ExportPlan:
    """The columns and experiments of an export of ``grid_ids`` (in that order).

    Raises:
        NotFound: ``no grid N`` for each id that is not stored.
    """
    ids = [int(g) for g in grid_ids]
    with db.session(write=False) as s:
        present = store.existing_grid_ids(s, ids)
        missing = [g for g in ids if g not in present]
        if missing:
            raise NotFound("; ".join(f"no grid {g}" for g in missing))
        rows = [r for g in ids for r in store.export_experiments(s, g)]
        counts = store.grid_trial_counts(s, ids)
        kinds: dict[str, set[type]] = {}
        for extra in store.grid_trial_extras(s, ids):
            for k, v in extra.items():
                if v is not None:
                    kinds.setdefault(k, set()).add(type(v))
                else:
                    kinds.setdefault(k, set())
        names_of: list[tuple[str, ...]] = []
        for eid, _g, body, body_yaml, *_ in rows:
            names = _body_parameter_names(body, body_yaml)
            if names is None:
                first = store.first_trial_params(s, eid) or []
                names = tuple(f"params_{i}" for i in range(len(first)))
            names_of.append(names)

    param_index: dict[str, int] = {}
    for names in names_of:
        for n in names:
            param_index.setdefault(n, len(param_index))
    taken = set(FIXED_COLUMNS) | set(TRIAL_METRICS) | set(param_index)
    extra_keys = sorted(kinds)
    extra_columns = []
    for k in extra_keys:
        col = k
        while col in taken:
            col = f"extra_{col}"
        taken.add(col)
        extra_columns.append(col)
    experiments = tuple(
        _Experiment(
            id=eid,
            values=(g, eid, body, controller, learner, variant, run, seed, servo or "position"),
            slots=tuple(param_index[n] for n in names),
            count=counts.get(eid, 0),
        )
        for (eid, g, body, _y, controller, learner, variant, run, seed, servo), names in zip(
            rows, names_of, strict=True
        )
    )
    return ExportPlan(
        grid_ids=tuple(ids),
        columns=(*FIXED_COLUMNS, *TRIAL_METRICS, *extra_columns, *param_index),
        extra_keys=tuple(extra_keys),
        extra_types=tuple(_extra_type(kinds[k]) for k in extra_keys),
        parameter_names=tuple(param_index),
        experiments=experiments,
    )


def export_columns(db: Database, grid_ids: Sequence[int]) -> list[str]:
    """The columns of an export of ``grid_ids``, in order."""
    return list(plan_export(db, grid_ids).columns)


def _plan(db: Database, grids: Sequence[int] | ExportPlan) -> ExportPlan:
    return grids if isinstance(grids, ExportPlan) else plan_export(db, grids)


# --------------------------------------------------------------------------- rows


def _finite(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def _pages(
    db: Database, plan: ExportPlan, *, offset: int = 0, limit: int | None = None
) -> Iterator[list[list[Any]]]:
    """Pages of rows (lists in ``plan.columns`` order, non-finite floats as None),
    from row ``offset`` on, at most ``limit`` rows in all."""
    n_params = len(plan.parameter_names)
    keys = plan.extra_keys
    left = limit
    skip = offset
    for e in plan.experiments:
        if skip and skip >= e.count:
            skip -= e.count
            continue
        after = 0
        while left is None or left > 0:
            size = CHUNK_ROWS if left is None else min(CHUNK_ROWS, left)
            with db.session(write=False) as s:
                got = store.trial_export_page(s, e.id, after=after, offset=skip, limit=size)
            skip = 0
            if not got:
                break
            page = []
            for number, blob, *rest in got:
                extra = rest[-1] or {}
                params: list[Any] = [None] * n_params
                for slot, p in zip(e.slots, unpack_params(blob), strict=False):
                    params[slot] = p if math.isfinite(p) else None
                page.append([
                    *e.values,
                    number,
                    *(_finite(v) for v in rest[:-1]),
                    *(_finite(extra.get(k)) for k in keys),
                    *params,
                ])
            after = got[-1][0]
            if left is not None:
                left -= len(page)
            yield page
            if len(got) < size:
                break
        if left is not None and left <= 0:
            return


def _chunks(pages: Iterable[list[list[Any]]]) -> Iterator[list[list[Any]]]:
    """The same rows, re-cut into lists of :data:`CHUNK_ROWS` (the last one shorter)."""
    size = CHUNK_ROWS
    buf: list[list[Any]] = []
    for page in pages:
        buf.extend(page)
        while len(buf) >= size:
            yield buf[:size]
            del buf[:size]
    if buf:
        yield buf


# ---------------------------------------------------------------------------- CSV


def iter_csv(db: Database, grids: Sequence[int] | ExportPlan) -> Iterator[bytes]:
    """The export as UTF-8 CSV chunks: the header, then up to :data:`CHUNK_ROWS` rows a
    chunk. Missing values are empty cells; floats are written shortest-exact.

    Raises:
        NotFound: at the call (not at the first chunk) when a grid is not stored.
    """
    plan = _plan(db, grids)
    return _csv_chunks(db, plan)


def _csv_chunks(db: Database, plan: ExportPlan) -> Iterator[bytes]:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(plan.columns)
    yield buf.getvalue().encode()
    for rows in _chunks(_pages(db, plan)):
        buf.seek(0)
        buf.truncate()
        writer.writerows(rows)  # None is written as an empty cell
        yield buf.getvalue().encode()


# ------------------------------------------------------------------------ Parquet


class _Sink:
    """A write-only file that hands out what was written since it was last drained
    (its position keeps counting: Parquet records offsets)."""

    def __init__(self) -> None:
        self._parts: list[bytes] = []
        self._pos = 0
        self.closed = False

    def write(self, data: Any) -> int:
        b = bytes(data)
        self._parts.append(b)
        self._pos += len(b)
        return len(b)

    def tell(self) -> int:
        return self._pos

    def flush(self) -> None:
        pass

    def close(self) -> None:
        self.closed = True

    def writable(self) -> bool:
        return True

    def drain(self) -> bytes:
        out = b"".join(self._parts)
        self._parts.clear()
        return out


def _arrow_schema(plan: ExportPlan) -> Any:
    import pyarrow as pa

    extra = {"bool": pa.bool_(), "int": pa.int64(), "float": pa.float64(), "string": pa.string()}
    fields = [pa.field(c, pa.string() if c in _STRING_FIXED else pa.int64())
              for c in FIXED_COLUMNS]
    fields += [pa.field(m, pa.float64()) for m in TRIAL_METRICS]
    n_fixed = len(FIXED_COLUMNS) + len(TRIAL_METRICS)
    for col, t in zip(plan.columns[n_fixed:], plan.extra_types, strict=False):
        fields.append(pa.field(col, extra[t]))
    fields += [pa.field(n, pa.float64()) for n in plan.parameter_names]
    return pa.schema(fields)


def _as_string(v: Any) -> str | None:
    if v is None or isinstance(v, str):
        return v
    return json.dumps(v)


def _as_int(v: Any) -> int | None:
    return v if isinstance(v, int) and not isinstance(v, bool) else None


def _as_float(v: Any) -> float | None:
    return float(v) if isinstance(v, int | float) and not isinstance(v, bool) else None


def _as_bool(v: Any) -> bool | None:
    return v if isinstance(v, bool) else None


#: How an extra field's values become its Parquet type; a value of another type (from a
#: trial stored after the export was planned) is null.
_EXTRA_CASTS = {"string": _as_string, "int": _as_int, "float": _as_float, "bool": _as_bool}


def iter_parquet(db: Database, grids: Sequence[int] | ExportPlan) -> Iterator[bytes]:
    """The export as a Parquet file, in chunks: one row group of up to
    :data:`CHUNK_ROWS` rows a chunk, then the footer.

    Raises:
        NotFound: at the call (not at the first chunk) when a grid is not stored.
    """
    plan = _plan(db, grids)
    return _parquet_chunks(db, plan)


def _parquet_chunks(db: Database, plan: ExportPlan) -> Iterator[bytes]:
    import pyarrow as pa
    import pyarrow.parquet as pq

    schema = _arrow_schema(plan)
    n_fixed = len(FIXED_COLUMNS) + len(TRIAL_METRICS)
    casts = [(n_fixed + i, _EXTRA_CASTS[t]) for i, t in enumerate(plan.extra_types)]
    sink = _Sink()
    writer = pq.ParquetWriter(pa.PythonFile(sink, mode="w"), schema)
    try:
        for rows in _chunks(_pages(db, plan)):
            columns = [list(c) for c in zip(*rows, strict=True)]
            for i, cast in casts:
                columns[i] = [cast(v) for v in columns[i]]
            arrays = [pa.array(c, type=f.type) for c, f in zip(columns, schema, strict=True)]
            writer.write_batch(pa.RecordBatch.from_arrays(arrays, schema=schema))
            yield sink.drain()
    finally:
        writer.close()
    yield sink.drain()


# --------------------------------------------------------------------------- JSON


def json_page(
    db: Database,
    grids: Sequence[int] | ExportPlan,
    offset: int = 0,
    limit: int = PAGE_DEFAULT,
) -> dict[str, Any]:
    """Rows ``offset .. offset + limit - 1`` of the export:
    ``{"columns": [...], "data": [[row values in column order], ...], "count": rows}``,
    missing values as None (JSON null); ``count`` is every row of the export.

    Raises:
        NotFound: a grid is not stored.
    """
    plan = _plan(db, grids)
    data = [row for page in _pages(db, plan, offset=offset, limit=limit) for row in page]
    return {"columns": list(plan.columns), "data": data, "count": plan.count}
