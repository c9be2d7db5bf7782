"""Grid creation: derived seeds, validation that writes nothing, custom bodies."""

from __future__ import annotations

import pytest

from db import store
from service import catalog, grids
from service.errors import Conflict, InvalidInput, NotFound
from service.nursery import Nursery
from tests.service.support import FakeLauncher, settings_for

SNAKE3 = """
name: tiny
core:
  front:
    type: hinge
    rotation: 0
"""


@pytest.fixture
def nursery(tmp_path):
    n = Nursery(settings_for(tmp_path, max_grid_experiments=12), launcher=FakeLauncher())
    yield n
    n.close()


def _create(n, **kw):
    args = dict(
        name="g", bodies=["spider"], controllers=["open_loop"], runs=2, trials=3,
        trial_seconds=1.0, seed=7,
    )
    args.update(kw)
    return grids.create_grid(n.db, n.settings, **args)


def _count(n):
    with n.db.session(write=False) as s:
        return store.list_experiments(s)[1], store.list_grids(s)[1]


def test_derive_seed_documented_rule():
    import hashlib

    want = int.from_bytes(hashlib.sha256(b"nursery-grid:7:spider:1").digest()[:4], "big")
    assert grids.derive_seed(7, "spider", 1) == want & 0x7FFFFFFF
    assert grids.derive_seed(7, "spider", 0) != grids.derive_seed(7, "spider", 1)
    assert grids.derive_seed(7, "spider", 0) != grids.derive_seed(8, "spider", 0)


def test_one_experiment_per_combination_seeds_shared_across_controllers(nursery):
    gid, ids = _create(nursery, controllers=["open_loop", "imc_vanilla"], learners=["bo", "random"])
    assert len(ids) == 1 * 2 * 2 * 2
    with nursery.db.session(write=False) as s:
        exps = store.list_experiments(s, grid_id=gid)[0]
    combos = {(e.body, e.controller, e.learner, e.run) for e in exps}
    assert len(combos) == 8
    for e in exps:
        assert e.seed == grids.derive_seed(7, e.body, e.run)
        assert e.state == "queued" and e.trials_total == 3
        assert e.provenance["seed"] == e.seed
        assert len(e.provenance["mjcf_sha256"]) == 64
        assert "mujoco" in e.provenance["service"]["versions"]


@pytest.mark.parametrize(
    ("kw", "loc"),
    [
        ({"bodies": ["spider", "nobody"]}, ("body", "bodies", 1)),
        ({"controllers": ["pid"]}, ("body", "controllers", 0)),
        ({"learners": ["cmaes"]}, ("body", "learners", 0)),
        ({"runs": 0}, ("body", "runs")),
        ({"trials": 10_001}, ("body", "trials")),
        ({"trial_seconds": 0}, ("body", "trial_seconds")),
        ({"trial_seconds": 1.1}, ("body", "trial_seconds")),
        ({"runs": 13}, ("body", "runs")),  # 13 experiments > cap of 12
        ({"learner_options": {"nope": 1}}, ("body", "learner_options")),
        ({"controller_options": {"nope": 1}}, ("body", "controller_options")),
        ({"bodies": ["spider", "spider"]}, ("body", "bodies", 1)),
    ],
)
def test_rejected_grid_names_field_and_writes_nothing(nursery, kw, loc):
    with pytest.raises(InvalidInput) as ei:
        _create(nursery, **kw)
    assert ei.value.loc == loc
    assert ei.value.msg
    assert _count(nursery) == (0, 0)


def test_custom_body_usable_in_grid(nursery):
    with nursery.db.session() as s:
        d = catalog.add_body(s, "tiny", SNAKE3)
    assert d["hinges"] == 1 and not d["builtin"]
    gid, ids = _create(nursery, bodies=["tiny", "gecko"], runs=1)
    with nursery.db.session(write=False) as s:
        e = store.get_experiment(s, ids[0])
        assert e.body == "tiny" and e.body_yaml == SNAKE3
        assert store.get_experiment(s, ids[1]).body_yaml is None


def test_invalid_custom_body_names_module_and_writes_nothing(nursery):
    bad = "core:\n  front:\n    type: hinge\n    front:\n      type: wheel\n"
    with pytest.raises(InvalidInput) as ei:
        with nursery.db.session() as s:
            catalog.add_body(s, "bad", bad)
    assert ei.value.loc == ("body", "yaml")
    assert "core.front.front" in ei.value.msg
    with nursery.db.session(write=False) as s:
        assert store.list_custom_bodies(s) == []


def test_body_names_taken_or_malformed(nursery):
    # a builtin's name is taken (a conflict); a malformed name is bad input
    with pytest.raises(Conflict, match="builtin body is named 'spider'"):
        with nursery.db.session() as s:
            catalog.add_body(s, "spider", SNAKE3)
    for name in ("has space", ""):
        with pytest.raises(InvalidInput):
            with nursery.db.session() as s:
                catalog.add_body(s, name, SNAKE3)


def test_grid_not_found(nursery):
    with pytest.raises(NotFound):
        grids.grid_public(nursery.db, 99)
