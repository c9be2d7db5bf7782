"""``nursery reproduce``: the retest choice, and a tiny grid end to end (embedded service)."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from api.cli import main
from api.cli.errors import UsageError
from api.cli.reproduce import grid_request, retest_controllers

ALL = ["open_loop", "imc_vanilla", "imc_reservoir"]


def stats_with(means: dict[tuple[str, str], float]) -> dict:
    return {"groups": [{"body": b, "controller": c, "learner": "bo", "mean": m}
                       for (b, c), m in means.items()]}


def test_the_retest_pits_open_loop_against_the_better_imc() -> None:
    stats = stats_with({("spider", "imc_vanilla"): 1.0, ("gecko", "imc_vanilla"): 0.2,
                        ("spider", "imc_reservoir"): 0.7, ("gecko", "imc_reservoir"): 0.9,
                        ("spider", "open_loop"): 5.0})
    assert retest_controllers(stats, ALL, everyone=False) == ["open_loop", "imc_reservoir"]
    flipped = stats_with({("spider", "imc_vanilla"): 2.0, ("spider", "imc_reservoir"): 0.1})
    assert retest_controllers(flipped, ALL, everyone=False) == ["open_loop", "imc_vanilla"]
    assert retest_controllers(stats, ALL, everyone=True) == ALL
    assert retest_controllers(stats, ["open_loop", "imc_vanilla"], False) == [
        "open_loop", "imc_vanilla"]


def test_the_default_grid_is_the_thesis_grid() -> None:
    from api.cli import build_parser

    args = build_parser().parse_args(["reproduce"])
    grid = grid_request(args)
    assert grid["bodies"] == ["spider", "gecko", "snake", "babyA", "babyB", "6677"]
    assert grid["controllers"] == ALL
    assert (grid["runs"], grid["trials"], grid["trial_seconds"]) == (10, 300, 60.0)
    assert grid["servo"] == "position"


def test_the_baselines_are_never_the_better_imc() -> None:
    stats = {"groups": [{"controller": "p_feedback", "mean": 9.0},
                        {"controller": "imc_vanilla", "mean": 1.0},
                        {"controller": "imc_reservoir_residual", "mean": 2.0}]}
    chosen = retest_controllers(
        stats, ["open_loop", "p_feedback", "imc_vanilla", "imc_reservoir_residual"], False)
    assert chosen == ["open_loop", "imc_reservoir_residual"]


@pytest.mark.parametrize("field, value", [("runs", 0), ("trials", 0), ("trial_seconds", 0.0),
                                          ("sigma", 2.0), ("repeats", 0), ("repeats", 51)])
def test_bad_settings_are_refused(field: str, value: float) -> None:
    args = argparse.Namespace(runs=1, trials=1, trial_seconds=1.0, sigma=0.05, seed=0,
                              bodies=["spider"], controllers=ALL, learners=["bo"], name=None,
                              repeats=5, servo="position", physics="thesis")
    setattr(args, field, value)
    with pytest.raises(UsageError):
        grid_request(args)


def test_reproduce_a_tiny_grid_writes_the_report(tmp_path: Path, monkeypatch, capsys) -> None:
    from tests.service.support import ensure_ray

    ensure_ray()  # the session's Ray; the embedded service joins it
    monkeypatch.setenv("NURSERY_DB_URL", f"sqlite:///{tmp_path}/nursery.db")
    out = tmp_path / "report"
    argv = ["reproduce", "--bodies", "gecko", "spider", "--runs", "2", "--trials", "3",
            "--trial-seconds", "1", "--out", str(out)]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "retest: open_loop, imc_" in printed
    for name in ("curves", "end_values", "retest"):
        assert (out / f"{name}.png").read_bytes()[:4] == b"\x89PNG"
        assert b"<svg" in (out / f"{name}.svg").read_bytes()[:500]
    report = (out / "report.md").read_text()
    assert "![Learning curves](curves.png)" in report
    assert "| gecko |" in report and "| spider |" in report
    assert "<table" in (out / "report.html").read_text()
    # run again: the grid is found by its name and not submitted twice
    assert main(argv) == 0
    assert "found: resuming it" in capsys.readouterr().out


def test_reproduce_runs_the_fast_physics_grid_under_its_own_name() -> None:
    from api.cli import build_parser

    thesis = grid_request(build_parser().parse_args(["reproduce"]))
    fast = grid_request(build_parser().parse_args(["reproduce", "--physics", "fast"]))
    assert (thesis["physics"], fast["physics"]) == ("thesis", "fast")
    assert fast["name"] == thesis["name"] + " physics fast"  # a rerun finds the right grid



def test_an_unknown_physics_preset_is_one_line_and_exit_2(capsys) -> None:
    from api.cli import main

    assert main(["reproduce", "--physics", "quick"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--physics" in err[0] and "'fast'" in err[0], err
