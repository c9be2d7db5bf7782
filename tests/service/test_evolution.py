"""Evolution runs in the service: the spec's validation, newborns fixed by the seed,
selection as pure functions, and generations advanced over a fake launcher."""

from __future__ import annotations

import math

import numpy as np
import pytest

from db import evolution_store as es
from service import evolution as ev
from service.errors import Conflict, InvalidInput, NotFound
from service.nursery import Nursery
from tests.service.support import FakeLauncher, settings_for, wait_for

BASE = {
    "name": "e", "seed": 3, "initial": {"random": 3, "max_modules": 6}, "mu": 2,
    "lambda": 2, "generations": 3, "tournament": 2, "crossover_probability": 0.5,
    "learning": {"controller": "open_loop", "learner": "random", "trials": 3,
                 "trial_seconds": 1.0},
}


def spec(**kw):
    return ev.validate_spec({**BASE, **kw})


# ------------------------------------------------------------------ validation


def test_defaults_filled_in():
    s = spec()
    assert s["selection"] == "plus" and s["fitness"] == {"kind": "best"}
    assert s["initial"]["random"] == 3 and s["initial"]["max_modules"] == 6
    assert s["initial"]["max_hinges"] == s["limits"]["max_hinges"] == 12
    assert set(s["mutation_rates"]) == {"add_module", "remove_subtree", "rotate", "swap_type"}


@pytest.mark.parametrize("change, loc, words", [
    ({"mu": 0}, ("body", "mu"), "1..1000"),
    ({"mu": True}, ("body", "mu"), "integer"),
    ({"lambda": None}, ("body", "lambda"), "required"),
    ({"generations": 1001}, ("body", "generations"), "1..1000"),
    ({"selection": "best"}, ("body", "selection"), "plus or comma"),
    ({"selection": "comma", "mu": 3, "lambda": 2}, ("body", "lambda"), "must be >= mu"),
    ({"tournament": 0}, ("body", "tournament"), "1..1000"),
    ({"crossover_probability": 1.5}, ("body", "crossover_probability"), "<= 1.0"),
    ({"mutation_rates": {"grow": 1}}, ("body", "mutation_rates", "grow"), "unknown key"),
    ({"mutation_rates": {"rotate": -1}}, ("body", "mutation_rates", "rotate"), ">= 0.0"),
    ({"mutation_rates": {"rotate": 0}}, ("body", "mutation_rates"), "> 0"),
    ({"limits": {"max_modules": 1}}, ("body", "limits", "max_modules"), "2..256"),
    ({"limits": {"depth": 3}}, ("body", "limits", "depth"), "unknown key"),
    ({"initial": {"random": 0}}, ("body", "initial", "random"), "1..1000"),
    ({"initial": {"random": 2, "bodies": ["spider"]}}, ("body", "initial"), "random: N"),
    ({"initial": {"random": 2, "max_hinges": 0}}, ("body", "initial", "max_hinges"), "1..64"),
    ({"initial": {"bodies": ["spider", "nobody"]}}, ("body", "initial", "bodies", 1),
     "unknown body 'nobody'"),
    ({"fitness": "worst"}, ("body", "fitness"), "mean_last"),
    ({"fitness": {"mean_last": 4}}, ("body", "fitness", "mean_last"), "1..3"),
    ({"learning": {"controller": "pid"}}, ("body", "learning", "controller"), "unknown"),
    ({"learning": {"learner": "ga"}}, ("body", "learning", "learner"), "unknown learner"),
    ({"learning": {"trials": 0}}, ("body", "learning", "trials"), "1..10000"),
    ({"learning": {"trial_seconds": 0}}, ("body", "learning", "trial_seconds"), "> 0.0"),
    ({"learning": {"servo": "stepper"}}, ("body", "learning", "servo"), "stepper"),
    ({"learning": {"budget": 3}}, ("body", "learning", "budget"), "unknown key"),
    ({"colour": "red"}, ("body", "colour"), "unknown key"),
    ({"name": ""}, ("body", "name"), "1..200"),
])
def test_every_bad_field_named(change, loc, words):
    with pytest.raises(InvalidInput) as e:
        spec(**change)
    assert e.value.loc == loc, e.value
    assert words in e.value.msg


