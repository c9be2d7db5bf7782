"""The physics preset over HTTP: a bad value is a 422 naming the allowed ones (grid field
or variant) with nothing stored; a good one is stored and shown. No dispatcher (no Ray)."""

from __future__ import annotations

import httpx
import pytest

from api.app import create_app
from db import store
from service.nursery import Nursery
from tests.service.support import ServerThread, settings_for

GRID = {"name": "g", "bodies": ["spider"], "controllers": ["open_loop"], "runs": 1,
        "trials": 2, "trial_seconds": 1, "seed": 3}


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    n = Nursery(settings_for(tmp_path_factory.mktemp("api-physics"), dispatch=False))
    with ServerThread(create_app(nursery=n)) as srv, \
            httpx.Client(base_url=srv.url, timeout=60) as c:
        yield n, c
    n.close()


def _counts(n: Nursery) -> tuple[int, int]:
    with n.db.session(write=False) as s:
        return store.list_grids(s)[1], store.list_experiments(s)[1]


def test_an_unknown_grid_preset_is_a_422_naming_the_allowed_ones(served) -> None:
    n, c = served
    before = _counts(n)
    r = c.post("/api/v1/grids", json={**GRID, "physics": "warp"})
    assert r.status_code == 422, r.text
    item = r.json()["detail"][0]
    assert item["loc"][-1] == "physics"
    assert "'thesis'" in item["msg"] and "'fast'" in item["msg"]
    assert _counts(n) == before


def test_an_unknown_variant_preset_is_a_422_at_the_variant(served) -> None:
    n, c = served
    before = _counts(n)
    r = c.post("/api/v1/grids", json={**GRID, "variants": {"a": {}, "b": {"physics": 5}}})
    assert r.status_code == 422, r.text
    item = r.json()["detail"][0]
    assert item["loc"][-3:] == ["variants", "b", "physics"]
    assert "physics must be one of ('thesis', 'fast')" in item["msg"]
    assert _counts(n) == before


def test_the_preset_is_stored_and_shown(served) -> None:
    n, c = served
    r = c.post("/api/v1/grids", json={**GRID, "variants": {"t": {}, "f": {"physics": "fast"}}})
    assert r.status_code == 201, r.text
    gid = r.json()["id"]
    exps = c.get("/api/v1/experiments", params={"grid_id": gid}).json()["data"]
    assert {(e["variant"], e["physics"]) for e in exps} == {("t", "thesis"), ("f", "fast")}
    one = c.get(f"/api/v1/experiments/{exps[0]['id']}").json()
    assert one["physics"] == exps[0]["physics"]
    r = c.post("/api/v1/grids", json={**GRID, "physics": "fast"})
    assert r.status_code == 201, r.text
    assert c.get(f"/api/v1/grids/{r.json()['id']}").json()["physics"] == "fast"
