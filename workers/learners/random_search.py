"""The baseline: the same Latin hypercube start as BO, then uniform random samples."""

from __future__ import annotations

import numpy as np

from workers import seeding
from workers.learners.lhs import latin_hypercube


class RandomLearner:
    """Uniform random search after ``n_init`` LHS samples.

    Args:
        d: dimension.
        seed: the experiment's seed.
        n_init: number of initial LHS samples (shared design with the BO learner).
    """

    name = "random"

    def __init__(self, d: int, seed: int, n_init: int = 50) -> None:
        if n_init < 1:
            raise ValueError(f"learner_options.n_init must be >= 1, got {n_init}")
        self.d = int(d)
        self.seed = int(seed)
        self.n_init = int(n_init)
        self.initial = latin_hypercube(self.n_init, self.d, seeding.generator(seed, "lhs"))

    def propose(self, number: int, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """LHS sample ``number`` while ``number <= n_init``, else uniform in [0, 1]^d."""
        if number < 1:
            raise ValueError(f"trial numbers start at 1, got {number}")
        if number <= self.n_init:
            return self.initial[number - 1].copy()
        return seeding.generator(self.seed, "random", number).uniform(size=self.d)
