"""The list endpoints' queries: the experiments' filters and sort orders, the grids'
order, and a 422 that names any query key an endpoint does not take."""

from __future__ import annotations

import typing

import httpx
import pytest

from api.app import create_app
from api.schemas import ExperimentSort
from db import store
from service.nursery import Nursery
from tests.api.test_api_endpoints import complete
from tests.service.support import ServerThread, settings_for

GRID = {
    "name": "first",
    "bodies": ["spider", "gecko"],
    "controllers": ["open_loop", "imc_vanilla"],
    "learners": ["bo", "random"],
    "runs": 2,
    "trials": 3,
    "trial_seconds": 1,
    "seed": 5,
}


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("lists")
    n = Nursery(settings_for(tmp, dispatch=False, max_grid_experiments=40))
    with ServerThread(create_app(nursery=n)) as srv, httpx.Client(
        base_url=srv.url, timeout=60
    ) as c:
        ids = []
        for name in ("first", "second", "third"):
            r = c.post("/api/v1/grids", json={**GRID, "name": name,
                                               **({} if name == "first" else {"runs": 1})})
            assert r.status_code == 201, r.text
            ids.append(r.json()["id"])
        first = c.get(f"/api/v1/grids/{ids[0]}").json()["experiment_ids"]
        for eid in first[:3]:
            complete(n, eid)
        complete(n, first[3], upto=1)  # running, one trial
        yield n, c, ids
    n.close()


def listed(c, **params):
    r = c.get("/api/v1/experiments", params=params)
    assert r.status_code == 200, r.text
    return r.json()


def test_sort_names_agree_with_the_store():
    names = typing.get_args(ExperimentSort)
    assert set(names) == {*store.EXPERIMENT_SORTS, *(f"-{s}" for s in store.EXPERIMENT_SORTS)}


def test_grids_newest_first_by_default_and_oldest_on_request(served):
    _, c, ids = served
    assert [g["id"] for g in c.get("/api/v1/grids").json()["data"]] == ids[::-1]
    assert [g["id"] for g in c.get("/api/v1/grids?order=newest").json()["data"]] == ids[::-1]
    assert [g["id"] for g in c.get("/api/v1/grids?order=oldest").json()["data"]] == ids
    page = c.get("/api/v1/grids?order=oldest&offset=1&limit=1").json()
    assert [g["id"] for g in page["data"]] == [ids[1]] and page["count"] == 3
    r = c.get("/api/v1/grids?order=sideways")
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["query", "order"]


def test_experiment_filters_combine_and_count_all_matches(served):
    _, c, ids = served
    gid = ids[0]
    everything = listed(c, grid_id=gid)
    assert everything["count"] == 2 * 2 * 2 * 2
    for key, value in [("body", "gecko"), ("controller", "imc_vanilla"), ("learner", "random")]:
        got = listed(c, grid_id=gid, **{key: value})
        assert got["count"] == 8 and {e[key] for e in got["data"]} == {value}
    both = listed(c, grid_id=gid, body="spider", controller="open_loop", learner="bo")
    assert both["count"] == 2 and {e["run"] for e in both["data"]} == {0, 1}
    assert listed(c, grid_id=gid, state="completed")["count"] == 3
    assert listed(c, grid_id=gid, state="running")["count"] == 1
    assert listed(c, body="nobody")["count"] == 0
    # paged: count is every match, data the page
    page = listed(c, grid_id=gid, learner="bo", offset=2, limit=3)
    assert page["count"] == 8 and len(page["data"]) == 3
    # a filter across grids
    assert listed(c, body="gecko", controller="open_loop")["count"] == 4 + 2 + 2


def test_experiment_sort_orders(served):
    _, c, ids = served
    gid = ids[0]
    ids_asc = [e["id"] for e in listed(c, grid_id=gid)["data"]]
    assert ids_asc == sorted(ids_asc)
    assert [e["id"] for e in listed(c, grid_id=gid, sort="-id")["data"]] == ids_asc[::-1]
    best = listed(c, grid_id=gid, sort="-best_fitness")["data"]
    values = [e["best_fitness"] for e in best]
    known = [v for v in values if v is not None]
    assert len(known) == 4 and known == sorted(known, reverse=True)
    assert values[: len(known)] == known  # no best fitness: last
    ascending = [e["best_fitness"] for e in listed(c, grid_id=gid, sort="best_fitness")["data"]]
    assert ascending[:4] == sorted(known) and all(v is None for v in ascending[4:])
    by_body = listed(c, grid_id=gid, sort="-body")["data"]
    assert [e["body"] for e in by_body] == ["spider"] * 8 + ["gecko"] * 8
    spider = [e["id"] for e in by_body[:8]]
    assert spider == sorted(spider)  # ties by id
    done = [e["trials_done"] for e in listed(c, grid_id=gid, sort="-trials_done")["data"]]
    assert done[:5] == [3, 3, 3, 1, 0]
    r = c.get("/api/v1/experiments", params={"sort": "fitness"})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["query", "sort"]


