"""``/api/v1/bodies`` over real HTTP: builtin and custom bodies described alike, names
refused when taken (409), and the deletion of custom bodies no experiment uses."""

from __future__ import annotations

import hashlib

import httpx
import pytest

from api.app import create_app
from db import store
from service.nursery import Nursery
from tests.service.support import ServerThread, settings_for

#: Two modules (the core and one hinge): one weight of the CPG.
TINY = "name: tiny\ndescription: one hinge on the core\ncore:\n  front:\n    type: hinge\n"
TWO = "core:\n  left: {type: hinge}\n  right: {type: hinge}\n"
FACTS = {"name", "builtin", "description", "modules", "hinges", "neighbour_pair_count",
         "weight_count", "mass", "yaml", "mjcf_sha256", "parameter_names"}


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("bodies")
    n = Nursery(settings_for(tmp, dispatch=False))
    with ServerThread(create_app(nursery=n)) as srv, \
            httpx.Client(base_url=srv.url, timeout=60) as c:
        yield n, c
    n.close()


@pytest.fixture(scope="module")
def client(served) -> httpx.Client:
    return served[1]


def experiment_of(n: Nursery, body: str) -> int:
    """Stores a grid with one queued experiment of ``body``; returns the grid's id."""
    row = {"body": body, "controller": "open_loop", "learner": "bo", "run": 0, "seed": 1,
           "trials_total": 2, "trial_seconds": 1.0}
    with n.db.session() as s:
        return store.create_grid(s, name="uses", seed=1, spec={}, experiments=[row]).id


def add(c: httpx.Client, name: str, yaml: str) -> httpx.Response:
    return c.post("/api/v1/bodies", json={"name": name, "yaml": yaml})


def test_custom_and_builtin_bodies_have_the_same_facts(client) -> None:
    assert add(client, "tiny", TINY).status_code == 201
    listed = {b["name"]: b for b in client.get("/api/v1/bodies").json()["data"]}
    assert set(listed["tiny"]) == set(listed["spider"]) >= FACTS
    tiny = listed["tiny"]
    assert (tiny["builtin"], tiny["modules"], tiny["hinges"], tiny["weight_count"]) == \
        (False, 2, 1, 1)
    assert tiny["description"] == "one hinge on the core" and tiny["yaml"] == TINY
    spider = listed["spider"]
    assert (spider["builtin"], spider["hinges"], spider["neighbour_pair_count"],
            spider["weight_count"]) == (True, 8, 10, 18)
    assert "spider" in spider["yaml"] and spider["mass"] == pytest.approx(1.042)
    assert len(spider["parameter_names"]) == 18
    # one body alone: the listing's facts and the settled bounding box
    for name in ("tiny", "spider"):
        one = client.get(f"/api/v1/bodies/{name}").json()
        assert {k: one[k] for k in listed[name]} == listed[name]
        assert len(one["bounding_box"]["size"]) == 3


def test_the_mjcf_hash_is_the_hash_of_the_bodys_mjcf(client) -> None:
    from robots.body import load_body
    from robots.mjcf import build_mjcf

    got = client.get("/api/v1/bodies/gecko").json()["mjcf_sha256"]
    assert got == hashlib.sha256(build_mjcf(load_body("gecko")).encode()).hexdigest()


def test_a_taken_name_is_409_with_a_message(client) -> None:
    assert add(client, "taken", TWO).status_code == 201
    r = add(client, "taken", TWO)
    assert r.status_code == 409 and "taken" in r.json()["detail"]
    r = add(client, "snake", TWO)
    assert r.status_code == 409 and "builtin" in r.json()["detail"]
    assert client.get("/api/v1/bodies/taken").json()["yaml"] == TWO


def test_delete_an_unused_custom_body(client) -> None:
    assert add(client, "gone", TWO).status_code == 201
    r = client.delete("/api/v1/bodies/gone")
    assert r.status_code == 204 and r.content == b""
    assert client.get("/api/v1/bodies/gone").status_code == 404
    assert "gone" not in [b["name"] for b in client.get("/api/v1/bodies").json()["data"]]
    assert add(client, "gone", TINY).status_code == 201  # the name is free again


def test_delete_refuses_a_body_experiments_use(served) -> None:
    n, client = served
    assert add(client, "used", TWO).status_code == 201
    grid = experiment_of(n, "used")
    r = client.delete("/api/v1/bodies/used")
    assert r.status_code == 409
    assert r.json()["detail"].startswith("body 'used' is used by 1 experiment (grid ")
    assert f"grid {grid})" in r.json()["detail"]
    assert client.get("/api/v1/bodies/used").status_code == 200


def test_delete_unknown_is_404_and_builtin_is_refused(client) -> None:
    r = client.delete("/api/v1/bodies/nobody")
    assert r.status_code == 404 and "nobody" in r.json()["detail"]
    r = client.delete("/api/v1/bodies/spider")
    assert r.status_code == 409 and "builtin" in r.json()["detail"]
    assert client.get("/api/v1/bodies/spider").status_code == 200
