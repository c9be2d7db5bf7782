"""Every body compiles and behaves: the servo, stillness, no NaN, determinism."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from robots.body import builtin_body_names, load_body, parse_body_yaml
from robots.mjcf import PhysicsParams, ServoParams, build_mjcf, mjcf_hash
from robots.modules import HINGE_MAX_SPEED, HINGE_RANGE, HINGE_STALL_TORQUE
from robots.sim import Simulation

BODIES = builtin_body_names()
FLOOR_TOLERANCE = 0.015
"""MuJoCo's contacts are soft: a box resting on the floor sinks a fraction of a mm, and a
box corner slammed down at full servo speed sinks up to about a centimetre for a step or
two (contact time constant 0.01 s). A part that fell through the floor would keep going,
so the test bounds every step and asks that deep contacts stay rare."""


@pytest.mark.parametrize("name", BODIES)
def test_mjcf_compiles_with_the_servo_limits(name: str) -> None:
    body = load_body(name)
    model = mujoco.MjModel.from_xml_string(build_mjcf(body))
    assert model.nu == body.hinge_count
    assert model.body_mass.sum() == pytest.approx(body.mass)
    hinge_ids = [model.joint(f"hinge{i}").id for i in range(body.hinge_count)]
    assert np.allclose(model.jnt_range[hinge_ids], [[-HINGE_RANGE, HINGE_RANGE]], atol=1e-6)
    assert np.allclose(model.actuator_forcerange, [[-HINGE_STALL_TORQUE, HINGE_STALL_TORQUE]])
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert model.opt.timestep == pytest.approx(0.005)


def test_mjcf_hash_tells_bodies_and_servos_apart() -> None:
    spider = load_body("spider")
    assert mjcf_hash(spider) == mjcf_hash(load_body("spider"))
    assert mjcf_hash(spider) != mjcf_hash(load_body("gecko"))
    assert mjcf_hash(spider) != mjcf_hash(spider, PhysicsParams(timestep=0.002))


def test_one_servo_step_reaches_target_at_its_rated_speed_and_torque() -> None:
    # One hinge turned 90 degrees (vertical axis: no gravity load), the core welded down.
    body = parse_body_yaml("core:\n  front: {type: hinge, rotation: 90, front: {type: brick}}\n")
    model = mujoco.MjModel.from_xml_string(build_mjcf(body, PhysicsParams(fixed_base=True)))
    data = mujoco.MjData(model)
    data.ctrl[0] = HINGE_RANGE * 0.9
    speeds, torques = [], []
    for _ in range(400):  # 2 s
        mujoco.mj_step(model, data)
        speeds.append(abs(data.qvel[0]))
        torques.append(abs(data.actuator_force[0]))
    assert data.qpos[0] == pytest.approx(HINGE_RANGE * 0.9, abs=0.01)
    assert max(torques) <= HINGE_STALL_TORQUE + 1e-9
    assert max(torques) == pytest.approx(HINGE_STALL_TORQUE)  # the step saturates the servo
    assert 0.9 * HINGE_MAX_SPEED <= max(speeds) <= 1.1 * HINGE_MAX_SPEED


@pytest.mark.parametrize("name", BODIES)
def test_zero_command_keeps_the_body_still_above_the_floor(name: str) -> None:
    sim = Simulation(load_body(name))
    start = sim.core_position()
    for _ in range(480):  # 60 s
        sim.step(np.zeros(sim.k))
        assert sim.lowest_point() > -0.002
    assert np.linalg.norm(sim.core_position()[:2] - start[:2]) < 0.01
    assert sim.core_position()[2] > 0.0


@pytest.mark.parametrize("name", BODIES)
def test_random_commands_give_no_nan_and_nothing_under_the_floor(name: str) -> None:
    sim = Simulation(load_body(name))
    rng = np.random.default_rng(7)
    lows = []
    for _ in range(480):
        sim.step(rng.uniform(-1, 1, sim.k))
        assert np.all(np.isfinite(sim.data.qpos)) and np.all(np.isfinite(sim.data.qvel))
        lows.append(sim.lowest_point())
        assert lows[-1] > -FLOOR_TOLERANCE
        assert sim.core_position()[2] > 0.0
    assert np.mean(np.array(lows) < -0.005) < 0.02
    assert math.isfinite(sim.outcome().fitness)


@pytest.mark.parametrize("name", BODIES)
def test_same_commands_give_the_same_trajectory_bit_for_bit(name: str) -> None:
    sim = Simulation(load_body(name))
    commands = np.random.default_rng(3).uniform(-1, 1, (160, sim.k))

    def trajectory() -> np.ndarray:
        sim.reset()
        rows = []
        for u in commands:
            sim.step(u)
            rows.append(np.concatenate([sim.data.qpos, sim.data.qvel]))
        return np.array(rows)

    first = trajectory()
    assert np.array_equal(first, trajectory())
    fresh = Simulation(load_body(name))
    fresh_rows = []
    for u in commands:
        fresh.step(u)
        fresh_rows.append(np.concatenate([fresh.data.qpos, fresh.data.qvel]))
    assert np.array_equal(first, np.array(fresh_rows))


def test_reset_starts_at_the_origin_settled() -> None:
    sim = Simulation(load_body("spider"))
    sim.step(np.ones(sim.k))
    sim.reset()
    assert sim.time == 0.0 and sim.path_length == 0.0
    assert np.linalg.norm(sim.core_position()[:2]) < 1e-3
    assert abs(sim.core_heading()) < 1e-3
    assert np.allclose(sim.joint_velocities(), 0.0, atol=1e-3)


def test_commands_are_held_for_one_control_period() -> None:
    sim = Simulation(load_body("spider"), control_period=0.125, timestep=0.005)
    sim.step(np.full(sim.k, 0.5))
    assert sim.time == pytest.approx(0.125)
    assert np.allclose(sim.data.ctrl, 0.5 * HINGE_RANGE)
    with pytest.raises(ValueError, match="shape"):
        sim.step(np.zeros(3))
    with pytest.raises(ValueError, match="divide"):
        Simulation(load_body("spider"), control_period=0.125, timestep=0.003)


def test_actuator_noise_comes_from_its_own_seeded_generator() -> None:
    body = load_body("spider")
    a = Simulation(body, noise_sigma=0.05, noise_seed=11)
    b = Simulation(body, noise_sigma=0.05, noise_seed=11)
    applied = []
    for _ in range(200):
        a.step(np.zeros(a.k))
        b.step(np.zeros(b.k))
        assert np.array_equal(a.last_command, b.last_command)
        applied.append(a.last_command)
    assert np.std(applied) == pytest.approx(0.05, rel=0.1)
    a.set_noise(0.0)
    a.step(np.full(a.k, 0.25))
    assert np.array_equal(a.last_command, np.full(a.k, 0.25))
    with pytest.raises(ValueError):
        a.set_noise(-1.0)


def test_outcome_scores_the_core_path() -> None:
    sim = Simulation(load_body("spider"))
    for i in range(80):
        sim.step(np.sin(0.7 * i + np.arange(sim.k)))
    out = sim.outcome()
    end = sim.core_position()
    assert (out.end_x, out.end_y) == (end[0], end[1])
    assert out.path_length >= math.hypot(end[0], end[1]) - 1e-3
    assert out.fitness == pytest.approx(abs(out.d_dir) * out.d_dir - out.d_dev**2)


def _one_hinge_sim(servo: ServoParams) -> Simulation:
    # One hinge turned 90 degrees (vertical axis: no gravity load), the core welded down.
    body = parse_body_yaml("core:\n  front: {type: hinge, rotation: 90, front: {type: brick}}\n")
    return Simulation(body, physics=PhysicsParams(fixed_base=True, servo=servo))


def test_revolve_servo_meets_the_rated_speed_and_torque() -> None:
    # A gain high enough that the speed clip binds: the set point runs at 5.24 rad/s.
    sim = _one_hinge_sim(ServoParams.from_options("revolve", {"p": 20.0}))
    sim.data.ctrl[:] = HINGE_MAX_SPEED
    sim.data.act[:] = sim.joint_angles()
    speeds, torques = [], []
    for _ in range(sim.nstep):
        mujoco.mj_step(sim.model, sim.data)
        speeds.append(abs(sim.data.qvel[0]))
        torques.append(abs(sim.data.actuator_force[0]))
    assert max(torques) <= HINGE_STALL_TORQUE + 1e-9
    assert 0.85 * HINGE_MAX_SPEED <= max(speeds) <= 1.01 * HINGE_MAX_SPEED
    # Stalled: a load stronger than the servo holds the arm; the torque tops out at 0.92.
    sim.reset()
    sim.data.qfrc_applied[sim._qvel_idx] = -2.0
    sim.step(np.array([0.9]))
    assert abs(sim.data.actuator_force[0]) == pytest.approx(HINGE_STALL_TORQUE)


def test_revolve_servo_speed_is_p_times_the_error_held_for_a_period() -> None:
    sim = _one_hinge_sim(ServoParams.from_options("revolve", {"p": 1.0}))
    sim.step(np.array([0.8]))
    # Commanded speed P * (0.8 * range - 0) for 0.125 s; the joint lags the set point
    # only by the small servo lag.
    expected = 1.0 * 0.8 * HINGE_RANGE * sim.control_period
    assert sim.joint_angles()[0] == pytest.approx(expected, rel=0.1)
    assert sim.data.ctrl[0] == pytest.approx(0.8 * HINGE_RANGE)
    # Position servo: most of the way in one period.
    pos = _one_hinge_sim(ServoParams())
    pos.step(np.array([0.8]))
    assert pos.joint_angles()[0] > 0.8 * 0.8 * HINGE_RANGE


def test_servo_model_is_part_of_the_mjcf_hash_and_checked() -> None:
    spider = load_body("spider")
    position = mjcf_hash(spider)
    assert mjcf_hash(spider, PhysicsParams(servo=ServoParams.from_options("position"))) == position
    revolve = mjcf_hash(spider, PhysicsParams(servo=ServoParams.from_options("revolve")))
    faster = mjcf_hash(spider, PhysicsParams(servo=ServoParams.from_options("revolve", {"p": 2})))
    assert len({position, revolve, faster}) == 3
    with pytest.raises(ValueError, match="servo must be one of"):
        ServoParams.from_options("stepper")
    with pytest.raises(ValueError, match=r"servo_options.p must be a number in \[0.01, 100\]"):
        ServoParams.from_options("revolve", {"p": -1.0})
    with pytest.raises(ValueError, match="unknown servo_options"):
        ServoParams.from_options("position", {"p": 1.0})
