"""Tidy trial exports: columns, one row per trial, named parameters, several grids,
variants, CSV = Parquet = JSON, non-finite values, chunking."""

from __future__ import annotations

import csv
import io
import math

import pandas as pd
import pyarrow.parquet as pq
import pytest

from db import TRIAL_METRICS, store
from robots.body import builtin_body_names, load_body, parse_body_yaml
from service import catalog, exports, grids
from service.errors import InvalidInput, NotFound
from service.experiments import get_experiment
from service.nursery import Nursery
from tests.service.support import FakeLauncher, settings_for

FIXED = ["grid_id", "experiment_id", "body", "controller", "learner", "variant", "run", "seed",
         "servo", "number"]
TINY = "name: tiny\ncore:\n  front:\n    type: hinge\n    rotation: 0\n"


@pytest.fixture
def nursery(tmp_path):
    n = Nursery(settings_for(tmp_path, max_grid_experiments=20), launcher=FakeLauncher())
    yield n
    n.close()


def make_grid(n, **kw):
    args = dict(name="g", bodies=["gecko"], controllers=["open_loop"], runs=1, trials=3,
                trial_seconds=1.0, seed=5)
    args.update(kw)
    return grids.create_grid(n.db, n.settings, **args)


def record(number, params, **kw):
    r = {"number": number, "params": list(params), "fitness": float(number), "d_dir": 0.5,
         "d_dev": 0.25, "end_x": 1.0, "end_y": -1.0, "path_length": 2.0,
         "tracking_error": 0.125, "prediction_error": None, "saturation": 0.0,
         "wall_physics": 0.01, "wall_controller": 0.02, "wall_learner": 0.03}
    r.update(kw)
    return r


def store_trials(n, eid, records):
    with n.db.session() as s:
        assert store.claim(s, eid, "tok")
        assert set(store.commit_trials(s, eid, "tok", records)) == {"ok"}


def weights(n_params, number, eid):
    return [round((eid * 1000 + number * 37 + i) % 997 / 997, 6) for i in range(n_params)]


def fill(n, ids, trials=3):
    """Stores ``trials`` trials of known params in every experiment of ``ids``."""
    for eid in ids:
        exp = get_experiment(n.db, eid)
        k = len(exp["parameter_names"])
        store_trials(n, eid, [record(t, weights(k, t, eid)) for t in range(1, trials + 1)])


def read_csv(n, ids):
    return pd.read_csv(io.BytesIO(b"".join(exports.iter_csv(n.db, ids))),
                       dtype={"body": str, "variant": str})


def read_parquet(n, ids):
    return pd.read_parquet(io.BytesIO(b"".join(exports.iter_parquet(n.db, ids))))


# ------------------------------------------------------------------ parameter names


@pytest.mark.parametrize("name", builtin_body_names())
def test_parameter_names_are_the_flat_order_of_the_cpg_weights(name):
    body = load_body(name)
    names = body.parameter_names
    assert len(names) == body.weight_count == len(set(names))
    k = body.hinge_count
    assert names[:k] == [f"w_osc[{h.path}]" for h in body.hinges]
    for j, (a, b) in enumerate(body.neighbour_pairs):
        assert names[k + j] == f"w_pair[{body.hinges[a].path}|{body.hinges[b].path}]"


def test_parameter_names_of_a_one_hinge_body():
    assert parse_body_yaml(TINY).parameter_names == ["w_osc[core.front]"]


def test_the_experiment_names_its_parameters_builtin_and_custom(nursery):
    with nursery.db.session() as s:
        catalog.add_body(s, "tiny", TINY)
    _, ids = make_grid(nursery, bodies=["spider", "tiny"])
    spider, tiny = (get_experiment(nursery.db, i) for i in ids)
    assert spider["parameter_names"] == load_body("spider").parameter_names
    assert tiny["parameter_names"] == ["w_osc[core.front]"]
    # the tiny body's one hinge sits where the spider's first does: one shared column
    cols = exports.export_columns(nursery.db, [spider["grid_id"]])
    assert cols[len(FIXED) + len(TRIAL_METRICS):] == load_body("spider").parameter_names


# ------------------------------------------------------------------------- columns


def test_columns_exactly_as_documented(nursery):
    gid, ids = make_grid(nursery)
    fill(nursery, ids)
    cols = exports.export_columns(nursery.db, [gid])
    assert cols == [*FIXED, *TRIAL_METRICS, *load_body("gecko").parameter_names]
    assert list(read_csv(nursery, [gid]).columns) == cols
    assert list(read_parquet(nursery, [gid]).columns) == cols
    assert exports.json_page(nursery.db, [gid])["columns"] == cols


