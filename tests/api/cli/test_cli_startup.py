"""The CLI starts light and explains itself: verbs that talk to a service import none of
the physics, numerics, database or Ray; every command and argument has help text."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from api.cli import build_parser, main

HEAVY = ("torch", "mujoco", "ray", "sqlalchemy", "scipy", "matplotlib")
ROOT = Path(__file__).resolve().parents[3]
#: Runs the CLI's entry with the arguments given, then prints (last) its exit code and
#: which of the heavy packages ended up imported.
PROBE = f"""
import json, sys
from api.cli import main
try:
    code = main(sys.argv[1:])
except SystemExit as exc:
    code = exc.code
sys.stdout.flush()
print(json.dumps({{"code": code, "heavy": [m for m in {HEAVY!r} if m in sys.modules]}}))
"""
#: Nothing listens here: a client command fails at once, after its imports.
UNREACHABLE = "http://127.0.0.1:9"


def probe(*argv: str) -> dict[str, object]:
    env = {**os.environ, "NURSERY_URL": UNREACHABLE, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "-c", PROBE, *argv], capture_output=True,
                          text=True, env=env, cwd=ROOT, timeout=120)
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize(("argv", "code"), [
    (["--help"], 0),
    (["--version"], 0),
    (["grids", "--help"], 0),
    (["bodies", "add", "--help"], 0),
    (["grids"], 1),  # the service cannot be reached
    (["status", "3"], 1),
    (["bodies", "list", "--remote"], 1),
    (["bodies", "show", "spider", "--remote"], 1),
    (["experiments", "-f", "json"], 1),
])
def test_client_verbs_import_no_heavy_package(argv: list[str], code: int) -> None:
    got = probe(*argv)
    assert got == {"code": code, "heavy": []}


def test_submit_reads_its_grid_file_without_heavy_packages(tmp_path: Path) -> None:
    (tmp_path / "bodies").mkdir()
    (tmp_path / "bodies" / "crab.yaml").write_text("core:\n  front: {type: hinge}\n")
    grid = tmp_path / "grid.yaml"
    grid.write_text("name: g\nbodies: [spider, bodies/crab.yaml]\ncontrollers: [open_loop]\n")
    assert probe("submit", str(grid)) == {"code": 1, "heavy": []}


def test_a_local_body_verb_does_import_the_physics() -> None:
    # the probe sees imports: bodies show here simulates the body with MuJoCo
    assert "mujoco" in probe("bodies", "show", "gecko")["heavy"]


def parsers(p: argparse.ArgumentParser, path: str = "nursery"
            ) -> Iterator[tuple[str, argparse.ArgumentParser]]:
    yield path, p
    for action in p._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from parsers(sub, f"{path} {name}")


def test_every_command_and_argument_has_help() -> None:
    found = list(parsers(build_parser()))
    assert len(found) > 20
    for path, p in found:
        assert p.description and len(p.description) > 20, path
        for action in p._actions:
            if isinstance(action, argparse._HelpAction):
                continue
            if isinstance(action, argparse._SubParsersAction):  # each command's own line
                for line in action._choices_actions:
                    assert line.help, (path, line.dest)
                continue
            assert action.help and action.help != argparse.SUPPRESS, (path, action.dest)


def test_help_shows_each_default() -> None:
    for path, p in parsers(build_parser()):
        text = " ".join(p.format_help().split())
        for action in p._actions:
            default = action.default
            if (not action.option_strings or default in (None, False, [])
                    or default is argparse.SUPPRESS or "default" in (action.help or "")):
                continue  # none to show, or the help says it in its own words
            shown = " ".join(map(str, default)) if isinstance(default, list) else default
            assert f"(default: {shown})" in text, (path, action.dest)


def test_the_status_interval_default_is_in_its_help(capsys) -> None:
    with pytest.raises(SystemExit):
        main(["status", "--help"])
    assert "seconds between looks with --watch (default: 2.0)" in " ".join(
        capsys.readouterr().out.split())


def test_main_help_lists_the_environment_and_version(capsys) -> None:
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    for name in ("NURSERY_URL", "NURSERY_TOKEN", "NURSERY_DB_URL", "MUJOCO_GL", "--version"):
        assert name in out
    for verb in ("grids", "bodies", "submit", "status", "serve", "run"):
        assert f"\n    {verb}" in out
    with pytest.raises(SystemExit):
        main(["--version"])
    assert capsys.readouterr().out.startswith("nursery ")
