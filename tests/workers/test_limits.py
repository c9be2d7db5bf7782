"""Every numeric option has a finite range, a bool is no number, and a trial records
how unstable its physics was."""

from __future__ import annotations

import math

import pytest

from robots.mjcf import PhysicsParams, ServoParams
from workers.controllers.feedback import GAIN_RANGE
from workers.controllers.imc import IMC_RANGES
from workers.experiment import replay_trial, run_experiment
from workers.learners.bo import BO_RANGES, MAX_SHELL_CANDIDATES
from workers.learners.local_search import N_INIT_RANGE, SIGMA_RANGE
from workers.ranges import Range
from workers.spec import ExperimentSpec

NON_NUMBERS = [True, False, "1", None, [1], math.inf, -math.inf, math.nan, float("1e999")]


def spec(**kw) -> ExperimentSpec:
    base = dict(body="spider", controller="imc_vanilla", learner="bo", trials=2,
                trial_seconds=1.0)
    base.update(kw)
    return ExperimentSpec(**base)


def outside(r: Range) -> list[object]:
    """Values just outside a range (and its bounds where they are excluded)."""
    out: list[object] = []
    step = 1 if r.integer else max(abs(r.hi), 1.0) * 1e-6
    out += [r.lo - step, r.hi + step]
    if r.lo_open:
        out.append(r.lo)
    if r.hi_open:
        out.append(r.hi)
    if r.integer:
        out += [float(r.lo), float(r.lo + 1)]  # 50.0 is not an integer option
    return out


def test_ranges_are_finite_and_described() -> None:
    every = {**IMC_RANGES, "gain": GAIN_RANGE, **BO_RANGES, "sigma": SIGMA_RANGE,
             "n_init": N_INIT_RANGE}
    for name, r in every.items():
        assert math.isfinite(r.lo) and math.isfinite(r.hi) and r.lo < r.hi, name
    assert Range(0, 1, lo_open=True).describe() == "a number in (0, 1]"
    assert Range(1, 10, integer=True).describe() == "an integer in 1..10"


@pytest.mark.parametrize("key", sorted(IMC_RANGES))
def test_imc_options_are_bounded(key: str) -> None:
    r = IMC_RANGES[key]
    inside = r.hi if not r.hi_open else (r.lo + r.hi) / 2
    spec(controller_options={key: inside}).validate()
    for bad in outside(r) + NON_NUMBERS:
        with pytest.raises(ValueError, match=rf"controller_options: {key} must be a number in"):
            spec(controller_options={key: bad}).validate()


def test_the_feedback_gain_is_bounded() -> None:
    spec(controller="p_feedback", controller_options={"gain": 10}).validate()
    for bad in outside(GAIN_RANGE) + NON_NUMBERS:
        with pytest.raises(ValueError, match=r"gain must be a number in \[0, 10\]"):
            spec(controller="p_feedback", controller_options={"gain": bad}).validate()


@pytest.mark.parametrize("key", sorted(BO_RANGES))
def test_bo_options_are_bounded(key: str) -> None:
    r = BO_RANGES[key]
    spec(learner_options={key: r.lo if not r.lo_open else r.hi}).validate()
    kind = "an integer" if r.integer else "a number"
    for bad in outside(r) + NON_NUMBERS:
        with pytest.raises(ValueError, match=rf"learner_options.{key} must be {kind} in"):
            spec(learner_options={key: bad}).validate()


def test_a_billion_candidates_is_refused_before_anything_runs() -> None:
    for bad in (10**9, 1e9, 65_537):
        with pytest.raises(ValueError, match="n_candidates"):
            run_experiment(spec(learner_options={"n_candidates": bad}))


def test_the_shell_candidates_are_bounded_together() -> None:
    spec(learner_options={"n_local": 64, "shell_points": 1024,
                          "shell_radii": [0.1]}).validate()  # 65,536
    with pytest.raises(ValueError, match=f"at most {MAX_SHELL_CANDIDATES}"):
        spec(learner_options={"n_local": 64, "shell_points": 1024,
                              "shell_radii": [0.1, 0.2]}).validate()
    with pytest.raises(ValueError, match="shell_radii"):
        spec(learner_options={"shell_radii": [True]}).validate()


@pytest.mark.parametrize("key", ["n_init", "sigma0", "sigma_min", "sigma_max"])
def test_local_search_options_are_bounded(key: str) -> None:
    r = N_INIT_RANGE if key == "n_init" else SIGMA_RANGE
    for bad in outside(r) + NON_NUMBERS:
        with pytest.raises(ValueError, match=rf"learner_options.{key} must be"):
            spec(learner="local", learner_options={key: bad}).validate()


@pytest.mark.parametrize("field", ["trial_seconds", "target_direction", "noise_sigma"])
def test_a_bool_is_no_number_in_the_spec(field: str) -> None:
    with pytest.raises(ValueError, match=field):
        spec(**{field: True}).validate()


# -------------------------------------------------------------------- unstable trials

UNSTABLE = PhysicsParams(servo=ServoParams(kp=1e4, force_limit=1e9))


def test_a_normal_trial_records_zero_unstable(tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    recs = list(run_experiment(spec(controller="open_loop", learner="random")))
    assert [r.unstable for r in recs] == [0, 0]
    assert recs[0].to_dict()["unstable"] == 0
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


def test_an_unstable_trial_is_recorded_with_its_fitness(tmp_path, monkeypatch) -> None:
    """Physics no option can reach (the servo's torque unlimited), forced to blow up."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(ExperimentSpec, "physics_params", lambda self: UNSTABLE)
    s = spec(controller="open_loop", learner="random")
    recs = list(run_experiment(s))
    assert all(r.unstable >= s.control_steps for r in recs)
    assert all(math.isfinite(r.fitness) for r in recs)  # kept, flagged
    assert recs[0].to_dict()["unstable"] == recs[0].unstable
    replay = replay_trial(s, recs[1].params, None, 0.0, 0)
    assert replay.unstable > 0 and replay.to_dict()["unstable"] == replay.unstable
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()
