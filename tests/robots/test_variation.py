"""Body variation: every random body and every operator's result is a valid body within
the limits, drawn only from the given generator; operators that cannot act say why."""

from __future__ import annotations

import numpy as np
import pytest

from robots.body import builtin_body_names, load_body, parse_body, parse_body_yaml
from robots.variation import (
    MUTATIONS,
    BodyLimits,
    CannotVary,
    body_data,
    crossover,
    mutate,
    random_body,
    remove_subtree,
    swap_type,
)

LIMITS = BodyLimits(max_modules=16, min_hinges=2, max_hinges=8, max_depth=6)


def assert_valid(offspring, limits: BodyLimits) -> None:
    """The offspring's data parses to the body it carries, and keeps the limits."""
    reparsed = parse_body(offspring.data)
    assert reparsed.modules == offspring.body.modules
    assert parse_body_yaml(offspring.yaml_text()).modules == offspring.body.modules
    assert limits.check(offspring.body) is None, limits.check(offspring.body)


def test_random_bodies_over_thousands_of_seeds_are_valid_and_within_limits() -> None:
    sizes, hinges = set(), set()
    for seed in range(1500):
        o = random_body(np.random.default_rng(seed), LIMITS)
        assert_valid(o, LIMITS)
        sizes.add(len(o.body.modules))
        hinges.add(o.body.hinge_count)
    # The generator covers the whole range the limits allow, not one shape.
    assert min(sizes) == LIMITS.min_hinges + 1 and max(sizes) == LIMITS.max_modules
    assert min(hinges) == LIMITS.min_hinges and max(hinges) == LIMITS.max_hinges


def test_random_body_is_a_function_of_the_generator_state() -> None:
    a = random_body(np.random.default_rng(7), LIMITS)
    b = random_body(np.random.default_rng(7), LIMITS)
    c = random_body(np.random.default_rng(8), LIMITS)
    assert a.yaml_text() == b.yaml_text()
    assert a.yaml_text() != c.yaml_text()


@pytest.mark.parametrize("operator", sorted(MUTATIONS))
def test_each_mutation_over_hundreds_of_parents_is_valid_or_says_why(operator: str) -> None:
    made = refused = 0
    for seed in range(600):
        rng = np.random.default_rng(seed)
        parent = random_body(rng, LIMITS)
        try:
            child = MUTATIONS[operator](parent.data, rng, LIMITS)
        except CannotVary as exc:
            assert exc.operator == operator and exc.reason
            refused += 1
            continue
        assert_valid(child, LIMITS)
        assert child.operator == operator and child.detail.startswith("core")
        assert child.yaml_text() != parent.yaml_text()
        # The parent is never changed in place.
        assert parse_body(parent.data).modules == parent.body.modules
        made += 1
    # Small parents (2 hinges at the minimum) refuse some removals and swaps, not most.
    assert made > 0.8 * (made + refused), (made, refused)


def test_each_mutation_changes_what_it_says() -> None:
    spider = body_data(load_body("spider"))
    base = parse_body(spider)
    for seed in range(50):
        rng = np.random.default_rng(seed)
        added = MUTATIONS["add_module"](spider, rng, BodyLimits(max_modules=30))
        assert len(added.body.modules) == len(base.modules) + 1
        removed = MUTATIONS["remove_subtree"](spider, rng, BodyLimits(max_modules=30))
        assert len(removed.body.modules) < len(base.modules)
        assert all(not m.path.startswith(removed.detail) for m in removed.body.modules)
        turned = MUTATIONS["rotate"](spider, rng, BodyLimits(max_modules=30))
        before = next(m for m in base.modules if m.path == turned.detail)
        after = next(m for m in turned.body.modules if m.path == turned.detail)
        assert after.rotation != before.rotation
        swapped = MUTATIONS["swap_type"](spider, rng, BodyLimits(max_modules=30))
        before = next(m for m in base.modules if m.path == swapped.detail)
        after = next(m for m in swapped.body.modules if m.path == swapped.detail)
        assert after.type.name != before.type.name


def test_crossover_over_hundreds_of_pairs_is_valid_and_takes_from_both() -> None:
    made = 0
    for seed in range(300):
        rng = np.random.default_rng(seed)
        a, b = random_body(rng, LIMITS), random_body(rng, LIMITS)
        try:
            child = crossover(a.data, b.data, rng, LIMITS)
        except CannotVary as exc:
            assert exc.reason
            continue
        assert_valid(child, LIMITS)
        place, donor = child.detail.split("<-")
        # The grafted subtree is the donor's, module for module.
        grafted = [m for m in child.body.modules if m.path.startswith(place)]
        donated = [m for m in b.body.modules if m.path.startswith(donor)]
        assert [(m.type.name, m.rotation) for m in grafted] == [
            (m.type.name, m.rotation) for m in donated]
        made += 1
    assert made > 250


def test_mutate_draws_operators_by_rate_and_falls_back_when_one_cannot_act() -> None:
    counts = dict.fromkeys(MUTATIONS, 0)
    for seed in range(400):
        rng = np.random.default_rng(seed)
        parent = random_body(rng, LIMITS)
        counts[mutate(parent.data, rng, {"add_module": 3.0, "rotate": 1.0}, LIMITS).operator] += 1
    assert counts["remove_subtree"] == counts["swap_type"] == 0
    assert counts["add_module"] > 2 * counts["rotate"] > 0
    # A full body cannot grow: mutate falls back to the other operator it was given.
    full = random_body(np.random.default_rng(0), LIMITS, modules=LIMITS.max_modules)
    assert len(full.body.modules) == LIMITS.max_modules
    out = mutate(full.data, np.random.default_rng(1), {"add_module": 1.0, "rotate": 1.0},
                 LIMITS)
    assert out.operator == "rotate"
    with pytest.raises(CannotVary, match="add_module"):
        mutate(full.data, np.random.default_rng(1), {"add_module": 1.0}, LIMITS)


def test_operators_refuse_what_they_cannot_do_with_a_reason() -> None:
    one_hinge = {"name": "stub", "core": {"front": {"type": "hinge"}}}
    with pytest.raises(CannotVary, match="fewer than 1 hinge"):
        remove_subtree(one_hinge, np.random.default_rng(0), BodyLimits())
    # A hinge whose child sits on a brick's side slot... a hinge has only a front slot, so
    # a brick with a left child cannot become a hinge; the lone hinge cannot become a
    # brick without leaving no hinge.
    side = {"name": "side", "core": {"front": {"type": "hinge"},
                                     "left": {"type": "brick", "left": {"type": "brick"}}}}
    with pytest.raises(CannotVary):
        swap_type(side, np.random.default_rng(0), BodyLimits(max_hinges=1))
    with pytest.raises(ValueError, match="unknown mutation operator"):
        mutate(one_hinge, np.random.default_rng(0), {"grow": 1.0})
    with pytest.raises(ValueError, match="not all zero"):
        mutate(one_hinge, np.random.default_rng(0), {"rotate": 0.0})


@pytest.mark.parametrize("field, value", [
    ("max_modules", 1), ("max_hinges", 65), ("min_hinges", 0), ("max_depth", 0),
    ("hinge_probability", 1.5), ("max_modules", True),
])
def test_limits_refuse_bad_values(field: str, value: object) -> None:
    with pytest.raises(ValueError, match=field):
        BodyLimits(**{field: value})


def test_body_data_round_trips_every_builtin_body() -> None:
    for name in builtin_body_names():
        body = load_body(name)
        assert parse_body(body_data(body)).modules == body.modules
