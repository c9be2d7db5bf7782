"""The tidy export endpoints: ``/grids/{id}/trials`` and ``/compare/trials`` in CSV,
Parquet and JSON; 404 and 422 cases; JSON paging; parameter names of an experiment."""

from __future__ import annotations

import csv
import io

import pandas as pd
import pytest
from fastapi.testclient import TestClient

from api.app import create_app
from db import TRIAL_METRICS, store
from robots.body import load_body
from service import exports, grids
from service.nursery import Nursery
from tests.service.support import settings_for

API = "/api/v1"


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    """Two grids (gecko x 2 runs; spider with variants a, b), 4 trials an experiment."""
    n = Nursery(settings_for(tmp_path_factory.mktemp("exports"), dispatch=False))
    common = dict(controllers=["open_loop"], trials=4, trial_seconds=1.0, seed=3)
    g1, ids1 = grids.create_grid(n.db, n.settings, name="a", bodies=["gecko"], runs=2, **common)
    g2, ids2 = grids.create_grid(n.db, n.settings, name="b", bodies=["spider"], runs=1,
                                 variants={"a": {}, "b": {}}, **common)
    for eid in ids1 + ids2:
        with n.db.session() as s:
            k = len(load_body(store.get_experiment(s, eid).body).parameter_names)
            assert store.claim(s, eid, "t")
            recs = [{"number": t, "params": [(eid + t + i) / 100 for i in range(k)],
                     "fitness": eid + t / 10} for t in range(1, 5)]
            assert set(store.commit_trials(s, eid, "t", recs)) == {"ok"}
    with TestClient(create_app(nursery=n)) as client:
        yield client, (g1, ids1), (g2, ids2)
    n.close()


def loc_of(r):
    return [tuple(d["loc"]) for d in r.json()["detail"]]


def test_grid_csv_streams_one_row_per_trial(setup):
    c, (g1, ids1), _ = setup
    r = c.get(f"{API}/grids/{g1}/trials", params={"format": "csv"})
    assert r.status_code == 200, r.text
    assert r.headers["content-type"].startswith("text/csv")
    assert r.headers["content-disposition"] == f'attachment; filename="grid-{g1}-trials.csv"'
    rows = list(csv.DictReader(io.StringIO(r.text)))
    assert len(rows) == 2 * 4
    assert [(int(x["experiment_id"]), int(x["number"])) for x in rows] == [
        (e, t) for e in ids1 for t in range(1, 5)]
    header = r.text.splitlines()[0].split(",")
    assert header[:10] == ["grid_id", "experiment_id", "body", "controller", "learner",
                           "variant", "run", "seed", "servo", "number"]
    assert header[10:10 + len(TRIAL_METRICS)] == list(TRIAL_METRICS)
    assert header[10 + len(TRIAL_METRICS):] == load_body("gecko").parameter_names
    assert {x["variant"] for x in rows} == {""}


def test_grid_parquet_equals_the_json_pages(setup):
    c, _, (g2, ids2) = setup
    r = c.get(f"{API}/grids/{g2}/trials", params={"format": "parquet"})
    assert r.status_code == 200, r.text
    assert r.headers["content-type"] == "application/vnd.apache.parquet"
    assert r.headers["content-disposition"] == f'attachment; filename="grid-{g2}-trials.parquet"'
    df = pd.read_parquet(io.BytesIO(r.content))
    page = c.get(f"{API}/grids/{g2}/trials").json()  # JSON by default
    assert page["count"] == len(page["data"]) == len(df) == 8
    assert list(df.columns) == page["columns"]
    assert sorted(set(df.variant)) == ["a", "b"]
    want = pd.DataFrame(page["data"], columns=page["columns"]).astype(df.dtypes.to_dict())
    pd.testing.assert_frame_equal(df, want, check_dtype=False)


def test_the_stream_comes_in_chunks(setup, monkeypatch):
    c, (g1, _), _ = setup
    monkeypatch.setattr(exports, "CHUNK_ROWS", 3)
    with c.stream("GET", f"{API}/grids/{g1}/trials", params={"format": "csv"}) as r:
        assert r.status_code == 200
        chunks = [ch for ch in r.iter_bytes() if ch]
    assert len(chunks) >= 3 and b"".join(chunks).count(b"\n") == 1 + 8