@pytest.mark.parametrize("path", [
    "/api/v1/grids",
    "/api/v1/experiments",
    "/api/v1/experiments/{eid}/trials",
    "/api/v1/bodies",
])
def test_unknown_query_keys_are_named_in_a_422(served, path):
    _, c, ids = served
    eid = c.get(f"/api/v1/grids/{ids[0]}").json()["experiment_ids"][0]
    url = path.format(eid=eid)
    assert c.get(url).status_code == 200
    r = c.get(url, params={"stat": "failed", "limit": 5, "colour": "red"})
    assert r.status_code == 422, r.text
    body = r.json()
    assert body["code"] == "validation_error"
    unknown = [d for d in body["detail"] if d["type"] == "extra_forbidden"]
    if path == "/api/v1/bodies":  # takes none: limit is unknown too
        assert [d["loc"] for d in unknown] == [["query", k] for k in ("stat", "limit", "colour")]
        assert "takes: no query parameters" in unknown[0]["msg"]
    else:
        assert [d["loc"] for d in unknown] == [["query", "stat"], ["query", "colour"]]
        assert "limit" in unknown[0]["msg"]  # the keys it does take are listed
    assert "unknown query parameter 'stat'" in unknown[0]["msg"]
    assert unknown[0]["input"] == "failed"


def test_declared_keys_still_pass(served):
    _, c, ids = served
    r = c.get("/api/v1/experiments", params={
        "grid_id": ids[0], "body": "spider", "controller": "open_loop", "learner": "bo",
        "state": "completed", "variant": "x", "sort": "-run", "offset": 0, "limit": 10,
    })
    assert r.status_code == 200 and r.json()["count"] == 0
    eid = c.get(f"/api/v1/grids/{ids[0]}").json()["experiment_ids"][0]
    r = c.get(f"/api/v1/experiments/{eid}/trials",
              params={"format": "json", "offset": 1, "limit": 1})
    assert r.status_code == 200 and [t["number"] for t in r.json()["data"]] == [2]


def test_the_document_lists_the_new_parameters_and_the_422(served):
    _, c, _ = served
    doc = c.get("/openapi.json").json()
    grids = doc["paths"]["/api/v1/grids"]["get"]
    assert "422" in grids["responses"]
    order = next(p for p in grids["parameters"] if p["name"] == "order")
    assert order["schema"]["enum"] == ["newest", "oldest"]
    exps = doc["paths"]["/api/v1/experiments"]["get"]
    names = {p["name"] for p in exps["parameters"]}
    assert {"grid_id", "body", "controller", "learner", "variant", "state", "sort"} <= names
    assert "422" in doc["paths"]["/api/v1/bodies"]["get"]["responses"]


@pytest.mark.parametrize("path", [
    "/api/v1/grids/{gid}/curves",
    "/api/v1/grids/{gid}/stats",
    "/api/v1/grids/{gid}",
    "/api/v1/compare",
    "/api/v1/evolutions",
])
def test_every_endpoint_names_an_unknown_query_key(served, path):
    _, c, ids = served
    url = path.format(gid=ids[0])
    known = {"grids": f"{ids[0]}"} if path == "/api/v1/compare" else {}
    r = c.get(url, params={**known, "bnad": "se"})
    assert r.status_code == 422, r.text
    (detail,) = r.json()["detail"]
    assert detail["loc"] == ["query", "bnad"] and detail["type"] == "extra_forbidden"
    assert "unknown query parameter 'bnad'" in detail["msg"]


def test_trials_sort_on_the_server(served):
    _, c, ids = served
    eid = c.get(f"/api/v1/grids/{ids[0]}").json()["experiment_ids"][0]
    base = f"/api/v1/experiments/{eid}/trials"
    rows = c.get(base).json()["data"]
    assert [r["number"] for r in rows] == [1, 2, 3]
    best_first = c.get(base, params={"sort": "-fitness"}).json()
    fitness = [r["fitness"] for r in best_first["data"]]
    assert fitness == sorted((r["fitness"] for r in rows), reverse=True)
    assert best_first["count"] == 3
    page = c.get(base, params={"sort": "-fitness", "offset": 1, "limit": 1}).json()["data"]
    assert [r["number"] for r in page] == [best_first["data"][1]["number"]]
    assert [r["number"] for r in c.get(base, params={"sort": "-number"}).json()["data"]] == [
        3, 2, 1]
    r = c.get(base, params={"sort": "params_0"})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["query", "sort"]


def test_trial_sort_names_agree_with_the_store():
    from api.schemas import TRIAL_SORT_NAMES, TrialSort

    assert TRIAL_SORT_NAMES == store.TRIAL_SORTS
    assert set(typing.get_args(TrialSort)) == {
        *store.TRIAL_SORTS, *(f"-{s}" for s in store.TRIAL_SORTS)}
