"""The evolution verbs of the CLI against a service with a fake launcher: evolve
--wait, the per-generation progress, the lineage, bad input, and a start that imports
no numerics."""

from __future__ import annotations

import subprocess
import sys

import pytest

from api.app import create_app
from api.cli import main
from service.nursery import Nursery
from tests.service.support import REPO, FakeLauncher, ServerThread, settings_for


@pytest.fixture
def url(tmp_path):
    n = Nursery(settings_for(tmp_path), launcher=FakeLauncher())
    with ServerThread(create_app(nursery=n)) as srv:
        yield srv.url
    n.close()


def test_evolve_wait_then_progress_and_lineage(url, tmp_path, capsys, monkeypatch):
    import api.cli.evolution as cli_evolution

    monkeypatch.setattr(cli_evolution, "POLL_SECONDS", 0.1)
    assert main(["evolve", str(REPO / "examples/evolution_small.yaml"), "--wait",
                 "--url", url]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "evolution 1: generation 0 queued (4 experiments)"
    assert out[-1] == "evolution 1 'small evolution': completed, generation 4 of 4"
    assert main(["evolution", "1", "--url", url]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [ln.split(":")[0] for ln in lines[1:]] == [f"gen {g:>3}" for g in range(4)]
    assert all("4 individuals, 4 done" in ln for ln in lines[1:])
    assert main(["lineage", "1", "16", "--url", url]) == 0
    lin = capsys.readouterr().out.splitlines()
    assert lin[0].startswith("#16 gen 3.3 ") and "<-" in lin[0]
    assert lin[-1].split()[2].startswith("0.") and " random <- -" in lin[-1]


def test_bad_input_one_line(url, tmp_path, capsys):
    assert main(["evolution", "0", "--url", url]) == 2
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nmu: 0\n")
    assert main(["evolve", str(bad), "--url", url]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "mu" in err[1]
    assert main(["evolve", str(tmp_path / "none.yaml"), "--url", url]) == 2
    assert main(["evolution", "9", "--url", url]) == 1
    assert "no evolution 9" in capsys.readouterr().err


def test_verbs_start_without_numerics():
    code = ("import sys; from api.cli import build_parser; build_parser();"
            "import api.cli.evolution;"
            "heavy = [m for m in ('torch', 'mujoco', 'sqlalchemy', 'numpy', 'ray')"
            " if m in sys.modules]; print(heavy)")
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True,
                         text=True, check=True).stdout.strip()
    assert out == "[]"
