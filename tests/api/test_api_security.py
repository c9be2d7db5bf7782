"""Who may talk to the service: state changes only from its own origin and only with JSON
bodies, a Host allow-list against DNS rebinding, the bearer token (an empty one refused
at start-up, the scheme in any case). Over real HTTP, no dispatcher (no Ray)."""

from __future__ import annotations

import httpx
import pytest
from fastapi.testclient import TestClient
from pydantic import ValidationError

from api.app import create_app
from api.security import allowed_host_names, same_origin, split_host
from service.nursery import Nursery
from service.settings import Settings
from tests.service.support import ServerThread, settings_for

GRID = {"name": "g", "bodies": ["spider"], "controllers": ["open_loop"], "runs": 1,
        "trials": 2, "trial_seconds": 1, "seed": 3}
EVIL = "http://evil.example"


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    n = Nursery(settings_for(tmp_path_factory.mktemp("api-security"), dispatch=False))
    with ServerThread(create_app(nursery=n)) as srv, \
            httpx.Client(base_url=srv.url, timeout=60) as c:
        yield n, c, srv
    n.close()


@pytest.fixture(scope="module")
def experiment(served):
    _, c, _ = served
    r = c.post("/api/v1/grids", json=GRID)
    assert r.status_code == 201, r.text
    return r.json()


def state_of(c: httpx.Client, eid: int) -> str:
    return c.get(f"/api/v1/experiments/{eid}").json()["state"]


# ------------------------------------------------------------------- origins


@pytest.mark.parametrize("path", ["/api/v1/grids/{gid}/retest", "/api/v1/experiments/{eid}/cancel",
                                  "/api/v1/grids"])
@pytest.mark.parametrize("headers", [
    {"Origin": EVIL},
    {"Origin": "null"},
    {"Origin": EVIL, "Sec-Fetch-Site": "cross-site"},
    {"Sec-Fetch-Site": "cross-site"},
    {"Origin": "http://127.0.0.1:1"},  # this host, another port: another origin
    {"Origin": "https://127.0.0.1"},
])
def test_a_cross_site_state_change_is_a_403(served, experiment, path, headers):
    _, c, _ = served
    eid = experiment["experiment_ids"][0]
    url = path.format(gid=experiment["id"], eid=eid)
    r = c.post(url, json={} if "grids/" in url else GRID, headers=headers)
    assert r.status_code == 403, r.text
    assert r.json()["code"] == "cross_origin" and r.json()["detail"]
    assert state_of(c, eid) == "queued"


def test_a_cross_site_form_post_never_reaches_cancel(served, experiment):
    _, c, _ = served
    eid = experiment["experiment_ids"][0]
    url = f"/api/v1/experiments/{eid}/cancel"
    r = c.post(url, data={"x": "1"}, headers={"Origin": EVIL})
    assert r.status_code == 403
    # the same form without Origin (an old browser): not JSON, so refused all the same
    for headers in ({"content-type": "application/x-www-form-urlencoded"},
                    {"content-type": "text/plain"}, {"content-type": "multipart/form-data"}):
        r = c.post(url, content=b"x=1", headers=headers)
        assert r.status_code == 415, r.text
        assert r.json()["code"] == "unsupported_media_type"
    r = c.post(url, content=b"x=1")  # a body with no type at all
    assert r.status_code == 415
    assert state_of(c, eid) == "queued"


def test_same_origin_and_bodyless_requests_pass(served, experiment):
    _, c, srv = served
    ok = {"Origin": srv.url, "Sec-Fetch-Site": "same-origin"}
    r = c.post("/api/v1/grids", json=GRID, headers=ok)
    assert r.status_code == 201, r.text
    eid = r.json()["experiment_ids"][0]
    # a POST without a body needs no Content-Type; a JSON type with parameters is JSON
    assert c.post(f"/api/v1/experiments/{eid}/cancel", headers=ok).status_code == 200
    r = c.post(f"/api/v1/experiments/{eid}/extend", content=b'{"trials": 1}',
               headers={**ok, "content-type": "application/json; charset=utf-8"})
    assert r.status_code == 200, r.text
    # GETs are not checked for their origin (no CORS header lets another page read them)
    r = c.get("/api/v1/grids", headers={"Origin": EVIL})
    assert r.status_code == 200 and "access-control-allow-origin" not in r.headers