def test_one_row_per_trial_in_order_with_the_experiments_factors(nursery):
    gid, ids = make_grid(nursery, controllers=["open_loop", "imc_vanilla"], runs=2)
    fill(nursery, ids)
    df = read_csv(nursery, [gid])
    assert len(df) == 4 * 3
    assert list(zip(df.experiment_id, df.number, strict=True)) == [
        (e, t) for e in ids for t in (1, 2, 3)]
    for eid in ids:
        exp = get_experiment(nursery.db, eid)
        rows = df[df.experiment_id == eid]
        assert set(rows.grid_id) == {gid}
        assert set(rows.body) == {"gecko"} and set(rows.controller) == {exp["controller"]}
        assert set(rows.learner) == {"bo"} and set(rows.run) == {exp["run"]}
        assert set(rows.seed) == {exp["seed"]} and set(rows.servo) == {"position"}
        assert rows.variant.isna().all()  # a grid without variants
        assert list(rows.fitness) == [1.0, 2.0, 3.0]


def test_a_trials_known_params_land_in_their_named_columns(nursery):
    gid, (eid,) = make_grid(nursery)
    names = load_body("gecko").parameter_names
    params = [0.1 + i / 100 + 1e-13 for i in range(len(names))]  # needs every digit
    store_trials(nursery, eid, [record(1, params)])
    page = exports.json_page(nursery.db, [gid])
    row = dict(zip(page["columns"], page["data"][0], strict=True))
    assert [row[nm] for nm in names] == params
    csv_row = next(csv.DictReader(io.StringIO(b"".join(exports.iter_csv(nursery.db, [gid]))
                                              .decode())))
    assert [float(csv_row[nm]) for nm in names] == params
    pq_row = read_parquet(nursery, [gid]).iloc[0]
    assert [pq_row[nm] for nm in names] == params


def test_several_grids_union_their_parameter_columns_missing_where_a_body_has_none(nursery):
    g1, ids1 = make_grid(nursery, bodies=["gecko"])
    g2, ids2 = make_grid(nursery, bodies=["spider", "gecko"])
    fill(nursery, ids1 + ids2, trials=2)
    gecko, spider = load_body("gecko").parameter_names, load_body("spider").parameter_names
    union = gecko + [nm for nm in spider if nm not in gecko]
    cols = exports.export_columns(nursery.db, [g2, g1])
    assert cols[len(FIXED) + len(TRIAL_METRICS):] == spider + [
        nm for nm in gecko if nm not in spider]
    assert exports.export_columns(nursery.db, [g1, g2])[-len(union):] == union
    df = read_csv(nursery, [g1, g2])
    assert list(df.grid_id) == [g1] * 2 + [g2] * 4  # grids in the order asked for
    spider_rows = df[df.body == "spider"]
    only_gecko = [nm for nm in gecko if nm not in spider]
    assert only_gecko and spider_rows[only_gecko].isna().all().all()
    assert spider_rows[spider].notna().all().all()
    sid = ids2[0]
    assert list(spider_rows[spider].iloc[1]) == weights(len(spider), 2, sid)
    gecko_rows = df[df.body == "gecko"]
    assert gecko_rows[[nm for nm in spider if nm not in gecko]].isna().all().all()


def test_variant_column_filled_for_a_grid_with_variants(nursery):
    gid, ids = make_grid(nursery, variants={"a": {}, "b": {"learner_options": {"beta": 4.0}}})
    fill(nursery, ids, trials=1)
    df = read_csv(nursery, [gid])
    assert sorted(df.variant) == ["a", "b"]
    assert list(read_parquet(nursery, [gid]).variant) == list(df.variant)
    page = exports.json_page(nursery.db, [gid])
    assert [r[page["columns"].index("variant")] for r in page["data"]] == list(df.variant)


def test_parquet_read_back_equals_the_csv_read_back(nursery):
    g1, ids1 = make_grid(nursery, bodies=["gecko", "snake"], runs=2)
    g2, ids2 = make_grid(nursery, variants={"a": {}, "b": {}})
    fill(nursery, ids1 + ids2)
    from_csv, from_pq = read_csv(nursery, [g1, g2]), read_parquet(nursery, [g1, g2])
    assert len(from_csv) == 4 * 3 + 2 * 3
    pd.testing.assert_frame_equal(from_csv, from_pq, check_dtype=False)


def test_non_finite_values_are_missing_in_every_format(nursery):
    gid, (eid,) = make_grid(nursery)
    k = len(load_body("gecko").parameter_names)
    params = [math.nan, math.inf, -math.inf] + [0.5] * (k - 3)
    store_trials(nursery, eid, [record(1, params, fitness=math.nan, d_dir=math.inf,
                                       noise=math.nan, note="x")])
    text = b"".join(exports.iter_csv(nursery.db, [gid])).decode()
    header, row = list(csv.reader(io.StringIO(text)))
    cell = dict(zip(header, row, strict=True))
    names = load_body("gecko").parameter_names
    assert [cell[nm] for nm in names[:3]] == ["", "", ""] and cell[names[3]] == "0.5"
    assert cell["fitness"] == cell["d_dir"] == cell["noise"] == cell["prediction_error"] == ""
    assert "nan" not in text.lower() and "inf" not in text.lower()
    page = exports.json_page(nursery.db, [gid])
    jrow = dict(zip(page["columns"], page["data"][0], strict=True))
    assert [jrow[nm] for nm in names[:3]] == [None, None, None]
    assert jrow["fitness"] is None and jrow["noise"] is None and jrow["note"] == "x"
    table = pq.read_table(io.BytesIO(b"".join(exports.iter_parquet(nursery.db, [gid]))))
    for nm in (*names[:3], "fitness", "d_dir", "noise"):
        assert table.column(nm).null_count == 1, nm


