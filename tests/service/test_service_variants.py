"""Variants as a grid axis: one experiment per variant, options merged, seeds paired,
bad variants refused with nothing stored."""

from __future__ import annotations

import pytest

from db import store
from service import grids
from service.errors import InvalidInput
from service.nursery import Nursery
from tests.service.support import FakeLauncher, settings_for


@pytest.fixture
def nursery(tmp_path):
    n = Nursery(settings_for(tmp_path, max_grid_experiments=40), launcher=FakeLauncher())
    yield n
    n.close()


def _create(n, **kw):
    args = dict(name="g", bodies=["spider", "gecko"], controllers=["imc_vanilla"], runs=2,
                trials=3, trial_seconds=1.0, seed=7,
                controller_options={"lr": 0.01, "weight_decay": 0.0001})
    args.update(kw)
    return grids.create_grid(n.db, n.settings, **args)


def _experiments(n, gid):
    with n.db.session(write=False) as s:
        return store.list_experiments(s, grid_id=gid)[0]


def test_one_experiment_per_variant_with_merged_options(nursery):
    gid, ids = _create(nursery, variants={
        "thesis": {},
        "residual": {"controller_options": {"residual": True, "lr": 0.001}, "servo": "revolve"},
    })
    exps = _experiments(nursery, gid)
    assert len(ids) == 2 * 2 * 2
    by_variant = {v: [e for e in exps if e.variant == v] for v in ("thesis", "residual")}
    assert all(len(v) == 4 for v in by_variant.values())
    thesis, residual = by_variant["thesis"][0], by_variant["residual"][0]
    assert thesis.controller_options == {"lr": 0.01, "weight_decay": 0.0001}
    assert thesis.servo == "position"
    # merged key by key over the grid's options; servo replaced
    assert residual.controller_options == {"lr": 0.001, "weight_decay": 0.0001, "residual": True}
    assert residual.servo == "revolve"
    # the servo changes the MJCF, so the provenance hashes differ between the variants
    assert thesis.provenance["mjcf_sha256"] != residual.provenance["mjcf_sha256"]


def test_variants_of_one_body_and_run_share_the_seed(nursery):
    gid, _ = _create(nursery, variants={"a": {}, "b": {"learner_options": {"beta": 4.0}}})
    seeds: dict[tuple[str, int], set[int]] = {}
    for e in _experiments(nursery, gid):
        seeds.setdefault((e.body, e.run), set()).add(e.seed)
        assert e.seed == grids.derive_seed(7, e.body, e.run)
    assert all(len(s) == 1 for s in seeds.values())
    assert len({next(iter(s)) for s in seeds.values()}) == 4  # but runs and bodies differ


def test_grid_without_variants_has_null_variant_and_no_variants_field(nursery):
    gid, _ = _create(nursery)
    assert {e.variant for e in _experiments(nursery, gid)} == {None}
    assert grids.grid_public(nursery.db, gid)["variants"] == []


def test_list_form_keeps_order_and_is_stored_on_the_grid(nursery):
    gid, _ = _create(nursery, variants=[{"name": "z"}, {"name": "a", "servo": "revolve"}])
    assert grids.grid_public(nursery.db, gid)["variants"] == [
        {"name": "z"}, {"name": "a", "servo": "revolve"}]


@pytest.mark.parametrize(("variants", "loc", "words"), [
    ([{"name": "a"}, {"name": "a"}], ("body", "variants", 1), "appears twice"),
    ({"a": {"colour": 1}}, ("body", "variants", "a", "colour"), "unknown variant key"),
    ({"a": {"body": "gecko"}}, ("body", "variants", "a", "body"), "cannot set 'body'"),
    ({"a": {"seed": 3}}, ("body", "variants", "a", "seed"), "cannot set 'seed'"),
    ({"a b": {}}, ("body", "variants", "a b"), "must be 1-40"),
    ({}, ("body", "variants"), "at least one"),
    ({"a": {"controller_options": {"lr": -1}}}, ("body", "variants", "a", "controller_options"),
     "variant 'a'"),
    ({"a": {"servo": "hydraulic"}}, ("body", "variants", "a", "servo"), "variant 'a'"),
])
def test_bad_variants_are_refused_and_nothing_is_stored(nursery, variants, loc, words):
    with pytest.raises(InvalidInput) as info:
        _create(nursery, variants=variants)
    assert info.value.loc == loc
    assert words in info.value.msg
    with nursery.db.session(write=False) as s:
        assert store.list_grids(s)[1] == 0
        assert store.list_experiments(s)[1] == 0


def test_variants_count_against_the_experiment_cap(nursery):
    with pytest.raises(InvalidInput, match="exceeds the cap of 40"):
        _create(nursery, runs=4, variants={k: {} for k in "abcd"}, bodies=["spider", "gecko"],
                controllers=["imc_vanilla", "open_loop"])


def test_budget_warning_when_bo_never_leaves_its_initial_samples(nursery):
    gid, _ = _create(nursery, learners=["bo", "random"], trials=30,
                     variants={"short": {}, "real": {"learner_options": {"n_init": 10}}})
    warnings = grids.grid_public(nursery.db, gid)["warnings"]
    assert len(warnings) == 1
    assert "'bo' (variant 'short')" in warnings[0] and "n_init 50" in warnings[0]
    gid2, _ = _create(nursery, trials=30, learner_options={"n_init": 10})
    assert grids.grid_public(nursery.db, gid2)["warnings"] == []
