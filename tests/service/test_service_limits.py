"""The service refuses bad input early and stores nothing: YAML bombs, bodies over the
module cap, names with a trailing newline, options out of range or of the wrong kind."""

from __future__ import annotations

import math
import time

import pytest
from pydantic import ValidationError

from db import store
from robots.body import MAX_BODY_MODULES, MAX_BODY_MODULES_CEILING
from service import catalog, grids
from service.errors import InvalidInput
from service.nursery import Nursery
from service.settings import Settings
from tests.robots.test_limits import billion_laughs, comb
from tests.service.support import FakeLauncher, settings_for

TINY = "core:\n  front: {type: hinge}\n"


@pytest.fixture
def nursery(tmp_path):
    n = Nursery(settings_for(tmp_path, max_grid_experiments=12), launcher=FakeLauncher())
    yield n
    n.close()


def _counts(n):
    with n.db.session(write=False) as s:
        return (store.list_experiments(s)[1], store.list_grids(s)[1],
                len(store.list_custom_bodies(s)))


def test_the_billion_laughs_body_is_refused_fast_and_not_stored(nursery) -> None:
    t0 = time.perf_counter()
    with pytest.raises(InvalidInput) as info, nursery.db.session() as s:
        catalog.add_body(s, "lol", billion_laughs())
    assert time.perf_counter() - t0 < 2.0
    assert info.value.loc == ("body", "yaml")
    assert "line " in info.value.msg and "aliases expanded" in info.value.msg
    assert _counts(nursery) == (0, 0, 0)


@pytest.mark.parametrize("name", ["okname\n", "ok\nname", "", " ok", "a" * 65, None])
def test_a_body_name_is_matched_whole(nursery, name) -> None:
    with pytest.raises(InvalidInput) as info, nursery.db.session() as s:
        catalog.add_body(s, name, TINY)
    assert info.value.loc == ("body", "name")
    assert _counts(nursery) == (0, 0, 0)


def test_the_module_cap_and_its_setting(nursery) -> None:
    assert Settings().max_body_modules == MAX_BODY_MODULES
    with pytest.raises(InvalidInput, match=f"at most {MAX_BODY_MODULES}"), \
            nursery.db.session() as s:
        catalog.add_body(s, "big", comb(51, 2))  # 257 modules
    assert _counts(nursery) == (0, 0, 0)
    with nursery.db.session() as s:
        d = catalog.add_body(s, "big", comb(51, 2), max_modules=300)
    assert d["modules"] == 257
    # stored under a higher cap, it stays usable in a grid
    gid, ids = grids.create_grid(nursery.db, nursery.settings, name="g", bodies=["big"],
                                 controllers=["open_loop"], runs=1, trials=1,
                                 trial_seconds=1.0, seed=0)
    assert len(ids) == 1


@pytest.mark.parametrize("value", [0, MAX_BODY_MODULES_CEILING + 1])
def test_the_module_cap_setting_is_bounded(value) -> None:
    with pytest.raises(ValidationError):
        Settings(max_body_modules=value)


def _create(n, **kw):
    args = dict(name="g", bodies=["spider"], controllers=["imc_vanilla", "p_feedback"],
                runs=1, trials=3, trial_seconds=1.0, seed=7)
    args.update(kw)
    return grids.create_grid(n.db, n.settings, **args)


@pytest.mark.parametrize(
    ("kw", "loc", "words"),
    [
        ({"learner_options": {"n_candidates": 10**9}}, "learner_options", "1..65536"),
        ({"learner_options": {"n_candidates": 1e9}}, "learner_options", "an integer"),
        ({"learner_options": {"n_init": True}}, "learner_options", "an integer"),
        ({"learner_options": {"beta": math.inf}}, "learner_options", "[0, 10000]"),
        ({"learner_options": {"noise": 0.0}}, "learner_options", "noise"),
        ({"learners": ["local"], "learner_options": {"sigma0": 2.0}}, "learner_options",
         "(0, 1]"),
        ({"controller_options": {"lr": float("1e999")}}, "controller_options", "(0, 1]"),
        ({"controller_options": {"lr": math.nan}}, "controller_options", "lr"),
        ({"controller_options": {"beta2": 1.0}}, "controller_options", "[0, 1)"),
        ({"controller_options": {"weight_decay": True}}, "controller_options", "weight_decay"),
        ({"controller_options": {"gain": 1e6}}, "controller_options", "[0, 10]"),
        ({"servo_options": {"kp": 1e4}}, "servo_options", "[0.01, 100]"),
        ({"servo_options": {"kp": True}}, "servo_options", "kp"),
        ({"servo": "revolve", "servo_options": {"p": math.inf}}, "servo_options", "p"),
        ({"variants": {"fast": {"controller_options": {"lr": math.inf}}}}, "variants", "lr"),
    ],
)
def test_a_bad_option_is_refused_and_nothing_stored(nursery, kw, loc, words) -> None:
    with pytest.raises(InvalidInput) as info:
        _create(nursery, **kw)
    assert loc in info.value.loc, info.value.loc
    assert words in info.value.msg, info.value.msg
    assert _counts(nursery) == (0, 0, 0)


def test_options_at_their_bounds_are_accepted(nursery) -> None:
    _, ids = _create(nursery, learner_options={"n_candidates": 65_536, "beta": 1e4},
                     controller_options={"lr": 1.0, "gain": 10},
                     servo_options={"kp": 100})
    assert len(ids) == 2
