"""Every condition of the grid sorts in order and has a label and colour of its own."""

from __future__ import annotations

from itertools import product

from service.analysis.labels import (
    condition_colour,
    condition_label,
    controller_label,
    learner_hatch,
    learner_linestyle,
    naming,
    noise_text,
)
from service.analysis.rows import condition_sort_key
from workers.controllers import CONTROLLERS

LEARNERS = ("bo", "random", "local")


def test_conditions_sort_in_the_grids_order():
    shuffled = sorted(product(reversed(CONTROLLERS), reversed(LEARNERS)))
    ordered = sorted(shuffled, key=condition_sort_key)
    assert ordered == list(product(CONTROLLERS, LEARNERS))
    # unknown names come after the known ones, by name
    assert sorted(
        [("zz", "bo"), ("aa", "bo"), ("imc_reservoir_residual", "bo")], key=condition_sort_key
    ) == [
        ("imc_reservoir_residual", "bo"),
        ("aa", "bo"),
        ("zz", "bo"),
    ]
    assert sorted([("open_loop", "x"), ("open_loop", "local")], key=condition_sort_key)[0] == (
        "open_loop",
        "local",
    )


def test_every_condition_has_its_own_label_and_colour():
    conditions = list(product(CONTROLLERS, LEARNERS, ["", "residual", "beta4"]))
    named = naming(conditions)
    assert named.learner and named.variant
    labels = [condition_label(c, named) for c in conditions]
    colours = [condition_colour(c, named.variant_index(c[2])) for c in conditions]
    assert len(set(labels)) == len(conditions) == 54
    assert len(set(colours)) == 54
    assert condition_label(("imc_vanilla", "bo", "residual"), named) == \
        "IMC vanilla (bo, residual)"
    # what does not vary is not named
    one = naming([("open_loop", "bo", ""), ("imc_vanilla", "bo", "")])
    assert condition_label(("imc_vanilla", "bo", ""), one) == "IMC vanilla"
    assert len({controller_label(c) for c in CONTROLLERS}) == 6
    assert controller_label("imc_reservoir_residual") == "IMC reservoir residual"
    assert controller_label("p_feedback") == "P feedback"
    # the thesis' colours stay for BO; random search gets another shade
    assert condition_colour(("open_loop", "bo")) == "#1f77b4"
    assert condition_colour(("open_loop", "random")) != condition_colour(("open_loop", "bo"))
    assert condition_colour(("imc_vanilla", "local")) != condition_colour(("imc_vanilla", "bo"))


def test_learners_differ_in_line_and_hatch():
    assert len({learner_linestyle(x) for x in LEARNERS}) == 3
    assert len({learner_hatch(x) for x in LEARNERS}) == 3


def test_noise_text():
    assert noise_text(0.05, 5) == "noise sigma 0.05, 5 repeats"
    assert noise_text(0.1, 1) == "noise sigma 0.1, 1 repeat"
    assert noise_text(None, 0) == "noise sigma unknown, 0 repeats"
