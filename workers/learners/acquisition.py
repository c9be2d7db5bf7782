"""BO's acquisition: the upper confidence bound ``mu + sqrt(beta) sigma`` of a posterior.

With the default ``beta = 9`` it is the thesis' ``mu + 3 sigma``, i.e. BoTorch's
``UpperConfidenceBound(model, beta=9)`` (tested equal).

Besides its values the UCB gives what the maximiser needs to be fast: its gradient
written out (:meth:`UCB.value_and_grad`, no autograd graph per refinement step) and its
best candidates of a sweep found exactly without the full posterior variance at every
candidate (:meth:`UCB.top`): the variance given only a few training points bounds the
variance given all of them from above, so most candidates are ruled out by a mean (one
product with ``alpha``) and a small triangular solve.
"""

from __future__ import annotations

import numpy as np
import torch

from workers.learners.gp import VAR_FLOOR, GPPosterior

BOUND_POINTS = 32
"""The training points (highest targets) whose posterior bounds the variance."""
FIRST_EXACT = 64
"""Candidates (best bounds first) whose exact UCB is computed before any is ruled out."""
CHUNK = 256
"""Candidates per block of a sweep (a block's cross-covariance stays in cache)."""
BOUND_SLACK = 1e-9
"""Added to the bounding variance (times the prior variance): far above the rounding of
either variance, so a candidate is never ruled out by rounding alone."""


class UCB:
    """``mu + sqrt(beta) sigma`` of a GP posterior.

    Args:
        posterior: the GP's posterior.
        beta: UCB ``beta``.
    """

    def __init__(self, posterior: GPPosterior, beta: float) -> None:
        self.posterior = posterior
        self.sqrt_beta = float(beta) ** 0.5

    def __call__(self, c: torch.Tensor) -> torch.Tensor:
        """UCB at ``(m, d)`` points, shape ``(m,)`` (differentiable in ``c``)."""
        mu, var = self.posterior.mean_var(c)
        return mu + self.sqrt_beta * var.sqrt()

    def batch(self, c: torch.Tensor, chunk: int = CHUNK) -> torch.Tensor:
        """UCB at ``(m, d)`` points without autograd, in chunks (the candidate sweep)."""
        mu, var = self.posterior.mean_var_batch(c, chunk)
        return mu + self.sqrt_beta * var.sqrt()

    def value_and_grad(self, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """UCB at ``(m, d)`` points and its gradient at each, as float64 numpy arrays
        (``(m,)``, ``(m, d)``); where the variance is clamped its term has no gradient."""
        ct = torch.from_numpy(np.ascontiguousarray(c, dtype=np.float64))
        mu, var, d_mu, d_var = self.posterior.mean_var_grad(ct)
        open_ = var > VAR_FLOOR
        sigma = var.clamp_min(VAR_FLOOR).sqrt_()
        value = mu + self.sqrt_beta * sigma
        # d sigma = d var / (2 sigma)
        scale = torch.where(open_, 0.5 * self.sqrt_beta / sigma, 0.0)
        grad = d_mu.addcmul_(d_var, scale.unsqueeze(-1))
        return value.numpy(), grad.numpy()

    def top(self, c: torch.Tensor, k: int) -> tuple[torch.Tensor, torch.Tensor]:
        """The ``k`` candidates of ``(m, d)`` with the highest UCB, found exactly.

        Every candidate gets its exact mean and an upper bound on its UCB (the variance
        given only the :data:`BOUND_POINTS` highest targets); the exact UCB is then
        computed for the :data:`FIRST_EXACT` best bounds and for every other candidate
        whose bound reaches the ``k``-th best exact value found. No other candidate can
        be among the best ``k``.

        Returns:
            ``(indices of the best k, best first; values (m,): the exact UCB where it
            was computed, NaN where the bound ruled the candidate out)``.
        """
        post = self.posterior
        m = c.shape[0]
        k = max(1, min(int(k), m))
        n = post.x.shape[0]
        if m <= FIRST_EXACT or n <= BOUND_POINTS:
            values = self.batch(c)
            return torch.argsort(values, descending=True, stable=True)[:k], values
        with torch.no_grad():
            sub = torch.argsort(post.model.train_targets, descending=True,
                                stable=True)[:BOUND_POINTS]
            noise = post.model.likelihood.noise.reshape(-1).expand(n)[sub]
            k_sub = post.cross_batch(post.x[sub])[:, sub] + torch.diag(noise)
            chol_sub = torch.linalg.cholesky(k_sub)
            mu = torch.empty(m, dtype=torch.float64)
            q = torch.empty(m, dtype=torch.float64)
            for i in range(0, m, CHUNK):
                block = post.cross_batch(c[i : i + CHUNK])
                mu[i : i + CHUNK] = post.mean(block)
                v = torch.linalg.solve_triangular(chol_sub, block[:, sub].T, upper=False)
                q[i : i + CHUNK] = (v * v).sum(0)
            prior = float(post.prior_var)
            bound = mu + self.sqrt_beta * (prior * (1.0 + BOUND_SLACK) - q).clamp_min_(
                VAR_FLOOR).sqrt_()
            order = torch.argsort(bound, descending=True, stable=True)
            values = torch.full((m,), float("nan"), dtype=torch.float64)
            first = order[:FIRST_EXACT]
            values[first] = self._exact(c[first], mu[first])
            kth = float(torch.topk(values[first], min(k, len(first))).values[-1])
            rest = order[FIRST_EXACT:]
            rest = rest[bound[rest] >= kth]
            if len(rest):
                values[rest] = self._exact(c[rest], mu[rest])
            ranked = torch.where(torch.isnan(values), -torch.inf, values)
            return torch.argsort(ranked, descending=True, stable=True)[:k], values

    def _exact(self, c: torch.Tensor, mu: torch.Tensor) -> torch.Tensor:
        """The exact UCB at points whose means ``mu`` are known."""
        post = self.posterior
        out = torch.empty(c.shape[0], dtype=torch.float64)
        for i in range(0, c.shape[0], CHUNK):
            block = post.cross_batch(c[i : i + CHUNK])
            v = torch.linalg.solve_triangular(post.chol, block.T, upper=False)
            var = (post.prior_var - (v * v).sum(0)).clamp_min_(VAR_FLOOR)
            out[i : i + CHUNK] = mu[i : i + CHUNK] + self.sqrt_beta * var.sqrt_()
        return out
