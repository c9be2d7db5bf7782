"""The curves' band and per-run lines over HTTP: ``?band=`` and ``?runs=`` on
``GET /grids/{id}/curves`` and on the curves figure; an unknown band is a 422 naming
``band``.

The app runs without the dispatcher: trials are written through the dispatcher's write
path with synthetic records (see tests/api/test_api_endpoints.py).
"""

from __future__ import annotations

from itertools import accumulate
from typing import get_args

import httpx
import numpy as np
import pytest

from api.app import create_app
from service.nursery import Nursery
from tests.api.test_api_endpoints import GRID, complete, detail_locs
from tests.service.support import ServerThread, settings_for

PNG = b"\x89PNG"


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    """A grid of 2 bodies x 2 controllers x 2 runs x 3 trials: every experiment
    complete but one, which stopped after its first trial."""
    tmp = tmp_path_factory.mktemp("curves-options")
    n = Nursery(settings_for(tmp, dispatch=False, max_grid_experiments=20))
    app = create_app(nursery=n)
    with ServerThread(app) as srv, httpx.Client(base_url=srv.url, timeout=60) as c:
        r = c.post("/api/v1/grids", json=GRID)
        assert r.status_code == 201, r.text
        ids = r.json()["experiment_ids"]
        for eid in ids[:-1]:
            complete(n, eid)
        complete(n, ids[-1], upto=1)
        yield c, r.json()["id"]
    n.close()


def fitness_of(c: httpx.Client, eid: int) -> list[float]:
    rows = c.get(f"/api/v1/experiments/{eid}/trials").json()["data"]
    return [row["fitness"] for row in sorted(rows, key=lambda row: row["number"])]


def test_default_is_the_t_band_without_run_lines(served):
    c, gid = served
    body = c.get(f"/api/v1/grids/{gid}/curves").json()
    assert (body["band"], body["center"], body["run_lines"]) == ("ci95", "mean", False)
    assert body["band_label"] == "mean ± 95 % t-CI over runs"
    assert all(cur["run_lines"] is None for cur in body["curves"])
    assert all(cur["center_values"] == cur["mean"] for cur in body["curves"])


@pytest.mark.parametrize(
    ("band", "center", "label"),
    [("ci95", "mean", "mean ± 95 % t-CI over runs"), ("se", "mean", "mean ± SE"),
     ("iqr", "median", "median, IQR"), ("none", "mean", "mean")],
)
def test_each_band(served, band, center, label):
    c, gid = served
    r = c.get(f"/api/v1/grids/{gid}/curves", params={"band": band})
    assert r.status_code == 200, r.text
    body = r.json()
    assert (body["band"], body["center"], body["band_label"]) == (band, center, label)
    for cur in body["curves"]:
        assert len(cur["center_values"]) == len(cur["trials"]) == len(cur["lower"])
        if band == "none":
            assert set(cur["lower"]) == set(cur["upper"]) == {None}


def test_se_and_iqr_against_the_runs(served):
    """The band of each trial from the runs' own best-so-far values."""
    c, gid = served
    se = c.get(f"/api/v1/grids/{gid}/curves", params={"band": "se", "runs": "true"}).json()
    iqr = c.get(f"/api/v1/grids/{gid}/curves", params={"band": "iqr", "runs": True}).json()
    for s, q in zip(se["curves"], iqr["curves"], strict=True):
        for i, _ in enumerate(s["trials"]):
            values = [line["values"][i] for line in s["run_lines"]]
            values = [v for v in values if v is not None]
            assert s["runs"][i] == len(values)
            if len(values) < 2:
                assert s["lower"][i] is None and q["lower"][i] is None
                continue
            half = np.std(values, ddof=1) / np.sqrt(len(values))
            assert s["upper"][i] == pytest.approx(np.mean(values) + half)
            assert q["center_values"][i] == pytest.approx(np.median(values))
            assert q["lower"][i] == pytest.approx(np.percentile(values, 25))
            assert q["upper"][i] == pytest.approx(np.percentile(values, 75))


@pytest.mark.parametrize("kind", ["best", "raw"])
def test_run_lines_are_each_experiments_trials(served, kind):
    c, gid = served
    body = c.get(f"/api/v1/grids/{gid}/curves",
                 params={"kind": kind, "runs": "true"}).json()
    assert body["run_lines"] is True
    exps = {e["id"]: e for e in
            c.get("/api/v1/experiments", params={"grid_id": gid}).json()["data"]}
    seen = set()
    for cur in body["curves"]:
        assert [line["run"] for line in cur["run_lines"]] == [0, 1]
        for line in cur["run_lines"]:
            e = exps[line["experiment_id"]]
            assert (e["body"], e["controller"], e["run"]) == (
                cur["body"], cur["controller"], line["run"])
            fit = fitness_of(c, e["id"])
            want = list(accumulate(fit, max)) if kind == "best" else fit
            want += [None] * (len(cur["trials"]) - len(want))  # None where it stopped
            assert line["values"] == pytest.approx(want)
            seen.add(e["id"])
    assert seen == set(exps)
    assert any(None in line["values"] for cur in body["curves"] for line in cur["run_lines"])


@pytest.mark.parametrize("query", ["band=sd", "band=", "band=CI95", "band=ci95&band=x"])
def test_an_unknown_band_is_a_422_naming_band(served, query):
    c, gid = served
    r = c.get(f"/api/v1/grids/{gid}/curves?{query}")
    assert r.status_code == 422, r.text
    assert ("query", "band") in detail_locs(r)
    r = c.get(f"/api/v1/grids/{gid}/figures/curves.png?{query}")
    assert r.status_code == 422 and ("query", "band") in detail_locs(r)


def test_runs_must_be_a_flag(served):
    c, gid = served
    r = c.get(f"/api/v1/grids/{gid}/curves?runs=maybe")
    assert r.status_code == 422 and ("query", "runs") in detail_locs(r)


@pytest.mark.parametrize("path", ["figures/curves.png", "figures/curves.svg", "figures/curves"])
def test_the_curves_figure_takes_band_and_runs(served, path):
    c, gid = served
    plain = c.get(f"/api/v1/grids/{gid}/{path}")
    assert plain.status_code == 200
    for band in ("ci95", "se", "iqr", "none"):
        r = c.get(f"/api/v1/grids/{gid}/{path}", params={"band": band, "runs": "true"})
        assert r.status_code == 200, r.text
        if path.endswith("svg"):
            assert b"<svg" in r.content[:500]
        else:
            assert r.content[:4] == PNG
            assert r.content != plain.content
    if not path.endswith("svg"):  # an SVG's ids differ from one rendering to the next
        assert c.get(f"/api/v1/grids/{gid}/{path}?band=ci95").content == plain.content


def test_other_figures_ignore_the_curve_options(served):
    c, gid = served
    r = c.get(f"/api/v1/grids/{gid}/figures/end_values.png", params={"band": "iqr"})
    assert r.status_code == 200 and r.content[:4] == PNG


def test_the_routes_bands_are_the_analysis_bands():
    from api.routes.analysis import CurveBand
    from service.analysis.curves import BANDS

    assert get_args(CurveBand) == BANDS
