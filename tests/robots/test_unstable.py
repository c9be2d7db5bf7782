"""Unstable physics is counted per trial, and MuJoCo's warnings go to logging, not to a
MUJOCO_LOG.TXT in the working folder."""

from __future__ import annotations

import logging
import math

import mujoco
import numpy as np
import pytest

from robots.body import load_body
from robots.mjcf import PhysicsParams, ServoParams
from robots.sim import Simulation, route_mujoco_warnings

# A servo far stiffer than the timestep can integrate, its torque unlimited: the first
# command blows the accelerations up (MuJoCo resets the state and warns), every period.
UNSTABLE = PhysicsParams(servo=ServoParams(kp=1e4, force_limit=1e9))


def drive(sim: Simulation, periods: int = 8) -> None:
    for t in range(periods):
        sim.step(np.sin(0.7 * t + np.arange(sim.k)))


@pytest.fixture
def in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path


def test_a_normal_trial_counts_no_warning(in_tmp) -> None:
    sim = Simulation(load_body("spider"))
    drive(sim)
    assert sim.unstable == 0
    assert not (in_tmp / "MUJOCO_LOG.TXT").exists()


def test_unstable_physics_is_counted_and_logged_not_written_to_the_cwd(in_tmp, caplog) -> None:
    caplog.set_level(logging.DEBUG, logger="robots.mujoco")
    sim = Simulation(load_body("spider"), physics=UNSTABLE)
    sim.reset()
    drive(sim)
    assert sim.unstable >= 8  # at least one per control period
    assert math.isfinite(sim.outcome().fitness)  # MuJoCo reset the state: still a number
    assert not (in_tmp / "MUJOCO_LOG.TXT").exists()
    assert any("QACC" in r.getMessage() for r in caplog.records if r.name == "robots.mujoco")
    # a reset starts the count again
    sim.reset()
    assert sim.unstable == sim.settle_unstable
    drive(sim, 2)
    assert sim.unstable >= 2


def test_a_nan_command_counts(in_tmp) -> None:
    sim = Simulation(load_body("spider"))
    sim.step(np.full(sim.k, np.nan))
    assert sim.unstable > 0
    sim.reset()
    assert sim.unstable == 0


def test_the_warning_handler_is_installed_once_and_kept() -> None:
    route_mujoco_warnings()
    handler = mujoco.get_mju_user_warning()
    assert handler is not None
    route_mujoco_warnings()
    assert mujoco.get_mju_user_warning() is handler
