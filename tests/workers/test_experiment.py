import dataclasses

import numpy as np
import pytest

from workers import checkpoint as ckpt
from workers.experiment import replay_trial, run_experiment
from workers.records import TrialRecord
from workers.spec import ExperimentSpec

CONTROLLERS = ["open_loop", "imc_vanilla", "imc_reservoir"]


def _spec(controller: str, **kw) -> ExperimentSpec:
    base = dict(body="spider", controller=controller, trials=6, trial_seconds=2.0, seed=3,
                learner_options={"n_init": 3, "n_candidates": 256})
    base.update(kw)
    return ExperimentSpec(**base)


def _same(a: TrialRecord, b: TrialRecord) -> None:
    da, db = a.to_dict(), b.to_dict()
    for key in ("wall_physics", "wall_controller", "wall_learner"):
        da.pop(key), db.pop(key)
    assert da == db
    assert a.checkpoint == b.checkpoint


@pytest.fixture(scope="module")
def runs():
    return {c: list(run_experiment(_spec(c))) for c in CONTROLLERS}


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_records_have_every_field(runs, controller):
    recs = runs[controller]
    assert [r.number for r in recs] == [1, 2, 3, 4, 5, 6]
    for r in recs:
        d = r.to_dict()
        assert "checkpoint" not in d
        assert len(r.params) == 18 and all(0 <= p <= 1 for p in r.params)
        assert r.fitness == pytest.approx(abs(r.d_dir) * r.d_dir - r.d_dev**2)
        assert np.hypot(r.end_x, r.end_y) <= r.path_length + 1e-9
        assert 0 <= r.saturation <= 1 and r.tracking_error >= 0
        assert min(r.wall_physics, r.wall_controller, r.wall_learner) >= 0
        assert (r.prediction_error is None) == (controller == "open_loop")
        assert isinstance(r.checkpoint, bytes) and r.checkpoint
    meta, _ = ckpt.decode(recs[-1].checkpoint)
    assert meta["after_trial"] == 6 and meta["controller"] == controller


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_same_seed_same_records(runs, controller):
    again = list(run_experiment(_spec(controller)))
    for a, b in zip(runs[controller], again, strict=True):
        _same(a, b)
    other = list(run_experiment(_spec(controller, seed=4, trials=2)))
    assert other[0].params != runs[controller][0].params


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_resume_after_trial_3_equals_uninterrupted(runs, controller):
    full = runs[controller]
    history = [(list(r.params), r.fitness) for r in full[:3]]
    blob = bytes(bytearray(full[2].checkpoint))  # as if read back from storage
    resumed = list(run_experiment(_spec(controller), history, blob))
    assert [r.number for r in resumed] == [4, 5, 6]
    for a, b in zip(full[3:], resumed, strict=True):
        _same(a, b)
    # records and mappings work as history too
    resumed2 = list(run_experiment(_spec(controller, trials=4),
                                   [r.to_dict() for r in full[:3]], blob))
    _same(full[3], resumed2[0])


def test_resume_needs_the_right_checkpoint(runs):
    recs = runs["imc_vanilla"]
    hist = recs[:3]
    with pytest.raises(ValueError, match="needs a checkpoint"):
        run_experiment(_spec("imc_vanilla"), hist)
    with pytest.raises(ckpt.CheckpointError, match="after trial 2"):
        run_experiment(_spec("imc_vanilla"), hist, recs[1].checkpoint)
    with pytest.raises(ckpt.CheckpointError, match="controller"):
        run_experiment(_spec("imc_reservoir"), hist, recs[2].checkpoint)
    with pytest.raises(ckpt.CheckpointError, match="magic"):
        run_experiment(_spec("imc_vanilla"), hist, b"junk")
    with pytest.raises(ValueError, match="parameters"):
        run_experiment(_spec("imc_vanilla"), [([0.5] * 3, 1.0)])


