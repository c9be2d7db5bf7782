"""Equations 5-8 on cases worked out by hand."""

from __future__ import annotations

import math

import pytest

from robots.fitness import angular_deviation, directed_fitness


def test_straight_ahead_scores_the_squared_distance() -> None:
    f = directed_fitness((0, 0), (2, 0))
    assert (f.fitness, f.d_dir, f.d_dev) == pytest.approx((4.0, 2.0, 0.0))


def test_sideways_is_pure_deviation() -> None:
    f = directed_fitness((0, 0), (0, 1.5))
    assert f.d_dir == pytest.approx(0.0, abs=1e-12)
    assert f.d_dev == pytest.approx(1.5)
    assert f.fitness == pytest.approx(-2.25)


def test_backwards_is_punished_by_its_square() -> None:
    f = directed_fitness((1, 1), (-1, 1))
    assert (f.fitness, f.d_dir, f.d_dev) == pytest.approx((-4.0, -2.0, 0.0), abs=1e-12)


def test_45_degrees_cancels() -> None:
    f = directed_fitness((0, 0), (1, 1))
    assert f.d_dir == pytest.approx(1.0)
    assert f.d_dev == pytest.approx(1.0)
    assert f.fitness == pytest.approx(0.0, abs=1e-12)


def test_no_motion_scores_zero() -> None:
    f = directed_fitness((0.3, -0.2), (0.3, -0.2))
    assert (f.fitness, f.d_dir, f.d_dev) == (0.0, 0.0, 0.0)


def test_target_is_relative_to_the_initial_heading() -> None:
    # facing +y (heading 90 degrees) and walking along +y is straight ahead
    f = directed_fitness((0, 0), (0, 3), start_heading=math.pi / 2)
    assert (f.fitness, f.d_dir, f.d_dev) == pytest.approx((9.0, 3.0, 0.0), abs=1e-12)
    # a target 90 degrees to the left of a robot facing +x is +y
    f = directed_fitness((0, 0), (0, 3), target_direction=math.pi / 2)
    assert f.fitness == pytest.approx(9.0)


def test_eq5_wraps_around() -> None:
    assert angular_deviation(0.1, 2 * math.pi - 0.1) == pytest.approx(0.2)
    assert angular_deviation(-3.0, 3.0) == pytest.approx(2 * math.pi - 6.0)
    assert 0 <= angular_deviation(1.0, -2.5) <= math.pi
