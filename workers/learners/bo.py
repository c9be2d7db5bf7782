"""GP-UCB Bayesian optimisation with fixed hyperparameters (thesis Table 1).

Composed of three parts, each with one job (after BoTorch's split of model,
acquisition and optimiser):

- the model (:mod:`workers.learners.gp`): BoTorch's ``SingleTaskGP`` with a fixed
  ``ScaleKernel(Matern 5/2)`` (lengthscale 0.2, outputscale 1.0), a fixed observation
  noise of 1e-3 and a ``ConstantMean`` set to the mean of the observed fitnesses, and
  its exact posterior by one Cholesky factorisation;
- the acquisition (:mod:`workers.learners.acquisition`): UCB ``mu + sqrt(beta) sigma``
  with ``beta = 9`` (the thesis' ``mu + 3 sigma``, BoTorch's
  ``UpperConfidenceBound(model, beta=9)``);
- the maximiser (:mod:`workers.learners.maximiser`): a sweep of Sobol points and shells
  around the best observed points, then a projected L-BFGS from the best of them (found through
  a bound on the UCB, refined with its gradient written out: no autograd per step).

The learner adds the Latin-hypercube start and the targets (cleaned, optionally
standardised fitnesses); its options are :class:`~workers.learners.bo_options.BOOptions`.
"""

from __future__ import annotations

import numpy as np
import torch

from workers import seeding
from workers.learners.acquisition import UCB
from workers.learners.base import clean_fitness
from workers.learners.bo_options import (
    BO_RANGES,
    MAX_SHELL_CANDIDATES,
    MAX_SHELL_RADII,
    SHELL_RADIUS_RANGE,
    BOOptions,
)
from workers.learners.gp import GPPosterior
from workers.learners.lhs import latin_hypercube
from workers.learners.maximiser import SweepAndRefine

__all__ = ["BO_RANGES", "MAX_SHELL_CANDIDATES", "MAX_SHELL_RADII", "SHELL_RADIUS_RANGE",
           "BOLearner", "BOOptions"]


class BOLearner:
    """GP-UCB after ``n_init`` LHS samples.

    Args:
        d: dimension.
        seed: the experiment's seed.
        options: :class:`BOOptions`.
    """

    name = "bo"

    def __init__(self, d: int, seed: int, options: BOOptions | None = None) -> None:
        self.d = int(d)
        self.seed = int(seed)
        self.options = options or BOOptions()
        self.options.validate()
        self.maximiser = SweepAndRefine.from_options(self.options)
        self.initial = latin_hypercube(self.options.n_init, self.d, seeding.generator(seed, "lhs"))
        self.last_search: dict | None = None

    def targets(self, y: np.ndarray) -> np.ndarray:
        """What the GP is fitted to: raw fitness, or standardised if that option is on."""
        y = clean_fitness(y)
        if not self.options.standardize:
            return y
        std = y.std()
        return (y - y.mean()) / (std if std > 0 else 1.0)

    def acquisition(self, x: np.ndarray, targets: np.ndarray) -> UCB:
        """The UCB of the GP fitted to ``(n, d)`` points and their ``(n,)`` targets."""
        posterior = GPPosterior.of_fixed_gp(torch.from_numpy(x), torch.from_numpy(targets),
                                            self.options)
        return UCB(posterior, self.options.beta)

    def propose(self, number: int, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """LHS sample while ``number <= n_init``, then the UCB maximiser found.

        Args:
            number: trial number (1-based).
            x: ``(n, d)`` past parameters.
            y: ``(n,)`` past fitnesses.

        Returns:
            ``(d,)`` float64 in [0, 1].
        """
        if number < 1:
            raise ValueError(f"trial numbers start at 1, got {number}")
        if number <= self.options.n_init or len(y) == 0:
            return self.initial[(number - 1) % self.options.n_init].copy()
        x = np.asarray(x, dtype=np.float64).reshape(len(y), self.d)
        targets = self.targets(y)
        ucb = self.acquisition(x, targets)
        found = self.maximiser.maximise(ucb, self.candidates(number, x, targets))
        self.last_search = {"posterior": ucb.posterior, "candidates": found.candidates,
                            "values": found.values, "best_value": found.value}
        return found.x

    def candidates(self, number: int, x: np.ndarray, y: np.ndarray) -> torch.Tensor:
        """``(m, d)`` points where the UCB is evaluated for trial ``number``
        (:meth:`SweepAndRefine.candidates` with this learner's seed)."""
        return self.maximiser.candidates(self.d, self.seed, number, x, y)
