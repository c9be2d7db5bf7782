"""The physics preset of an experiment: validated, in the MJCF and its hash, and the
steps per control period it gives the simulation."""

from __future__ import annotations

import math

import pytest

from robots.body import load_body
from robots.mjcf import FAST_TIMESTEP, PHYSICS_PRESETS, PhysicsParams, build_mjcf, mjcf_hash
from workers.experiment import ExperimentContext, run_experiment
from workers.spec import CONTROL_PERIOD, ExperimentSpec


def _spec(**kw) -> ExperimentSpec:
    args = dict(body="spider", controller="open_loop", learner="random", seed=3, trials=2,
                trial_seconds=1.0)
    args.update(kw)
    return ExperimentSpec(**args)


def test_the_default_is_the_thesis_physics() -> None:
    spec = _spec().validate()
    assert spec.physics == "thesis"
    assert spec.physics_params().timestep == 0.005
    assert spec.steps_per_period == 25
    # the thesis preset leaves the MJCF exactly as it was before presets existed
    assert mjcf_hash(load_body("spider"), spec.physics_params()) == mjcf_hash(load_body("spider"))


@pytest.mark.parametrize("bad", ["warp", "Fast", "", 1, None])
def test_an_unknown_preset_is_refused_naming_the_allowed_ones(bad) -> None:
    with pytest.raises(ValueError, match=r"physics must be one of \('thesis', 'fast'\)"):
        _spec(physics=bad).validate()


def test_the_fast_preset_holds_the_control_period_in_whole_steps() -> None:
    spec = _spec(physics="fast").validate()
    assert spec.steps_per_period == 12
    assert math.isclose(spec.physics_params().timestep * 12, CONTROL_PERIOD, rel_tol=1e-12)
    ctx = ExperimentContext(spec)
    assert ctx.sim.nstep == 12
    assert ctx.sim.model.opt.timestep == FAST_TIMESTEP


@pytest.mark.parametrize("name", sorted(PHYSICS_PRESETS))
def test_every_preset_divides_the_control_period(name) -> None:
    steps = CONTROL_PERIOD / PhysicsParams.preset(name).timestep
    assert abs(steps - round(steps)) < 1e-9


def test_the_preset_changes_the_mjcf_and_its_hash() -> None:
    body = load_body("gecko")
    thesis = _spec(body="gecko").validate().physics_params()
    fast = _spec(body="gecko", physics="fast").validate().physics_params()
    assert f'timestep="{FAST_TIMESTEP}"' in build_mjcf(body, fast)
    assert 'timestep="0.005"' in build_mjcf(body, thesis)
    assert mjcf_hash(body, thesis) != mjcf_hash(body, fast)


def test_the_preset_survives_a_round_trip_and_keeps_the_servo() -> None:
    spec = _spec(physics="fast", servo="revolve", servo_options={"p": 2.0}).validate()
    again = ExperimentSpec.from_dict(spec.to_dict())
    assert again.physics == "fast"
    params = again.physics_params()
    assert (params.timestep, params.servo.model, params.servo.velocity_gain) == (
        FAST_TIMESTEP, "revolve", 2.0)


def test_a_short_fast_experiment_runs_on_its_own_timestep() -> None:
    fast = list(run_experiment(_spec(physics="fast")))
    thesis = list(run_experiment(_spec()))
    assert len(fast) == 2 and all(math.isfinite(r.fitness) for r in fast)
    assert all(r.unstable == 0 for r in fast)
    # same seed, same gaits: only the physics differs, so the outcomes do
    assert [r.params for r in fast] == [r.params for r in thesis]
    assert [r.fitness for r in fast] != [r.fitness for r in thesis]


def test_the_names_the_clients_list_are_the_presets() -> None:
    from robots.names import PHYSICS_NAMES

    assert PHYSICS_NAMES == tuple(PHYSICS_PRESETS)
