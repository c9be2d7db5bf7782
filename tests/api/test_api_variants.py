"""A grid with two variants, end to end over HTTP on real workers: one experiment per
variant, paired seeds and samples, the variants compared per body and over bodies, the
retest and the report naming them."""

from __future__ import annotations

import httpx

from api.app import create_app
from service.nursery import Nursery
from tests.service.support import ServerThread, settings_for, wait_for

GRID = {
    "name": "variants", "bodies": ["spider", "gecko"], "controllers": ["imc_vanilla"],
    "runs": 2, "trials": 3, "trial_seconds": 1, "seed": 5,
    "variants": {"thesis": {}, "fast": {"controller_options": {"lr": 0.05}}},
}


def _finished(c: httpx.Client, gid: int):
    g = c.get(f"/api/v1/grids/{gid}").json()
    return g if g["states"]["completed"] == g["experiments"] else None


def test_two_variants_end_to_end(ray_address, tmp_path):
    n = Nursery(settings_for(tmp_path))
    with ServerThread(create_app(nursery=n)) as srv, \
            httpx.Client(base_url=srv.url, timeout=120) as c:
        r = c.post("/api/v1/grids", json=GRID)
        assert r.status_code == 201, r.text
        gid = r.json()["id"]
        # 3 trials <= n_init 50: the service says BO never leaves its Latin hypercube
        assert any("n_init 50" in w for w in r.json()["warnings"])
        g = wait_for(lambda: _finished(c, gid), 240, 0.25)
        assert g["experiments"] == 2 * 2 * 2
        assert [v["name"] for v in g["variants"]] == ["thesis", "fast"]

        exps = c.get("/api/v1/experiments", params={"grid_id": gid}).json()["data"]
        fast = c.get("/api/v1/experiments", params={"grid_id": gid, "variant": "fast"}).json()
        assert fast["count"] == 4 and {e["variant"] for e in fast["data"]} == {"fast"}
        # paired: the variants of one (body, run) share the seed and so the samples
        pairs: dict[tuple[str, int], dict[str, dict]] = {}
        for e in exps:
            pairs.setdefault((e["body"], e["run"]), {})[e["variant"]] = e
        for pair in pairs.values():
            thesis, other = pair["thesis"], pair["fast"]
            assert thesis["seed"] == other["seed"]
            assert other["controller_options"]["lr"] == 0.05
            t1 = c.get(f"/api/v1/experiments/{thesis['id']}/trials").json()["data"]
            t2 = c.get(f"/api/v1/experiments/{other['id']}/trials").json()["data"]
            params = [[v for k, v in row.items() if k.startswith("params_")] for row in t1]
            assert params == [[v for k, v in row.items() if k.startswith("params_")]
                              for row in t2]
            # ...while the controllers learn at their own rates: the fitness differs
            assert [row["fitness"] for row in t1] != [row["fitness"] for row in t2]

        stats = c.get(f"/api/v1/grids/{gid}/stats").json()
        assert {(x["body"], x["variant"]) for x in stats["groups"]} == {
            (b, v) for b in ("spider", "gecko") for v in ("thesis", "fast")}
        assert sorted(x["body"] for x in stats["per_body"]) == ["gecko", "spider"]
        for comp in stats["per_body"]:
            assert (comp["a"]["variant"], comp["b"]["variant"]) == ("fast", "thesis")
        (grouped,) = stats["grouped"]
        assert grouped["bodies"] == ["spider", "gecko"]
        assert (grouped["a"]["variant"], grouped["b"]["variant"]) == ("fast", "thesis")

        curves = c.get(f"/api/v1/grids/{gid}/curves").json()["curves"]
        assert len(curves) == 4 and {x["variant"] for x in curves} == {"thesis", "fast"}

        r = c.post(f"/api/v1/grids/{gid}/retest", json={"sigma": 0.05, "repeats": 1})
        assert r.status_code == 202, r.text  # a job: followed at /api/v1/jobs/{id}
        job = wait_for(lambda: (j := c.get(f"/api/v1/jobs/{r.json()['id']}").json())["state"]
                       in ("completed", "failed") and j, 180, 0.2)
        assert job["state"] == "completed", job
        retest = c.get(f"/api/v1/grids/{gid}/retest").json()
        assert {x["variant"] for x in retest["data"]} == {"thesis", "fast"}

        report = c.get(f"/api/v1/grids/{gid}/report").text
        assert "IMC vanilla (fast)" in report and "IMC vanilla (thesis)" in report
