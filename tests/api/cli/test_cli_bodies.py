"""``nursery bodies``: what a user types, and the exit codes and lines they get back."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import mujoco
import pytest

from api.cli import main


def test_list_shows_every_body_with_its_counts(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bodies", "list"]) == 0
    out = capsys.readouterr().out.splitlines()
    rows = {line.split()[0]: line.split()[1:] for line in out[1:]}
    assert list(rows) == ["spider", "gecko", "snake", "babyA", "babyB", "6677"]
    assert rows["spider"][:3] == ["8", "10", "18"]


def test_show_json_has_counts_mass_and_bounding_box(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bodies", "show", "spider", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert (info["hinges"], info["neighbour_pair_count"], info["weight_count"]) == (8, 10, 18)
    assert info["mass"] == pytest.approx(1.042)
    size = info["bounding_box"]["size"]
    # four legs of hinge + brick + hinge + brick either side of the 0.089 m core
    assert size[0] == pytest.approx(0.089 + 2 * (2 * 0.1035 + 2 * 0.063), abs=0.005)
    assert size[2] == pytest.approx(0.0603, abs=0.005)


def test_mjcf_prints_a_model_mujoco_compiles(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bodies", "mjcf", "gecko"]) == 0
    model = mujoco.MjModel.from_xml_string(capsys.readouterr().out)
    assert model.nu == 6


def test_validate_accepts_a_good_file(tmp_path: Path, capsys) -> None:
    good = tmp_path / "good.yaml"
    good.write_text("core:\n  left: {type: hinge, front: {type: brick}}\n")
    assert main(["bodies", "validate", str(good)]) == 0
    assert "valid body" in capsys.readouterr().out


def test_validate_refuses_a_bad_file_with_one_line_and_exit_2(tmp_path: Path, capsys) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("core:\n  left: {type: wheel}\n")
    assert main(["bodies", "validate", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "core.left" in err[0] and "unknown module type 'wheel'" in err[0]


@pytest.mark.parametrize("argv", [
    ["bodies", "show", "dragon"],
    ["bodies", "validate", "/no/such/file.yaml"],
    ["bodies", "frobnicate"],
    ["bodies", "render", "spider"],  # --out missing
])
def test_bad_arguments_exit_2_with_one_line(argv: list[str], capsys) -> None:
    assert main(argv) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_render_writes_a_png(tmp_path: Path) -> None:
    # Through the console script, as a user runs it, with the software EGL renderer.
    out = tmp_path / "spider.png"
    env = {**os.environ, "MUJOCO_GL": "egl"}
    done = subprocess.run(
        [sys.executable, "-m", "api.cli", "bodies", "render", "spider", "--out", str(out),
         "--width", "160", "--height", "120"],
        capture_output=True, text=True, env=env, timeout=120,
    )
    assert done.returncode == 0, done.stderr
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    import matplotlib.image
    image = matplotlib.image.imread(out)
    assert image.shape[:2] == (120, 160)
    assert image[..., :3].std() > 0.01  # not a blank frame