def test_extra_fields_are_typed_columns_after_the_metrics(nursery):
    gid, (eid,) = make_grid(nursery)
    k = len(load_body("gecko").parameter_names)
    store_trials(nursery, eid, [
        record(1, [0.5] * k, steps=10, ok=True, gain=1, seed="clash"),
        record(2, [0.5] * k, steps=11, ok=False, gain=2.5),
        record(3, [0.5] * k),
    ])
    plan = exports.plan_export(nursery.db, [gid])
    start = len(FIXED) + len(TRIAL_METRICS)
    assert plan.columns[start:start + 4] == ("gain", "ok", "extra_seed", "steps")
    assert dict(zip(plan.extra_keys, plan.extra_types, strict=True)) == {
        "gain": "float", "ok": "bool", "seed": "string", "steps": "int"}
    table = pq.read_table(io.BytesIO(b"".join(exports.iter_parquet(nursery.db, plan))))
    assert table.column("steps").to_pylist() == [10, 11, None]
    assert table.column("ok").to_pylist() == [True, False, None]
    assert table.column("gain").to_pylist() == [1.0, 2.5, None]
    assert table.column("extra_seed").to_pylist() == ["clash", None, None]
    assert table.column("seed").to_pylist() == [get_experiment(nursery.db, eid)["seed"]] * 3


# ------------------------------------------------------------------ paging, chunks


def test_json_pages_are_slices_of_the_whole_export(nursery):
    gid, ids = make_grid(nursery, controllers=["open_loop", "imc_vanilla"], runs=2)
    fill(nursery, ids, trials=5)
    whole = exports.json_page(nursery.db, [gid], offset=0, limit=1000)
    assert whole["count"] == len(whole["data"]) == 20
    for offset, limit in [(0, 1), (3, 4), (4, 6), (5, 5), (17, 10), (20, 5), (99, 3)]:
        page = exports.json_page(nursery.db, [gid], offset=offset, limit=limit)
        assert page["count"] == 20
        assert page["data"] == whole["data"][offset:offset + limit], (offset, limit)


def test_small_chunks_give_the_same_bytes_and_one_row_group_a_chunk(nursery, monkeypatch):
    gid, ids = make_grid(nursery, runs=2)
    fill(nursery, ids, trials=5)
    csv_whole = b"".join(exports.iter_csv(nursery.db, [gid]))
    pq_whole = read_parquet(nursery, [gid])
    monkeypatch.setattr(exports, "CHUNK_ROWS", 3)
    chunks = list(exports.iter_csv(nursery.db, [gid]))
    assert b"".join(chunks) == csv_whole
    assert len(chunks) == 1 + 4  # the header, then 10 rows in chunks of 3
    data = b"".join(exports.iter_parquet(nursery.db, [gid]))
    assert pq.ParquetFile(io.BytesIO(data)).metadata.num_row_groups == 4
    pd.testing.assert_frame_equal(pd.read_parquet(io.BytesIO(data)), pq_whole)


def test_an_empty_grid_has_a_header_and_no_rows(nursery):
    gid, _ = make_grid(nursery)
    assert read_csv(nursery, [gid]).empty
    assert read_parquet(nursery, [gid]).empty
    assert exports.json_page(nursery.db, [gid])["data"] == []


# --------------------------------------------------------------------------- errors


def test_a_missing_grid_is_not_found_before_the_first_chunk(nursery):
    gid, _ = make_grid(nursery)
    for call in (exports.iter_csv, exports.iter_parquet, exports.json_page,
                 exports.export_columns):
        with pytest.raises(NotFound, match="^no grid 999$"):
            call(nursery.db, [gid, 999])


@pytest.mark.parametrize(("text", "words"), [
    ("", "1 to 20"), ("1,,2", "'' is not"), ("0", "'0' is not"), ("-1", "'-1'"),
    ("a", "'a'"), ("1.5", "'1.5'"), ("3,3", "grid 3 is given twice"),
    (",".join(map(str, range(1, 22))), "at most 20"),
])
def test_bad_grid_lists_name_the_field(text, words):
    with pytest.raises(InvalidInput, match=words) as exc:
        exports.parse_grid_ids(text)
    assert exc.value.loc == ("query", "grids")


def test_good_grid_lists():
    assert exports.parse_grid_ids("4, 1") == [4, 1]
    assert exports.parse_grid_ids(",".join(map(str, range(1, 21)))) == list(range(1, 21))