def test_caps_on_experiments_and_trials(tmp_path):
    settings = settings_for(tmp_path, max_grid_experiments=6)
    with pytest.raises(InvalidInput) as e:
        ev.validate_spec(BASE, settings)  # 3 + 2 * 2 = 7 experiments
    assert e.value.loc == ("body", "generations") and "7 experiments" in e.value.msg
    with pytest.raises(InvalidInput) as e:
        ev.validate_spec(BASE, settings_for(tmp_path, max_grid_trials=20))
    assert e.value.loc == ("body", "learning", "trials") and "21 trials" in e.value.msg


# ------------------------------------------------------------------ determinism


def _parents(s):
    drawn = ev.draw_initial(s, resolve=None)
    return [(10 + i, d["data"], float(i)) for i, d in enumerate(drawn)]


def test_newborns_fixed_by_seed_and_generation():
    s = spec()
    first = ev.draw_newborns(s, 1, _parents(s))
    again = ev.draw_newborns(s, 1, _parents(s))
    assert first == again
    other_generation = ev.draw_newborns(s, 2, _parents(s))
    other_seed = ev.draw_newborns(spec(seed=4), 1, _parents(s))
    assert [d["data"] for d in first] != [d["data"] for d in other_generation]
    assert [d["data"] for d in first] != [d["data"] for d in other_seed]
    assert [d["data"]["name"] for d in first] == ["g1-0", "g1-1"]
    for d in first:
        assert set(d["parents"]) <= {10, 11, 12} and d["operator"]


def test_initial_random_bodies_respect_their_limits():
    drawn = ev.draw_initial(spec(initial={"random": 5, "max_modules": 4}), resolve=None)
    assert len(drawn) == 5
    from robots.body import parse_body

    assert all(len(parse_body(d["data"]).modules) <= 4 for d in drawn)
    assert ev.draw_initial(spec(), None) == ev.draw_initial(spec(), None)


def test_individual_seed_rule():
    import hashlib

    want = int.from_bytes(hashlib.sha256(b"nursery-evolution:3:1:0").digest()[:4], "big")
    assert ev.individual_seed(3, 1, 0) == want & 0x7FFFFFFF
    assert ev.individual_seed(3, 1, 0) != ev.individual_seed(3, 1, 1)


# ------------------------------------------------------------------ selection


def test_survivors_fittest_failed_last_ties_to_the_older():
    pool = [(1, 0.5), (2, None), (3, 2.0), (4, 0.5), (5, -1.0)]
    assert ev.select_survivors(pool, 3) == [3, 1, 4]
    assert ev.select_survivors(pool, 5)[-1] == 2


def test_plus_keeps_parents_comma_only_newborns():
    parents, newborns = [(1, 9.0), (2, 8.0)], [(3, 1.0), (4, 2.0)]
    plus = ev.select_survivors(ev.selection_pool("plus", parents, newborns), 2)
    comma = ev.select_survivors(ev.selection_pool("comma", parents, newborns), 2)
    assert plus == [1, 2] and comma == [4, 3]


def test_tournament_takes_the_fittest_of_its_draws():
    pool = [(1, 1.0), (2, 3.0), (3, 2.0)]
    rng = np.random.default_rng(0)
    idx = np.random.default_rng(0).integers(3, size=2)
    assert ev.tournament(rng, pool, 2) == ev.select_survivors([pool[i] for i in idx], 1)[0]
    # a tournament as large as the pool, drawn many times, almost always finds the best
    wins = [ev.tournament(np.random.default_rng(s), pool, 1) for s in range(300)]
    assert {1, 2, 3} == set(wins)  # size 1 is uniform: every member wins sometimes
    big = [ev.tournament(np.random.default_rng(s), pool, 30) for s in range(50)]
    assert set(big) == {2}


# ------------------------------------------------------------------ over the dispatcher


