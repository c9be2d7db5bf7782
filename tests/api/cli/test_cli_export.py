"""``nursery export`` and ``nursery experiments -f csv`` against a real HTTP service
(no dispatcher: the trials are stored directly)."""

from __future__ import annotations

import csv
import io
import json

import httpx
import pandas as pd
import pytest

from api.cli import main
from db import store
from robots.body import load_body
from service import grids
from service.nursery import Nursery
from tests.service.support import ServerThread, settings_for


@pytest.fixture(scope="module")
def service(tmp_path_factory):
    """A served nursery with grid 1 (gecko x 2 runs) and grid 2 (snake, variants a and b),
    3 trials an experiment."""
    from api.app import create_app

    n = Nursery(settings_for(tmp_path_factory.mktemp("cli-export"), dispatch=False))
    common = dict(controllers=["open_loop"], trials=3, trial_seconds=1.0, seed=2)
    g1, ids1 = grids.create_grid(n.db, n.settings, name="one", bodies=["gecko"], runs=2, **common)
    g2, ids2 = grids.create_grid(n.db, n.settings, name="two", bodies=["snake"], runs=1,
                                 variants={"a": {}, "b": {}}, **common)
    for eid in ids1 + ids2:
        with n.db.session() as s:
            k = len(load_body(store.get_experiment(s, eid).body).parameter_names)
            assert store.claim(s, eid, "t")
            recs = [{"number": t, "params": [(t + i) / 50 for i in range(k)], "fitness": t}
                    for t in (1, 2, 3)]
            assert set(store.commit_trials(s, eid, "t", recs)) == {"ok"}
    with ServerThread(create_app(nursery=n)) as server:
        yield server, (g1, ids1), (g2, ids2)
    n.close()


def run_cli(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_export_one_grid_to_csv(service, tmp_path, capsys):
    server, (g1, _), _ = service
    out = tmp_path / "g.csv"
    code, stdout, _ = run_cli(capsys, "export", str(g1), "-o", str(out), "--url", server.url)
    assert code == 0
    assert stdout == f"wrote 6 rows to {out}\n"
    served = httpx.get(f"{server.url}/api/v1/grids/{g1}/trials", params={"format": "csv"})
    assert out.read_bytes() == served.content
    assert list(tmp_path.iterdir()) == [out]  # no partial file left behind


def test_export_several_grids_to_parquet(service, tmp_path, capsys):
    server, (g1, _), (g2, _) = service
    out = tmp_path / "both.parquet"
    code, stdout, _ = run_cli(capsys, "export", str(g2), str(g1), "-o", str(out),
                              "--url", server.url)
    assert code == 0 and stdout == f"wrote 12 rows to {out}\n"
    df = pd.read_parquet(out)
    assert list(df.grid_id) == [g2] * 6 + [g1] * 6
    assert list(df.variant[:6]) == ["a"] * 3 + ["b"] * 3 and df.variant[6:].isna().all()
    snake, gecko = load_body("snake").parameter_names, load_body("gecko").parameter_names
    n_params = len(snake) + len([nm for nm in gecko if nm not in snake])
    assert list(df.columns[-n_params:]) == snake + [nm for nm in gecko if nm not in snake]


def test_export_json_by_flag_whatever_the_suffix(service, tmp_path, capsys):
    server, _, (g2, _) = service
    out = tmp_path / "trials.txt"
    code, stdout, _ = run_cli(capsys, "export", str(g2), "-o", str(out), "-f", "json",
                              "--url", server.url)
    assert code == 0 and stdout == f"wrote 6 rows to {out}\n"
    doc = json.loads(out.read_text())
    assert doc["count"] == len(doc["data"]) == 6
    page = httpx.get(f"{server.url}/api/v1/grids/{g2}/trials").json()
    assert doc["columns"] == page["columns"] and doc["data"] == page["data"]


def test_export_bad_suffix_is_exit_2_with_one_line(service, tmp_path, capsys):
    server, (g1, _), _ = service
    code, stdout, err = run_cli(capsys, "export", str(g1), "-o", str(tmp_path / "t.xlsx"),
                                "--url", server.url)
    assert code == 2 and stdout == ""
    assert len(err.splitlines()) == 1 and "t.xlsx" in err and ".parquet" in err
    assert list(tmp_path.iterdir()) == []


def test_export_a_grid_given_twice_or_missing(service, tmp_path, capsys):
    server, (g1, _), _ = service
    code, _, err = run_cli(capsys, "export", str(g1), str(g1), "-o", str(tmp_path / "t.csv"),
                           "--url", server.url)
    assert code == 2 and "given twice" in err
    code, _, err = run_cli(capsys, "export", str(g1), "999", "-o", str(tmp_path / "t.csv"),
                           "--url", server.url)
    assert code == 1 and "no grid 999" in err and len(err.splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


def test_experiments_as_csv(service, capsys):
    server, (g1, ids1), (g2, ids2) = service
    code, stdout, _ = run_cli(capsys, "experiments", "-f", "csv", "--url", server.url)
    assert code == 0
    rows = list(csv.DictReader(io.StringIO(stdout)))
    assert [int(r["id"]) for r in rows] == ids1 + ids2
    assert [r["variant"] for r in rows] == ["", "", "a", "b"]
    header = stdout.splitlines()[0].split(",")
    assert header[:7] == ["id", "grid_id", "body", "controller", "learner", "variant", "run"]
    assert "parameter_names" not in header
    listed = httpx.get(f"{server.url}/api/v1/experiments").json()["data"]
    assert [json.loads(r["learner_options"]) for r in rows] == [
        e["learner_options"] for e in listed]
    assert [json.loads(r["provenance"]) for r in rows] == [e["provenance"] for e in listed]
    code, stdout, _ = run_cli(capsys, "experiments", "--grid", str(g2), "-f", "csv",
                              "--url", server.url)
    assert [int(r["id"]) for r in csv.DictReader(io.StringIO(stdout))] == ids2
