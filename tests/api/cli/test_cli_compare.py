"""``nursery compare`` and ``GET /api/v1/compare`` against a real service: a BO grid
against a random-search grid, on two bodies, run on local Ray."""

from __future__ import annotations

import json

import httpx
import pytest

from api.cli import main
from tests.service.support import ServerThread, ensure_ray, settings_for, wait_for

BASE = {"bodies": ["spider", "gecko"], "controllers": ["open_loop"], "runs": 2,
        "trials": 4, "trial_seconds": 1, "seed": 11,
        # n_init 2 of 4 trials: BO really models and proposes twice
        "learner_options": {"n_init": 2}}


@pytest.fixture(scope="module")
def two_grids(tmp_path_factory):
    from api.app import create_app

    ensure_ray()
    app = create_app(settings_for(tmp_path_factory.mktemp("compare")))
    with ServerThread(app) as server, httpx.Client(base_url=server.url, timeout=60) as c:
        ids = []
        for learner in ("bo", "random"):
            r = c.post("/api/v1/grids", json={**BASE, "name": learner, "learners": [learner]})
            assert r.status_code == 201, r.text
            assert r.json()["warnings"] == []
            ids.append(r.json()["id"])
        for gid in ids:
            wait_for(lambda gid=gid: c.get(f"/api/v1/grids/{gid}").json()["states"]
                     ["completed"] == 4, 240, 0.25)
        short = c.post("/api/v1/grids", json={**BASE, "name": "short", "trials": 3}).json()["id"]
        yield server, ids, short


def test_compare_over_rest(two_grids):
    server, (bo, rnd), short = two_grids
    with httpx.Client(base_url=server.url, timeout=60) as c:
        got = c.get("/api/v1/compare", params={"grids": f"{bo},{rnd}"}).json()
        assert [g["learners"] for g in got["grids"]] == [["bo"], ["random"]]
        conditions = {(x["learner"], x["variant"]) for x in got["stats"]["groups"]}
        assert conditions == {("bo", f"g{bo}"), ("random", f"g{rnd}")}
        (grouped,) = got["stats"]["grouped"]
        assert grouped["bodies"] == ["spider", "gecko"]
        assert grouped["t_test"]["status"] == "ok"
        assert len(got["curves"]["curves"]) == 4
        # the random grid's first two trials (its Latin hypercube) equal BO's: same seeds
        bo_exps = c.get("/api/v1/experiments", params={"grid_id": bo}).json()["data"]
        rnd_exps = c.get("/api/v1/experiments", params={"grid_id": rnd}).json()["data"]
        assert [e["seed"] for e in bo_exps] == [e["seed"] for e in rnd_exps]

        r = c.get("/api/v1/compare", params={"grids": f"{bo},{short}"})
        assert r.status_code == 422
        assert r.json()["detail"][0]["loc"] == ["query", "truncate"]
        r = c.get("/api/v1/compare", params={"grids": f"{bo},9999"})
        assert r.status_code == 404 and "no grid 9999" in r.text
        r = c.get("/api/v1/compare", params={"grids": f"{bo},x"})
        assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["query", "grids"]
        r = c.get("/api/v1/compare", params={"grids": f"{bo},{rnd}", "bodies": "snake"})
        assert r.status_code == 422 and "'snake' is not in grid" in r.text


def test_compare_cli_prints_curves_and_stats(two_grids, capsys):
    server, (bo, rnd), short = two_grids
    assert main(["compare", str(bo), str(rnd), "--url", server.url]) == 0
    out = capsys.readouterr().out
    assert f"g{bo}" in out and f"g{rnd}" in out
    assert "Mean best-so-far fitness at trial t:" in out and "t=4" in out
    assert "Over bodies (paired t-test on per-body means):" in out
    assert f"open_loop/bo/g{bo}" in out and f"open_loop/random/g{rnd}" in out
    assert main(["compare", str(bo), str(rnd), "-f", "json", "--url", server.url]) == 0
    assert json.loads(capsys.readouterr().out)["trials"] == 4


def test_compare_cli_bad_input_one_line(two_grids, capsys):
    server, (bo, _), short = two_grids
    assert main(["compare", str(bo), str(short), "--url", server.url]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "HTTP 422" in err[0] and "truncate" in err[0]
    assert main(["compare", str(bo), "--url", server.url]) == 2
    assert "at least two" in capsys.readouterr().err
    assert main(["compare", str(bo), str(short), "--truncate", "--url", server.url]) == 0
    assert "truncated to the shortest grid" in capsys.readouterr().out
