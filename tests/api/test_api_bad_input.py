"""Bad input refused at the API with a 422 and nothing stored; the trial rows carry how
unstable each trial's physics was. The app runs without the dispatcher (no Ray)."""

from __future__ import annotations

import time

import httpx
import pytest
from pydantic import ValidationError

from api.app import create_app
from api.schemas import BodyCreate, GridCreate
from db import TRIAL_METRICS, store
from service.nursery import Nursery
from tests.robots.test_limits import billion_laughs
from tests.service.support import ServerThread, settings_for

GRID = {"name": "g", "bodies": ["spider"], "controllers": ["open_loop"], "runs": 1,
        "trials": 2, "trial_seconds": 1, "seed": 3}


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("api-limits")
    n = Nursery(settings_for(tmp, dispatch=False))
    with ServerThread(create_app(nursery=n)) as srv, \
            httpx.Client(base_url=srv.url, timeout=60) as c:
        yield n, c
    n.close()


def counts(n: Nursery) -> tuple[int, int, int]:
    with n.db.session(write=False) as s:
        return (store.list_grids(s)[1], store.list_experiments(s)[1],
                len(store.list_custom_bodies(s)))


def test_a_billion_laughs_body_is_a_quick_small_422(served) -> None:
    n, c = served
    before = counts(n)
    t0 = time.perf_counter()
    r = c.post("/api/v1/bodies", json={"name": "lol", "yaml": billion_laughs()})
    assert time.perf_counter() - t0 < 5.0
    assert r.status_code == 422 and len(r.content) < 2000, r.text[:300]
    assert "aliases expanded" in r.text and "line " in r.text
    assert counts(n) == before
    assert c.get("/api/v1/bodies/lol").status_code == 404


@pytest.mark.parametrize("name", ["okname\n", "ok name", "-ok"])
def test_a_body_name_must_match_whole(served, name) -> None:
    n, c = served
    r = c.post("/api/v1/bodies", json={"name": name, "yaml": "core: {front: {type: hinge}}"})
    assert r.status_code == 422
    assert r.json()["detail"][0]["loc"][-1] == "name"
    with pytest.raises(ValidationError):
        BodyCreate(name=name, yaml="core: {}")


@pytest.mark.parametrize("field", ["runs", "trials", "seed", "trial_seconds",
                                   "target_direction"])
@pytest.mark.parametrize("value", [True, "2"])
def test_grid_numbers_are_strict(served, field, value) -> None:
    n, c = served
    before = counts(n)
    r = c.post("/api/v1/grids", json={**GRID, field: value})
    assert r.status_code == 422, r.text
    assert r.json()["detail"][0]["loc"][-1] == field
    assert counts(n) == before
    with pytest.raises(ValidationError):
        GridCreate(**{**GRID, field: value})


def test_grid_numbers_still_take_numbers() -> None:
    g = GridCreate(**{**GRID, "trial_seconds": 2, "target_direction": 1})
    assert (g.runs, g.trials, g.seed, g.trial_seconds) == (1, 2, 3, 2.0)


@pytest.mark.parametrize(
    ("body", "field"),
    [
        ('"controller_options": {"lr": 1e999}', "controller_options"),
        ('"learner_options": {"n_candidates": 1000000000}', "learner_options"),
        ('"servo_options": {"kp": true}', "servo_options"),
    ],
)
def test_an_option_out_of_range_is_a_422_naming_it(served, body, field) -> None:
    n, c = served
    before = counts(n)
    payload = '{"name": "g", "bodies": ["spider"], "controllers": ["open_loop"], ' + body + "}"
    r = c.post("/api/v1/grids", content=payload, headers={"content-type": "application/json"})
    assert r.status_code == 422, r.text
    assert field in r.text
    assert counts(n) == before


def test_trial_rows_carry_unstable(served) -> None:
    n, c = served
    r = c.post("/api/v1/grids", json=GRID)
    assert r.status_code == 201, r.text
    (eid,) = r.json()["experiment_ids"]
    rec = {"params": [0.5] * 18, "fitness": -2.9e-31, "d_dir": 0.0, "d_dev": 0.0,
           "checkpoint": b"c"}
    with n.db.session() as s:
        assert store.claim(s, eid, "t")
        assert store.commit_trials(s, eid, "t", [
            {**rec, "number": 1, "unstable": 0},
            {**rec, "number": 2, "unstable": 7, "fitness": None},
        ]) == ["ok", "ok"]
    rows = c.get(f"/api/v1/experiments/{eid}/trials").json()["data"]
    assert [row["unstable"] for row in rows] == [0, 7]
    assert isinstance(rows[1]["unstable"], int)
    header, *lines = c.get(f"/api/v1/experiments/{eid}/trials",
                           params={"format": "csv"}).text.splitlines()
    cols = header.split(",")
    assert cols[cols.index("saturation") + 1] == "unstable"
    assert [line.split(",")[cols.index("unstable")] for line in lines] == ["0", "7"]


def test_unstable_follows_saturation_in_the_metrics() -> None:
    # (old databases gain the column and its index: tests/db/test_db_store.py)
    assert TRIAL_METRICS[TRIAL_METRICS.index("saturation") + 1] == "unstable"