def test_json_paging(setup):
    c, (g1, _), _ = setup
    whole = c.get(f"{API}/grids/{g1}/trials", params={"limit": 10_000}).json()
    assert whole["count"] == 8 and len(whole["data"]) == 8
    got = []
    for offset in range(0, 8, 3):
        page = c.get(f"{API}/grids/{g1}/trials", params={"offset": offset, "limit": 3}).json()
        assert page["count"] == 8 and page["columns"] == whole["columns"]
        got += page["data"]
    assert got == whole["data"]
    assert c.get(f"{API}/grids/{g1}/trials", params={"offset": 50}).json()["data"] == []


@pytest.mark.parametrize(("params", "field"), [
    ({"format": "xlsx"}, "format"),
    ({"limit": 10_001}, "limit"),
    ({"limit": 0}, "limit"),
    ({"offset": -1}, "offset"),
])
def test_bad_query_is_422_naming_the_field(setup, params, field):
    c, (g1, _), _ = setup
    r = c.get(f"{API}/grids/{g1}/trials", params=params)
    assert r.status_code == 422 and loc_of(r) == [("query", field)]


@pytest.mark.parametrize("fmt", ["json", "csv", "parquet"])
def test_missing_grid_is_404_in_every_format(setup, fmt):
    c, _, _ = setup
    r = c.get(f"{API}/grids/999/trials", params={"format": fmt})
    assert r.status_code == 404 and r.json() == {"detail": "no grid 999", "code": "not_found"}
    r = c.get(f"{API}/compare/trials", params={"grids": "1,999", "format": fmt})
    assert r.status_code == 404 and r.json() == {"detail": "no grid 999", "code": "not_found"}


def test_compare_unions_the_grids(setup):
    c, (g1, _), (g2, _) = setup
    r = c.get(f"{API}/compare/trials", params={"grids": f"{g2},{g1}", "format": "csv"})
    assert r.status_code == 200, r.text
    assert r.headers["content-disposition"] == (
        f'attachment; filename="grids-{g2}-{g1}-trials.csv"')
    df = pd.read_csv(io.StringIO(r.text))
    assert list(df.grid_id) == [g2] * 8 + [g1] * 8
    spider, gecko = load_body("spider").parameter_names, load_body("gecko").parameter_names
    assert list(df.columns[10 + len(TRIAL_METRICS):]) == spider + [
        nm for nm in gecko if nm not in spider]
    only_spider = [nm for nm in spider if nm not in gecko]
    assert df[df.body == "gecko"][only_spider].isna().all().all()
    page = c.get(f"{API}/compare/trials", params={"grids": f"{g2},{g1}", "limit": 5,
                                                    "offset": 6}).json()
    assert page["count"] == 16 and [r[0] for r in page["data"]] == [g2] * 2 + [g1] * 3
    pq = c.get(f"{API}/compare/trials", params={"grids": f"{g2},{g1}", "format": "parquet"})
    pd.testing.assert_frame_equal(pd.read_parquet(io.BytesIO(pq.content)), df,
                                  check_dtype=False)


@pytest.mark.parametrize(("grids_param", "words"), [
    ("", "1 to 20"), ("1,x", "'x'"), ("1,1", "given twice"), ("0", "'0'"),
    (",".join(map(str, range(1, 22))), "at most 20"),
])
def test_compare_bad_grid_list_is_422_naming_grids(setup, grids_param, words):
    c, _, _ = setup
    r = c.get(f"{API}/compare/trials", params={"grids": grids_param})
    assert r.status_code == 422 and loc_of(r) == [("query", "grids")]
    assert words in r.json()["detail"][0]["msg"]
    r = c.get(f"{API}/compare/trials")
    assert r.status_code == 422 and loc_of(r) == [("query", "grids")]


def test_experiment_endpoint_names_its_parameters_but_the_listing_does_not(setup):
    c, (_, ids1), (_, ids2) = setup
    assert c.get(f"{API}/experiments/{ids1[0]}").json()["parameter_names"] == (
        load_body("gecko").parameter_names)
    assert c.get(f"{API}/experiments/{ids2[0]}").json()["parameter_names"] == (
        load_body("spider").parameter_names)
    listing = c.get(f"{API}/experiments").json()["data"]
    assert listing and all(e["parameter_names"] == [] for e in listing)
