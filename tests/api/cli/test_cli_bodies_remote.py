"""``nursery bodies`` on a service, and grid files that name body files: the CLI as a user
types it, against a real service over HTTP (no dispatcher: nothing runs)."""

from __future__ import annotations

import json
from pathlib import Path

import httpx
import pytest

from api.cli import main
from tests.service.support import ServerThread, settings_for

CRAB = "name: crab\ndescription: two legs\ncore:\n  left: {type: hinge}\n  right: {type: hinge}\n"
#: Another body that a second grid file calls ``crab`` too.
OTHER_CRAB = "core:\n  front: {type: hinge}\n"
GRID = """\
name: {name}
bodies: [spider, bodies/{body}.yaml]
controllers: [open_loop]
runs: 1
trials: 2
trial_seconds: 1
seed: 5
"""


@pytest.fixture(scope="module")
def url(tmp_path_factory: pytest.TempPathFactory):
    from api.app import create_app
    from service.nursery import Nursery

    n = Nursery(settings_for(tmp_path_factory.mktemp("cli-bodies"), dispatch=False))
    with ServerThread(create_app(nursery=n)) as server:
        yield server.url
    n.close()


def cli(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def grid_dir(root: Path, name: str, body: str, text: str) -> Path:
    """A grid file ``name/grid.yaml`` beside the body file ``name/bodies/BODY.yaml``."""
    (root / name / "bodies").mkdir(parents=True)
    (root / name / "bodies" / f"{body}.yaml").write_text(text)
    grid = root / name / "grid.yaml"
    grid.write_text(GRID.format(name=name, body=body))
    return grid


def grid_count(url: str) -> int:
    return httpx.get(f"{url}/api/v1/grids").json()["count"]


def test_add_list_show_delete(url: str, tmp_path: Path, capsys) -> None:
    body = tmp_path / "hopper.yaml"
    body.write_text(CRAB)
    code, out, _ = cli(capsys, "bodies", "add", str(body), "--name", "legs2", "--url", url)
    assert code == 0 and out.startswith("added legs2: 3 modules, 2 hinges")

    code, out, _ = cli(capsys, "bodies", "list", "--remote", "--url", url)
    rows = {line.split()[0]: line.split()[1:] for line in out.splitlines()[1:]}
    assert rows["legs2"][:2] == ["custom", "2"] and rows["spider"][:2] == ["builtin", "8"]

    code, out, _ = cli(capsys, "bodies", "show", "legs2", "--remote", "--json", "--url", url)
    info = json.loads(out)
    assert code == 0 and info["yaml"] == CRAB and info["builtin"] is False
    assert (info["hinges"], info["weight_count"], info["description"]) == (2, 3, "two legs")
    code, out, _ = cli(capsys, "bodies", "show", "legs2", "--url", url)
    assert out.splitlines()[1].startswith("  custom body, MJCF sha256 " + info["mjcf_sha256"])

    code, out, _ = cli(capsys, "bodies", "delete", "legs2", "--url", url)
    assert (code, out) == (0, "deleted body legs2\n")
    assert httpx.get(f"{url}/api/v1/bodies/legs2").status_code == 404


def test_add_names_the_body_by_the_files_stem(url: str, tmp_path: Path, capsys) -> None:
    body = tmp_path / "stemmed.yaml"
    body.write_text(CRAB)
    assert cli(capsys, "bodies", "add", str(body), "--url", url)[0] == 0
    assert httpx.get(f"{url}/api/v1/bodies/stemmed").json()["yaml"] == CRAB


@pytest.mark.parametrize(("argv", "code", "says"), [
    (["bodies", "add", "spider.yaml"], 1, "builtin"),  # a builtin's name: the service's 409
    (["bodies", "add", "/no/such/body.yaml"], 2, "no such file"),
    (["bodies", "delete", "spider"], 1, "builtin"),
    (["bodies", "delete", "nobody"], 1, "no body named 'nobody'"),
    (["bodies", "show", "nobody", "--remote"], 1, "no body named 'nobody'"),
])
def test_refusals_are_one_line(url: str, tmp_path: Path, capsys, monkeypatch,
                               argv: list[str], code: int, says: str) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "spider.yaml").write_text(CRAB)
    got, out, err = cli(capsys, *argv, "--url", url)
    assert got == code and out == ""
    assert len(err.splitlines()) == 1 and says in err


def test_submit_uploads_body_files_then_reuses_them(url: str, tmp_path: Path, capsys) -> None:
    grid = grid_dir(tmp_path, "first", "crab", CRAB)
    code, out, err = cli(capsys, "submit", str(grid), "--url", url)
    assert code == 0, err
    assert out.splitlines()[0] == "body crab: added from bodies/crab.yaml"
    gid = int(out.splitlines()[1].split()[1].rstrip(":"))
    exps = httpx.get(f"{url}/api/v1/experiments", params={"grid_id": gid}).json()["data"]
    assert sorted(e["body"] for e in exps) == ["crab", "spider"]
    assert httpx.get(f"{url}/api/v1/bodies/crab").json()["yaml"] == CRAB

    again = grid_dir(tmp_path, "again", "crab", CRAB)  # the same YAML: the stored body is used
    code, out, err = cli(capsys, "submit", str(again), "--url", url)
    assert code == 0, err
    assert out.splitlines()[0] == "body crab: stored already with the YAML of bodies/crab.yaml"


def test_submit_refuses_a_body_file_whose_name_is_taken(url: str, tmp_path: Path,
                                                        capsys) -> None:
    first = grid_dir(tmp_path, "one", "crab2", CRAB)
    assert cli(capsys, "submit", str(first), "--url", url)[0] == 0
    grids = grid_count(url)
    other = grid_dir(tmp_path, "two", "crab2", OTHER_CRAB)
    code, out, err = cli(capsys, "submit", str(other), "--url", url)
    assert code == 2 and out == ""
    assert len(err.splitlines()) == 1
    assert "bodies/crab2.yaml" in err and "different stored body named 'crab2'" in err
    assert grid_count(url) == grids  # nothing submitted
    assert httpx.get(f"{url}/api/v1/bodies/crab2").json()["yaml"] == CRAB


def test_submit_refuses_a_missing_body_file(url: str, tmp_path: Path, capsys) -> None:
    grid = tmp_path / "grid.yaml"
    grid.write_text(GRID.format(name="missing", body="absent"))
    grids = grid_count(url)
    code, out, err = cli(capsys, "submit", str(grid), "--url", url)
    assert code == 2 and len(err.splitlines()) == 1 and "no body file bodies/absent.yaml" in err
    assert grid_count(url) == grids
