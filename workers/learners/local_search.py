"""A local-search baseline: a (1+1) evolution strategy with the one-fifth success rule.

With a lengthscale of 0.2 in 18-22 dimensions the thesis' GP knows little beyond its
nearest observed point, so its BO may behave like a search around the best point; a
claim that BO learns must therefore also beat a plain local search, not only random
sampling. After the same ``n_init`` Latin-hypercube samples as BO and random, the
parent is the best point so far; each trial perturbs it by ``sigma N(0, I)``
(reflected into [0, 1]^d). The step size follows Rechenberg's one-fifth rule in its
smooth form: times ``exp(1/3)`` after a success (a new best), times ``exp(-1/12)``
after a failure, so it stays put at a success rate of one in five.

Like every learner it is a pure function of ``(seed, number, X, Y)``: the parent and
the step size are replayed from the history on each call, which makes resume exact.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from workers import seeding
from workers.learners.base import clean_fitness
from workers.learners.lhs import latin_hypercube
from workers.ranges import Range

N_INIT_RANGE = Range(1, 10_000, integer=True)
"""``n_init`` of every learner (no grid has more trials)."""
SIGMA_RANGE = Range(0.0, 1.0, lo_open=True)
"""``sigma0``, ``sigma_min`` and ``sigma_max``, in units of a weight's [0, 1] range."""

SUCCESS_FACTOR = math.exp(1.0 / 3.0)
FAILURE_FACTOR = math.exp(-1.0 / 12.0)


@dataclass(frozen=True)
class LocalOptions:
    """Options of the local search.

    Attributes:
        n_init: initial Latin-hypercube samples (shared with BO and random), 1..10000.
        sigma0: initial step size, in units of the [0, 1] range of a weight, in (0, 1].
        sigma_min: smallest step size (the rule never shrinks it below), in (0, 1].
        sigma_max: largest step size, in (0, 1]; ``sigma_min <= sigma0 <= sigma_max``.
    """

    n_init: int = 50
    sigma0: float = 0.1
    sigma_min: float = 1e-3
    sigma_max: float = 0.5

    def validate(self) -> None:
        """Raise ValueError naming the first bad option."""
        N_INIT_RANGE.check("learner_options.n_init", self.n_init)
        for name in ("sigma0", "sigma_min", "sigma_max"):
            SIGMA_RANGE.check(f"learner_options.{name}", getattr(self, name))
        if not self.sigma_min <= self.sigma0 <= self.sigma_max:
            raise ValueError("learner_options need sigma_min <= sigma0 <= sigma_max, got "
                             f"{self.sigma_min}, {self.sigma0}, {self.sigma_max}")


def reflect_unit(x: np.ndarray) -> np.ndarray:
    """Fold values into [0, 1] by reflection at the bounds (keeps the step's length
    distribution near a wall, unlike clipping, which piles points on it).

    ``x - 2 floor(x / 2)`` rounds exactly as ``np.mod(x, 2)`` (both are the one rounding
    of the exact remainder) at less than half its cost."""
    x = x - 2.0 * np.floor(x * 0.5)
    return np.where(x > 1.0, 2.0 - x, x)


class LocalSearchLearner:
    """(1+1)-ES with the one-fifth rule after ``n_init`` LHS samples.

    Args:
        d: dimension.
        seed: the experiment's seed.
        options: :class:`LocalOptions`.
    """

    name = "local"

    def __init__(self, d: int, seed: int, options: LocalOptions | None = None) -> None:
        self.d = int(d)
        self.seed = int(seed)
        self.options = options or LocalOptions()
        self.options.validate()
        self.initial = latin_hypercube(self.options.n_init, self.d,
                                       seeding.generator(seed, "lhs"))

    def state(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, float, float]:
        """``(parent, its fitness, sigma)`` after replaying the history ``x, y``."""
        opts = self.options
        y = clean_fitness(y)
        n0 = min(opts.n_init, len(y))
        best = int(np.argmax(y[:n0]))
        parent, parent_y, sigma = x[best], float(y[best]), opts.sigma0
        for i in range(n0, len(y)):
            if y[i] > parent_y:
                parent, parent_y = x[i], float(y[i])
                sigma = min(sigma * SUCCESS_FACTOR, opts.sigma_max)
            else:
                sigma = max(sigma * FAILURE_FACTOR, opts.sigma_min)
        return parent, parent_y, sigma

    def propose(self, number: int, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """LHS sample while ``number <= n_init``, then a step from the parent."""
        if number < 1:
            raise ValueError(f"trial numbers start at 1, got {number}")
        if number <= self.options.n_init or len(y) == 0:
            return self.initial[(number - 1) % self.options.n_init].copy()
        x = np.asarray(x, dtype=np.float64).reshape(len(y), self.d)
        parent, _, sigma = self.state(x, np.asarray(y, dtype=np.float64))
        step = seeding.generator(self.seed, "local", number).standard_normal(self.d)
        return reflect_unit(parent + sigma * step)
