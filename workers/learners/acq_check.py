"""How close a BO proposal comes to the maximum of its own acquisition.

A reference maximum is found by a search far longer than the learner's: many more
Sobol points, shells at more radii around more observed points, and L-BFGS-B from the
best 64 of them, each by SciPy's L-BFGS-B: an optimiser independent of the learner's
own, so a shared mistake cannot hide a miss. Used by the tests and by
``bench/science_bo.py``.
"""

from __future__ import annotations

import numpy as np
import torch
from scipy.optimize import minimize

from workers.learners.acquisition import UCB
from workers.learners.bo import BOLearner, BOOptions
from workers.learners.maximiser import SweepAndRefine

LONG_SEARCH = BOOptions(n_candidates=16384, n_local=32,
                        shell_radii=(0.01, 0.02, 0.035, 0.05, 0.075, 0.1, 0.15, 0.2, 0.3, 0.45),
                        shell_points=128, n_starts=64, refine_steps=200)


def acquisition_gap(learner: BOLearner, number: int, x: np.ndarray,
                    y: np.ndarray) -> tuple[float, float]:
    """``(UCB of the learner's proposal, UCB of the long search's best point)``.

    Args:
        learner: a BO learner (its options set the GP and beta).
        number: the trial number proposed for (picks the random streams).
        x: ``(n, d)`` observed points.
        y: ``(n,)`` their fitnesses.
    """
    proposal = learner.propose(number, x, y)
    targets = learner.targets(y)
    ucb = learner.acquisition(x, targets)
    mine = float(ucb.batch(torch.from_numpy(proposal).reshape(1, -1))[0])
    longer = SweepAndRefine.from_options(LONG_SEARCH)
    cand = longer.candidates(learner.d, learner.seed + 1, number, x, targets)
    values = ucb.batch(cand)
    best = float(values.max())
    for i in torch.argsort(values, descending=True)[: LONG_SEARCH.n_starts].tolist():
        best = max(best, reference_maximum(ucb, cand[i].numpy(), LONG_SEARCH.refine_steps))
    return mine, max(best, mine)


def reference_maximum(ucb: UCB, start: np.ndarray, iterations: int) -> float:
    """The UCB at SciPy's L-BFGS-B local maximum from one ``(d,)`` start in [0, 1]^d
    (the gradient written out), never below the start's."""

    def negative(z: np.ndarray) -> tuple[float, np.ndarray]:
        v, g = ucb.value_and_grad(z.reshape(1, -1))
        return -float(v[0]), -g[0]

    start = np.clip(np.asarray(start, dtype=np.float64), 0.0, 1.0)
    res = minimize(negative, start, jac=True, method="L-BFGS-B",
                   bounds=[(0.0, 1.0)] * start.size, options={"maxiter": int(iterations)})
    points = torch.from_numpy(np.vstack([np.clip(res.x, 0.0, 1.0), start]))
    with torch.no_grad():
        return float(ucb(points).max())