def test_history_with_a_missing_fitness(runs):
    recs = runs["open_loop"]
    hist = [(r.params, r.fitness) for r in recs[:3]]
    hist[1] = (hist[1][0], None)
    rec = next(run_experiment(_spec("open_loop", trials=4), hist))
    assert rec.number == 4 and np.isfinite(rec.fitness)


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_replay_without_noise_reproduces_fitness(runs, controller):
    recs = runs[controller]
    spec = _spec(controller)
    first = replay_trial(spec, recs[0].params, None, 0.0, 0)
    assert first.fitness == recs[0].fitness
    rep = replay_trial(spec, recs[4].params, recs[3].checkpoint, 0.0, 0)
    assert (rep.fitness, rep.d_dir, rep.d_dev) == (recs[4].fitness, recs[4].d_dir, recs[4].d_dev)
    assert rep.tracking_error == recs[4].tracking_error
    assert rep.applied_noise_std == 0.0


@pytest.mark.parametrize("controller", ["open_loop", "imc_reservoir"])
def test_replay_with_noise_has_the_stated_spread(runs, controller):
    recs = runs[controller]
    spec = dataclasses.replace(_spec(controller), trial_seconds=10.0)
    reps = [replay_trial(spec, recs[4].params, recs[3].checkpoint, 0.05, s) for s in range(4)]
    for r in reps:
        assert r.noise_sigma == 0.05
        assert r.applied_noise_std == pytest.approx(0.05, rel=0.1)
        assert abs(r.applied_noise_mean) < 0.01
    assert len({r.fitness for r in reps}) == 4
    again = replay_trial(spec, recs[4].params, recs[3].checkpoint, 0.05, 2)
    assert again.fitness == reps[2].fitness
    with pytest.raises(ValueError, match="noise_sigma"):
        replay_trial(spec, recs[4].params, None, -1.0, 0)


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"body": ""}, "body"),
        ({"controller": "pid"}, "controller"),
        ({"learner": "cmaes"}, "learner"),
        ({"seed": -1}, "seed"),
        ({"trials": 0}, "trials"),
        ({"trial_seconds": 1.1}, "trial_seconds"),
        ({"target_direction": float("nan")}, "target_direction"),
        ({"learner_options": {"noise": 0}}, "noise"),
        ({"learner_options": {"bogus": 1}}, "learner_options"),
        ({"controller_options": {"init": "xavier"}}, "init"),
        ({"controller_options": {"coupling": "odd"}}, "coupling"),
        ({"controller_options": {"bogus": 1}}, "controller_options"),
        ({"noise_sigma": -0.1}, "noise_sigma"),
    ],
)
def test_validate_names_the_field(change, field):
    spec = dataclasses.replace(_spec("imc_vanilla"), **change)
    with pytest.raises(ValueError, match=field):
        spec.validate()
    with pytest.raises(ValueError, match=field):
        run_experiment(spec)


def test_body_yaml_overrides_name_and_spec_round_trip():
    from robots.body import load_body

    text = load_body("gecko").source
    spec = _spec("open_loop", body="mine", body_yaml=text, trials=1)
    rec = next(run_experiment(spec))
    assert len(rec.params) == 13
    assert ExperimentSpec.from_dict(spec.to_dict()) == spec
    with pytest.raises(ValueError, match="unknown"):
        ExperimentSpec.from_dict({**spec.to_dict(), "colour": 1})


def test_options_reach_the_cpg_and_the_imc():
    spec = _spec("imc_vanilla", trials=1, controller_options={
        "integrator": "exact", "coupling": "symmetric", "init": "thesis", "impl": "torch"})
    rec = next(run_experiment(spec))
    base = next(run_experiment(_spec("imc_vanilla", trials=1)))
    assert rec.params == base.params and rec.fitness != base.fitness


def test_describe_gives_provenance():
    from workers.experiment import describe

    d = describe(_spec("imc_reservoir"))
    facts = (d["body"], d["hinges"], d["cpg_parameters"], d["control_steps"])
    assert facts == ("spider", 8, 18, 16)
    assert len(d["neighbour_pairs"]) == 10 and len(d["mjcf_sha256"]) == 64
    assert d["versions"]["torch"].startswith("2.13")


def test_resume_past_the_lhs_phase_with_thesis_defaults():
    spec = ExperimentSpec(body="gecko", controller="imc_reservoir", seed=9, trials=54,
                          trial_seconds=2.0)
    full = list(run_experiment(spec))
    assert len(full) == 54
    resumed = list(run_experiment(spec, full[:51], full[50].checkpoint))
    assert [r.number for r in resumed] == [52, 53, 54]
    for a, b in zip(full[51:], resumed, strict=True):
        _same(a, b)
