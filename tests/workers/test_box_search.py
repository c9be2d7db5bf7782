"""The refinement's optimiser: a projected L-BFGS per start, many starts in one batch."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from workers.learners.acq_check import reference_maximum
from workers.learners.acquisition import UCB
from workers.learners.bo import BOOptions
from workers.learners.box_search import maximise_in_box
from workers.learners.gp import GPPosterior, build_gp
from workers.learners.maximiser import refine


def _bowl(centre: np.ndarray, weights: np.ndarray):
    """``-sum w (z - centre)^2`` row by row: its box maximum is ``clip(centre, 0, 1)``."""

    def value_and_grad(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        diff = z - centre
        return -(weights * diff * diff).sum(axis=1), -2.0 * weights * diff

    return value_and_grad


def test_it_finds_each_starts_maximum_on_a_bound_and_inside() -> None:
    rng = np.random.default_rng(0)
    d = 6
    centre = np.array([0.3, -0.4, 1.7, 0.5, 0.999, 0.0])  # two outside, two on the edge
    weights = rng.uniform(0.5, 20.0, d)  # badly scaled: steepest ascent alone zigzags
    starts = rng.uniform(size=(5, d))
    f = _bowl(centre, weights)
    found = maximise_in_box(f, starts, 50)
    best = np.tile(np.clip(centre, 0.0, 1.0), (5, 1))
    # it stops once a step gains less than 1e-7: the value that close, the point to ~1e-4
    np.testing.assert_allclose(found.value, f(best)[0], atol=1e-6)
    np.testing.assert_allclose(found.x, best, atol=1e-3)
    assert np.all(found.x[:, [1, 2]] == best[:, [1, 2]])  # held on the bounds exactly
    assert found.x.min() >= 0.0 and found.x.max() <= 1.0
    assert found.evaluations < 50  # curvature learnt: far fewer than one per coordinate step


def test_a_start_gets_the_same_answer_alone_as_in_a_batch() -> None:
    rng = np.random.default_rng(1)
    centres = rng.uniform(-0.2, 1.2, (4, 5))
    weights = rng.uniform(1.0, 10.0, 5)

    def rows(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # each row its own bowl; the batch passes the rows of the starts still moving,
        # so tell them apart by where they are (every start stays in its own quadrant)
        which = np.argmin(((z[:, None, :] - centres[None]) ** 2).sum(-1), axis=1)
        diff = z - centres[which]
        return -(weights * diff * diff).sum(axis=1), -2.0 * weights * diff

    starts = np.clip(centres + rng.normal(0.0, 0.02, centres.shape), 0.0, 1.0)
    batch = maximise_in_box(rows, starts, 30)
    for i in range(len(starts)):
        alone = maximise_in_box(rows, starts[i : i + 1], 30)
        np.testing.assert_array_equal(alone.x[0], batch.x[i])


def test_no_point_is_worse_than_its_start_and_zero_iterations_change_nothing() -> None:
    rng = np.random.default_rng(2)
    f = _bowl(np.full(4, 0.5), np.ones(4))
    starts = rng.uniform(size=(3, 4))
    still = maximise_in_box(f, starts, 0)
    np.testing.assert_array_equal(still.x, starts)
    assert still.evaluations == 1
    moved = maximise_in_box(f, starts, 20)
    assert np.all(moved.value >= f(starts)[0])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_refining_a_ucb_reaches_scipys_l_bfgs_b_maximum_from_the_same_start(seed: int) -> None:
    rng = np.random.default_rng(seed)
    d, n = 12, 120
    x = rng.uniform(size=(n, d))
    y = 5.0 * np.sin(3.0 * x).sum(axis=1) + rng.normal(0.0, 0.5, n)
    opts = BOOptions()
    ucb = UCB(GPPosterior(build_gp(torch.from_numpy(x), torch.from_numpy(y), opts)), opts.beta)
    best = np.argsort(-y)[:8]
    starts = np.clip(x[best] + rng.normal(0.0, 0.03, (8, d)), 0.0, 1.0)
    _, mine = refine(ucb, starts, 50)
    theirs = np.array([reference_maximum(ucb, s, 200) for s in starts])
    # the same local maximum from each start, to well below what matters to BO (0.5 %)
    np.testing.assert_allclose(mine, theirs, rtol=1e-5)