@pytest.fixture
def nursery(tmp_path):
    n = Nursery(settings_for(tmp_path), launcher=FakeLauncher())
    yield n
    n.close()


def _individuals(n, eid):
    return ev.individuals(n.db, eid, limit=1000)[0]


def test_generations_advance_to_completion(nursery):
    eid = ev.create_evolution(nursery.db, nursery.settings, BASE)
    first = _individuals(nursery, eid)
    assert [(i["generation"], i["operator"]) for i in first] == [(0, "random")] * 3
    assert ev.advance(nursery.db, eid) is False  # nothing has run yet
    nursery.start()
    wait_for(lambda: ev.evolution_public(nursery.db, eid)["state"] == "completed", 60)
    evo = ev.evolution_public(nursery.db, eid)
    inds = _individuals(nursery, eid)
    assert [i["generation"] for i in inds] == [0, 0, 0, 1, 1, 2, 2]
    assert all(i["fate"] == "learned" and math.isfinite(i["fitness"]) for i in inds)
    # each fitness is its experiment's best trial
    from service.experiments import get_experiment

    for i in inds:
        assert i["fitness"] == get_experiment(nursery.db, i["experiment_id"])["best_fitness"]
    # plus selection: the final parents are the two fittest of everything
    ranked = ev.select_survivors([(i["id"], i["fitness"]) for i in inds], 2)
    assert evo["parents"] == ranked
    assert [g["individuals"] for g in evo["per_generation"]] == [3, 2, 2]
    g0 = [i["fitness"] for i in inds if i["generation"] == 0]
    assert evo["per_generation"][0]["fitness"]["best"] == max(g0)
    assert evo["progress"] == {"generations_done": 3, "generations": 3}
    # newborns came from the stored parents, as drawn again from the seed
    lin = ev.lineage(nursery.db, eid, inds[-1]["id"])
    assert lin[0]["id"] == inds[-1]["id"] and lin[-1]["generation"] == 0
    assert ev.advance(nursery.db, eid) is False  # idempotent once complete


def test_a_failed_experiment_counts_minus_infinity(nursery):
    nursery._launcher.fail_at = {1: 100}  # every launch dies before its first trial
    nursery.settings.max_retries = 0
    eid = ev.create_evolution(nursery.db, nursery.settings, {**BASE, "generations": 1})
    nursery.start()
    wait_for(lambda: ev.evolution_public(nursery.db, eid)["state"] == "completed", 60)
    inds = _individuals(nursery, eid)
    assert {i["fate"] for i in inds} == {"failed"}
    assert all(i["fitness"] is None and "WorkerCrashedError" in i["reason"] for i in inds)


def test_cancel_and_resume_reach_its_experiments(nursery):
    eid = ev.create_evolution(nursery.db, nursery.settings, BASE)
    assert ev.cancel(nursery.db, eid)["state"] == "cancelled"
    assert {i["experiment_state"] for i in _individuals(nursery, eid)} == {"cancelled"}
    with pytest.raises(Conflict):
        ev.cancel(nursery.db, eid)
    assert ev.advance(nursery.db, eid) is False  # a cancelled evolution does not move
    assert ev.resume(nursery.db, eid)["state"] == "running"
    assert {i["experiment_state"] for i in _individuals(nursery, eid)} == {"queued"}
    with pytest.raises(Conflict):
        ev.resume(nursery.db, eid)
    with pytest.raises(NotFound):
        ev.cancel(nursery.db, 999)


def test_a_step_redone_draws_nothing_new(nursery):
    """Two advances of one ended generation: the second finds it moved and adds none."""
    eid = ev.create_evolution(nursery.db, nursery.settings, BASE)
    with nursery.db.session() as s:
        for ind, *_ in es.members(s, eid, 0):
            from db import store

            store.transition(s, ind.experiment_id, ["queued"], "completed", best_fitness=1.0)
    assert ev.advance(nursery.db, eid) is True
    assert ev.advance(nursery.db, eid) is False
    assert len(_individuals(nursery, eid)) == 5