def test_origin_comparison():
    assert same_origin("http://127.0.0.1:8000", "http", "127.0.0.1:8000")
    assert same_origin("http://LOCALHOST", "http", "localhost:80")
    assert same_origin("https://host.example", "https", "host.example:443")
    assert same_origin("http://[::1]:8000", "http", "[::1]:8000")
    assert not same_origin("http://127.0.0.1:8001", "http", "127.0.0.1:8000")
    assert not same_origin("https://127.0.0.1:8000", "http", "127.0.0.1:8000")
    assert not same_origin("null", "http", "127.0.0.1:8000")
    assert not same_origin("http://127.0.0.1:8000/x", "http", "127.0.0.1:8000")
    assert not same_origin("http://127.0.0.1:8000", "http", None)


# ---------------------------------------------------------------------- host


@pytest.mark.parametrize("host", ["evil.example", "evil.example:8000", "127.0.0.1.evil.example",
                                  "localhost.evil.example", "[::2]:80", "127.0.0.2"])
def test_a_foreign_host_is_refused_with_a_message(served, host):
    _, c, _ = served
    for path in ("/api/v1/grids", "/health", "/", "/openapi.json"):
        r = c.get(path, headers={"Host": host})
        assert r.status_code == 421, (path, r.text)
        assert r.json()["code"] == "host_not_allowed"
        assert "NURSERY_ALLOWED_HOSTS" in r.json()["detail"]


@pytest.mark.parametrize("host", ["localhost", "LOCALHOST:8000", "127.0.0.1", "[::1]:9",
                                  "localhost."])
def test_loopback_hosts_are_served(served, host):
    _, c, _ = served
    assert c.get("/api/v1/grids", headers={"Host": host}).status_code == 200


def test_allowed_hosts_setting(tmp_path, monkeypatch):
    monkeypatch.setenv("NURSERY_ALLOWED_HOSTS", "nursery.lab.example, other.example")
    assert Settings().allowed_hosts == ["nursery.lab.example", "other.example"]
    names = allowed_host_names("0.0.0.0", Settings().allowed_hosts)
    assert {"localhost", "127.0.0.1", "[::1]", "0.0.0.0", "nursery.lab.example"} <= names
    assert allowed_host_names("::1", []) >= {"[::1]"}
    assert allowed_host_names("127.0.0.1", ["*"]) is None
    assert split_host("[::1]:8000") == ("[::1]", 8000)
    assert split_host("Example.ORG:80") == ("example.org", 80)
    assert split_host("a:b")[0] == "a:b"

    n = Nursery(settings_for(tmp_path, dispatch=False, host="nursery.lab.example",
                             allowed_hosts=["other.example"]))
    with TestClient(create_app(nursery=n)) as c:
        assert c.get("/health", headers={"Host": "nursery.lab.example:8000"}).status_code == 200
        assert c.get("/health", headers={"Host": "other.example"}).status_code == 200
        assert c.get("/health", headers={"Host": "evil.example"}).status_code == 421
    n.close()
    n = Nursery(settings_for(tmp_path / "any", dispatch=False, allowed_hosts="*"))
    with TestClient(create_app(nursery=n)) as c:
        assert c.get("/health", headers={"Host": "evil.example"}).status_code == 200
    n.close()


# --------------------------------------------------------------------- token


def test_an_empty_token_is_a_start_up_error(monkeypatch):
    for empty in ("", "  "):
        monkeypatch.setenv("NURSERY_TOKEN", empty)
        with pytest.raises(ValidationError) as info:
            Settings()
        assert "NURSERY_TOKEN is set but empty" in str(info.value)
    monkeypatch.delenv("NURSERY_TOKEN")
    assert Settings().token is None


def test_an_empty_token_stops_serve_with_one_line(monkeypatch, capsys):
    from api.cli import main

    monkeypatch.setenv("NURSERY_TOKEN", "")
    assert main(["serve"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "NURSERY_TOKEN is set but empty" in err


def test_bearer_scheme_in_any_case(tmp_path):
    n = Nursery(settings_for(tmp_path, dispatch=False, token="s3cret"))
    with ServerThread(create_app(nursery=n)) as srv, httpx.Client(base_url=srv.url) as c:
        for value in ("Bearer s3cret", "bearer s3cret", "BEARER s3cret", "Bearer  s3cret"):
            assert c.get("/api/v1/grids", headers={"Authorization": value}).status_code == 200
        for value in ("Basic s3cret", "Bearer", "Bearer s3cre", "s3cret", "Bearers3cret"):
            r = c.get("/api/v1/grids", headers={"Authorization": value})
            assert r.status_code == 401, value
            assert r.json()["code"] == "unauthorized"
        # the origin is checked with or without a token
        r = c.post("/api/v1/grids", json=GRID,
                   headers={"Authorization": "Bearer s3cret", "Origin": EVIL})
        assert r.status_code == 403
    n.close()
