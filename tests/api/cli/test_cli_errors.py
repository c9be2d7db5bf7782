"""The CLI's failures, each one line and an exit code: rendering without a GL backend or
into a missing folder, a reader that goes away (``| head``), ``submit --wait`` ending
with failed or cancelled experiments; and the lists it pages through to the end.

The service here runs without the dispatcher (no Ray): experiments are completed,
cancelled or failed by the test.
"""

from __future__ import annotations

import subprocess
import sys
import threading
from pathlib import Path

import httpx
import pytest

from api.cli import main
from db import store
from service.nursery import Nursery
from tests.api.test_api_endpoints import complete
from tests.service.support import REPO, ServerThread, settings_for, wait_for


def run_cli(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


# ------------------------------------------------------------------ bodies render


def no_render(*_args, **_kw):
    raise AssertionError("rendered although the command could not succeed")


def test_render_without_a_gl_backend_is_one_line_exit_2(monkeypatch, tmp_path, capsys):
    from service import bodies

    monkeypatch.setattr(bodies, "render_body_png", no_render)
    for name in ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY"):
        monkeypatch.delenv(name, raising=False)
    code, out, err = run_cli(capsys, "bodies", "render", "gecko", "--out",
                             str(tmp_path / "gecko.png"))
    assert code == 2 and out == "" and err.count("\n") == 1
    assert "set MUJOCO_GL=egl" in err
    monkeypatch.setenv("MUJOCO_GL", "disabled")
    code, _, err = run_cli(capsys, "bodies", "render", "gecko", "--out",
                           str(tmp_path / "gecko.png"))
    assert code == 2 and err.count("\n") == 1 and "MUJOCO_GL=disabled" in err


def test_render_into_a_missing_folder_is_refused_before_rendering(monkeypatch, tmp_path,
                                                                  capsys):
    from service import bodies

    monkeypatch.setattr(bodies, "render_body_png", no_render)
    monkeypatch.setenv("MUJOCO_GL", "egl")
    code, _, err = run_cli(capsys, "bodies", "render", "gecko", "--out",
                           str(tmp_path / "missing" / "gecko.png"))
    assert code == 2 and err == f"error: no such folder: {tmp_path / 'missing'}\n"
    code, _, err = run_cli(capsys, "bodies", "render", "gecko", "--out", str(tmp_path))
    assert code == 2 and err.count("\n") == 1 and "is a folder" in err


def test_a_failed_render_is_one_line_exit_1(monkeypatch, tmp_path, capsys):
    import warnings

    from service import bodies

    def broken(*_args, **_kw):
        warnings.warn("GLFWError: (65550) b'X11: The DISPLAY environment variable is missing'",
                      stacklevel=1)
        raise RuntimeError("an OpenGL platform library has not been loaded\ninto this process")

    monkeypatch.setattr(bodies, "render_body_png", broken)
    monkeypatch.setenv("MUJOCO_GL", "egl")
    code, _, err = run_cli(capsys, "bodies", "render", "gecko", "--out",
                           str(tmp_path / "gecko.png"))
    assert code == 1 and err.count("\n") == 1
    assert "cannot render gecko (MUJOCO_GL=egl): RuntimeError: an OpenGL" in err
    assert not (tmp_path / "gecko.png").exists()


# ------------------------------------------------------------------ broken pipe


def test_a_reader_that_goes_away_ends_it_quietly_with_141():
    """``nursery bodies list | head -0``: the pipe is closed before anything is written."""
    p = subprocess.Popen([sys.executable, "-m", "api.cli", "bodies", "list"], cwd=REPO,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    p.stdout.close()
    err = p.stderr.read()
    assert p.wait(120) == 141
    assert err == b""  # no traceback, no "Exception ignored"


def test_a_broken_pipe_inside_a_command_is_141(monkeypatch, capsys):
    from api.cli import bodies

    def pipe_gone(_args):
        raise BrokenPipeError(32, "Broken pipe")

    monkeypatch.setattr(bodies, "_list", pipe_gone)
    code, _, err = run_cli(capsys, "bodies", "list")
    assert code == 141 and err == ""


# ------------------------------------------------------------ a service, no Ray

GRID = """\
name: {name}
bodies: [gecko]
controllers: [open_loop]
runs: {runs}
trials: 2
trial_seconds: 1
seed: 4
learner_options: {{n_init: 1}}
"""


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    from api.app import create_app

    tmp = tmp_path_factory.mktemp("cli-errors")
    n = Nursery(settings_for(tmp, dispatch=False))
    with ServerThread(create_app(nursery=n)) as server:
        yield n, server.url
    n.close()


def grid_named(url: str, name: str) -> dict | None:
    grids = []
    while True:
        page = httpx.get(f"{url}/api/v1/grids", params={"offset": len(grids), "limit": 1000})
        grids += page.json()["data"]
        if len(grids) >= page.json()["count"]:
            break
    return next((g for g in grids if g["name"] == name), None)


def submit_and_wait(capsys, url: str, tmp_path: Path, name: str, end) -> tuple[int, str]:
    """``nursery submit FILE --wait`` while ``end(experiment ids)`` ends the grid."""
    path = tmp_path / f"{name}.yaml"
    path.write_text(GRID.format(name=name, runs=2))
    got: dict = {}
    worker = threading.Thread(target=lambda: got.update(code=main(
        ["submit", str(path), "--url", url, "--wait"])))
    worker.start()
    try:
        g = wait_for(lambda: grid_named(url, name), 30, 0.05)
        end(httpx.get(f"{url}/api/v1/grids/{g['id']}").json()["experiment_ids"])
    finally:
        worker.join(60)
    assert not worker.is_alive()
    return got["code"], capsys.readouterr().err


def cancel(url: str, eid: int) -> None:
    assert httpx.post(f"{url}/api/v1/experiments/{eid}/cancel").status_code == 200


def fail(n: Nursery, eid: int) -> None:
    with n.db.session() as s:
        assert store.transition(s, eid, ["queued"], "failed", reason="worker died")


def test_submit_wait_exits_1_when_any_experiment_failed(served, tmp_path, capsys):
    n, url = served

    def end(ids):
        fail(n, ids[0])
        cancel(url, ids[1])

    code, err = submit_and_wait(capsys, url, tmp_path, "ends-failed", end)
    assert code == 1 and err.count("\n") == 1
    assert "ended with 1 failed and 1 cancelled of 2 experiments" in err


def test_submit_wait_exits_3_when_any_was_cancelled_and_none_failed(served, tmp_path, capsys):
    n, url = served

    def end(ids):
        complete(n, ids[0])
        cancel(url, ids[1])

    code, err = submit_and_wait(capsys, url, tmp_path, "ends-cancelled", end)
    assert code == 3 and err.count("\n") == 1 and "ended with 1 cancelled of 2" in err


def test_submit_wait_exits_0_when_every_experiment_completed(served, tmp_path, capsys):
    n, url = served

    def end(ids):
        for eid in ids:
            complete(n, eid)

    code, err = submit_and_wait(capsys, url, tmp_path, "ends-completed", end)
    assert code == 0 and err == ""


def test_the_exit_codes_are_in_the_help(capsys):
    from api.cli import build_parser

    text = build_parser().format_help()
    assert "3 submit --wait saw experiments cancelled" in text and "141" in text
    with pytest.raises(SystemExit):
        build_parser().parse_args(["submit", "--help"])
    assert "exit 1 if any experiment failed, 3 if any was cancelled" in " ".join(
        capsys.readouterr().out.split())


# ---------------------------------------------------------------- every page


@pytest.fixture(scope="module")
def many_grids(served) -> list[int]:
    """105 grids: more than the service's first page of grids (100)."""
    n, url = served
    ids = []
    with httpx.Client(base_url=url) as c:
        for k in range(105):
            body = {"name": f"many-{k:03d}", "bodies": ["gecko"], "controllers": ["open_loop"],
                    "runs": 3 if k == 104 else 1, "trials": 1, "trial_seconds": 1,
                    "learner_options": {"n_init": 1}}
            r = c.post("/api/v1/grids", json=body)
            assert r.status_code == 201, r.text
            ids.append(r.json()["id"])
    return ids


def test_status_shows_every_grid(served, many_grids, capsys):
    _, url = served
    code, out, _ = run_cli(capsys, "status", "--url", url)
    assert code == 0
    assert all(f"many-{k:03d}" in out for k in range(105))


def test_status_and_experiments_walk_every_page(served, many_grids, monkeypatch, capsys):
    import json

    import api.client

    _, url = served
    monkeypatch.setattr(api.client, "_EXPERIMENT_PAGE", 2)  # 3 experiments: 2 pages
    last = str(many_grids[-1])
    code, out, _ = run_cli(capsys, "status", last, "--url", url)
    assert code == 0 and sum(line.startswith("  exp ") for line in out.splitlines()) == 3
    code, out, _ = run_cli(capsys, "experiments", "--grid", last, "-f", "json", "--url", url)
    assert code == 0 and len(json.loads(out)) == 3
    code, out, _ = run_cli(capsys, "experiments", "--grid", last, "--url", url)
    assert code == 0 and out.splitlines()[-1] == "3 experiments"


def test_reproduce_finds_its_grid_past_the_first_page(served, many_grids, capsys):
    from api.cli.client import Client
    from api.cli.reproduce import _find_or_submit

    _, url = served
    before = httpx.get(f"{url}/api/v1/grids").json()["count"]
    with Client(url) as client:
        found = _find_or_submit(client, {"name": "many-104"})
    assert found == many_grids[-1]
    assert "found: resuming it" in capsys.readouterr().out
    assert httpx.get(f"{url}/api/v1/grids").json()["count"] == before  # no duplicate
