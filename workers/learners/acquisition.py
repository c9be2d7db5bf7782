"""BO's acquisition: the upper confidence bound ``mu + sqrt(beta) sigma`` of a posterior.

With the default ``beta = 9`` it is the thesis' ``mu + 3 sigma``, i.e. BoTorch's
``UpperConfidenceBound(model, beta=9)`` (tested equal).

Besides its values the UCB gives what the maximiser needs to be fast: its gradient
written out (:meth:`UCB.value_and_grad`, no autograd graph per refinement step) and its
best candidates of a sweep found exactly without the full posterior variance at every
candidate (:meth:`UCB.top`): the variance given only a few training points bounds the
variance given all of them from above, so most candidates are ruled out by a mean (one
product with ``alpha``) and a product with the small factor's inverse. The sweep and
the gradient are numpy on the posterior's factors (see
:class:`~workers.learners.gp.GPPosterior`); the values called as a function stay torch.
"""

from __future__ import annotations

import numpy as np
import torch
from scipy.linalg import solve_triangular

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
        mu, var, d_mu, d_var = self.posterior.mean_var_grad(c)
        open_ = var > VAR_FLOOR
        sigma = np.sqrt(np.maximum(var, VAR_FLOOR))
        # d sigma = d var / (2 sigma)
        scale = np.where(open_, 0.5 * self.sqrt_beta / sigma, 0.0)
        return mu + self.sqrt_beta * sigma, d_mu + d_var * scale[:, None]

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
        cn = c.numpy()
        targets = post.y.numpy()
        sub = np.argsort(-targets, kind="stable")[:BOUND_POINTS]
        k_sub = post.cross(post.x[sub])[:, sub] + np.diag(post.noise[sub])
        # q = k_s^T K_s^-1 k_s = |L_s^-1 k_s|^2, with L_s^-1 formed once (32 x 32)
        inv_chol_sub = solve_triangular(np.linalg.cholesky(k_sub), np.eye(len(sub)),
                                        lower=True, check_finite=False)
        mu = np.empty(m)
        q = np.empty(m)
        for i in range(0, m, CHUNK):
            block = post.cross(cn[i : i + CHUNK])
            mu[i : i + CHUNK] = post.mean(block)
            w = block[:, sub] @ inv_chol_sub.T
            q[i : i + CHUNK] = np.vecdot(w, w)
        bound = mu + self.sqrt_beta * np.sqrt(
            np.maximum(float(post.prior_var) * (1.0 + BOUND_SLACK) - q, VAR_FLOOR))
        order = np.argsort(-bound, kind="stable")
        values = np.full(m, np.nan)
        first = order[:FIRST_EXACT]
        values[first] = self._exact(cn[first], mu[first])
        kth = float(np.sort(values[first])[-min(k, len(first))])
        rest = order[FIRST_EXACT:]
        rest = rest[bound[rest] >= kth]
        if len(rest):
            values[rest] = self._exact(cn[rest], mu[rest])
        ranked = np.where(np.isnan(values), -np.inf, values)
        best = np.argsort(-ranked, kind="stable")[:k]
        return torch.from_numpy(best), torch.from_numpy(values)

    def _exact(self, c: np.ndarray, mu: np.ndarray) -> np.ndarray:
        """The exact UCB at points whose means ``mu`` are known."""
        post = self.posterior
        out = np.empty(c.shape[0])
        for i in range(0, c.shape[0], CHUNK):
            var = post.exact_var(post.cross(c[i : i + CHUNK]))
            out[i : i + CHUNK] = mu[i : i + CHUNK] + self.sqrt_beta * np.sqrt(var)
        return out
