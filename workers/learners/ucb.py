"""The GP-UCB acquisition of a fixed-noise ``SingleTaskGP``, without autograd.

The posterior is the model's own: the training covariance is built by its kernel module
(plus its noise) and factorised once, ``K = L L^T``; then ``mean = m + k*^T alpha`` with
``alpha = K^{-1} (y - m)`` and ``var = k** - ||L^{-1} k*||^2`` (tested equal to
BoTorch's posterior). For the Matern 5/2 kernel (the one BO uses) the cross-covariance
and its gradient with respect to the query point are written out, so one evaluation of
the UCB and its gradient at all refinement starts together costs two triangular solves
and a few array operations, with no autograd graph. Other kernels go through the kernel
module and autograd (slower, the same numbers).

The candidate sweep finds the best ``k`` candidates exactly without solving for every
candidate: the mean of each is one product with ``alpha``, and its variance is bounded
from above by the posterior variance given only a few training points (fewer data never
narrow the posterior). Candidates whose bound falls below the ``k``-th best exact UCB
cannot be among the best ``k``; only the others get the full triangular solve.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from gpytorch.kernels import MaternKernel, ScaleKernel

VAR_FLOOR = 1e-12
"""Posterior variances are clamped to at least this (rounding can make them negative
next to an observed point)."""
BOUND_POINTS = 32
"""How many training points (the highest targets) the variance bound conditions on."""
BOUND_SLACK = 64.0
"""The bounded variance is raised by ``BOUND_SLACK * n * eps * cond(K) * prior variance``
(``cond(K)`` bounded by the largest row sum over the smallest noise): 64 times the
rounding error of ``||L^{-1} k||^2`` that the backward-error analysis of Cholesky and
triangular solves leads one to expect (``n eps cond(K)``), so that a computed bound is
not below the computed value it bounds; 4e-9 at the defaults with n = 300, so it hardly
loosens the bound."""
CHUNK = 256
"""Candidates per block of the sweep (a block's cross-covariance stays in cache)."""
ROWS = 8
"""Every block's row count is made a multiple of this (with zero rows): MKL's products
give the rows of a remainder of fewer than four other bits than the same rows in a
full panel, and :meth:`CholeskyUCB.top` relies on a row's value not depending on its
block."""
_ROOT5 = math.sqrt(5.0)


class CholeskyUCB:
    """UCB ``mu + sqrt(beta) sigma`` of a ``SingleTaskGP`` with fixed noise.

    Args:
        model: the GP in eval mode (its kernel, mean, noise and training data are read,
            not copied).
        beta: UCB ``beta``.
    """

    def __init__(self, model, beta: float) -> None:
        self.model = model
        self.sqrt_beta = float(beta) ** 0.5
        x = model.train_inputs[0]
        y = model.train_targets
        noise = model.likelihood.noise.reshape(-1)
        covar = model.covar_module
        with torch.no_grad():
            k_xx = covar(x).to_dense() + torch.diag_embed(noise.expand(x.shape[0]))
            self.chol = torch.linalg.cholesky(k_xx)
            self.mean_const = model.mean_module.constant.detach().reshape(())
            resid = (y - self.mean_const).unsqueeze(-1)
            self.alpha = torch.cholesky_solve(resid, self.chol).squeeze(-1)
            self.prior_var = covar.outputscale.detach().reshape(())
            self.k_xx = k_xx
            cond = float(k_xx.abs().sum(-1).max()) / float(noise.min())
            self._slack = BOUND_SLACK * x.shape[0] * float(np.finfo(np.float64).eps) * cond
        self.x = x
        base = covar.base_kernel if isinstance(covar, ScaleKernel) else None
        self.matern52 = (isinstance(base, MaternKernel) and base.nu == 2.5
                         and base.active_dims is None)
        if self.matern52:
            ls = base.lengthscale.detach().reshape(-1).to(torch.float64)
            self._to_r = _ROOT5 / ls  # x -> sqrt(5) x / lengthscale: distances are r
            self.z = (x * self._to_r).contiguous()
            self._zz = (self.z * self.z).sum(-1)
            ones = torch.ones_like(self._zz).unsqueeze(-1)
            self._z_aug = torch.cat([-2.0 * self.z, ones, self._zz.unsqueeze(-1)], -1).T
            self._grad_scale = (-float(self.prior_var) / 3.0) * self._to_r
        self._chol_t = self.chol.T.contiguous()
        self._alpha_col = self.alpha.unsqueeze(-1)
        self._var = float(self.prior_var)

    # -- the posterior ---------------------------------------------------------------

    def cross(self, c: torch.Tensor) -> torch.Tensor:
        """``(m, n)`` prior covariance between ``(m, d)`` points and the training inputs
        (differentiable in ``c``; Matern 5/2 by direct differences, so it is smooth at
        an observed point, where a refinement may start)."""
        if not self.matern52:
            return self.model.covar_module(c, self.x).to_dense()
        diff = (c * self._to_r).unsqueeze(-2) - self.z
        r = (diff * diff).sum(-1).clamp_min(1e-36).sqrt()
        return self.prior_var * (1.0 + r + r * r / 3.0) * torch.exp(-r)

    def posterior(self, c: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(mean (m,), variance (m,))`` of the latent function at ``(m, d)`` points
        (the variance unclamped, as computed)."""
        with torch.no_grad():
            k = self.cross(c)
            v = torch.linalg.solve_triangular(self.chol, k.T, upper=False)
            return self.mean_const + k @ self.alpha, self.prior_var - (v * v).sum(0)

    def __call__(self, c: torch.Tensor) -> torch.Tensor:
        """UCB at ``(m, d)`` points, shape ``(m,)`` (differentiable in ``c``)."""
        k = self.cross(c)
        mu = self.mean_const + k @ self.alpha
        v = torch.linalg.solve_triangular(self.chol, k.T, upper=False)
        var = (self.prior_var - (v * v).sum(0)).clamp_min(VAR_FLOOR)
        return mu + self.sqrt_beta * var.sqrt()

    def value_and_grad(self, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """UCB at ``(m, d)`` points and its gradient with respect to each point.

        For Matern 5/2, with ``r_j = sqrt(5) |c - x_j| / l`` and ``k_j = s (1 + r_j +
        r_j^2 / 3) exp(-r_j)``: ``dk_j/dc = -(5 s / 3 l^2) (1 + r_j) exp(-r_j) (c -
        x_j)`` (no singularity at ``r_j = 0``), and ``dUCB/dk = alpha - sqrt(beta)
        K^{-1} k / sigma`` (zero for the variance term where it is clamped).

        Returns:
            ``(values (m,), gradients (m, d))``, float64 numpy arrays.
        """
        c = torch.from_numpy(np.ascontiguousarray(c, dtype=np.float64)).reshape(-1, self.x.shape[1])
        if not self.matern52:
            c = c.clone().requires_grad_(True)
            value = self(c)
            (grad,) = torch.autograd.grad(value.sum(), c)
            return value.detach().numpy(), grad.numpy()
        with torch.no_grad():
            u = c * self._to_r
            # r^2 = |u|^2 + |z|^2 - 2 u.z (as cdist computes it, without its overhead)
            r = torch.addmm(self._zz, u, self.z.T, alpha=-2.0)
            r += (u * u).sum(-1, keepdim=True)
            r = r.clamp_min_(0.0).sqrt_()
            e = torch.exp(r.neg())
            k = torch.addcmul(r, r, r, value=1.0 / 3.0).add_(1.0).mul_(e)
            if self._var != 1.0:
                k *= self.prior_var
            v = torch.linalg.solve_triangular(self.chol, k.T, upper=False)  # (n, m)
            var = self.prior_var - (v * v).sum(0)
            sigma = var.clamp_min(VAR_FLOOR).sqrt_()
            value = torch.addmv(self.mean_const + self.sqrt_beta * sigma, k, self.alpha)
            # dUCB/dk_j = alpha_j - sqrt(beta) (K^{-1} k)_j / sigma, as (n, m)
            w = torch.linalg.solve_triangular(self._chol_t, v, upper=True)
            scale = torch.where(var > VAR_FLOOR, self.sqrt_beta / sigma, 0.0)
            dk = torch.addcmul(self._alpha_col, w, scale, value=-1.0)
            g = dk.T.mul_(e.addcmul_(e, r))  # times (1 + r) exp(-r)
            grad = torch.addmm(g.sum(-1, keepdim=True) * u, g, self.z, alpha=-1.0)
            grad *= self._grad_scale
            return value.numpy(), grad.numpy()

    # -- the sweep -------------------------------------------------------------------

    def batch(self, c: torch.Tensor, chunk: int = CHUNK) -> torch.Tensor:
        """Exact UCB at every one of ``(m, d)`` points, without autograd, in blocks of
        ``chunk`` (rounded up to a multiple of :data:`ROWS`)."""
        m = c.shape[0]
        chunk = -(-max(1, int(chunk)) // ROWS) * ROWS
        with torch.no_grad():
            c = self._augment(c)
            out = torch.empty(c.shape[0], dtype=torch.float64)
            bufs = self._buffers(min(chunk, c.shape[0]))
            for i in range(0, c.shape[0], chunk):
                k = self._cross_block(c[i : i + chunk], bufs)
                mu = torch.addmv(self.mean_const.expand(k.shape[0]), k, self.alpha)
                out[i : i + chunk] = self._ucb_block(k, mu)
        return out[:m]

    def top(self, c: torch.Tensor, k: int) -> tuple[np.ndarray, torch.Tensor]:
        """The ``k`` candidates with the highest UCB, found exactly.

        Pass 1 computes every candidate's mean and an upper bound on its UCB from the
        posterior variance given only the :data:`BOUND_POINTS` training points with the
        highest targets (at least the full posterior variance). Pass 2 computes the
        exact UCB in order of the bound, first for the ``max(64, 4k)`` best bounds,
        then for every candidate whose bound is not below the ``k``-th best exact value
        found; no other candidate can be among the best ``k``. The exact values are
        :meth:`batch`'s bit for bit (its blocks give the means, and a row's variance
        does not depend on its block), and the bound's variance carries a slack
        (:data:`BOUND_SLACK`) far above rounding, so the result is the same as sorting
        :meth:`batch`'s values, ties included.

        Returns:
            ``(indices of the best k, best first, ties by index; values (m,): the exact
            UCB where computed, NaN where the bound ruled a candidate out)``.
        """
        m = c.shape[0]
        k = max(1, min(int(k), m))
        first_n = max(64, 4 * k)
        if m <= first_n or not self.matern52:
            values = self.batch(c)
            return _best(values.numpy(), k), values
        values = torch.full((m,), float("nan"), dtype=torch.float64)
        with torch.no_grad():
            c = self._augment(c)
            bufs = self._buffers(CHUNK)
            mu, bound = self._bounds(c, bufs)
            bound = bound[:m]
            order = np.argsort(-bound.numpy(), kind="stable")
            first = np.sort(order[:first_n])
            values[first] = self._exact(c, first, mu, bufs)
            kth = float(torch.topk(values[first], k).values[-1])
            rest = order[first_n:]
            rest = np.sort(rest[bound.numpy()[rest] >= kth])
            if len(rest):
                values[rest] = self._exact(c, rest, mu, bufs)
        v = values.numpy()
        return _best(np.where(np.isnan(v), -np.inf, v), k), values

    def _augment(self, c: torch.Tensor) -> torch.Tensor:
        """``(m, d)`` points as ``[u, |u|^2, 1]`` with ``u = sqrt(5) c / l``, so that one
        product with ``[-2 z, 1, |z|^2]`` gives every squared distance ``r^2`` (how
        ``torch.cdist`` computes them, without its per-call copies), followed by zero
        rows up to a multiple of :data:`ROWS`. Other kernels: the points as they are."""
        if not self.matern52:
            return c
        u = c * self._to_r
        return _pad(torch.cat([u, (u * u).sum(-1, keepdim=True), torch.ones_like(u[:, :1])],
                              -1))

    def _buffers(self, rows: int) -> tuple[torch.Tensor, torch.Tensor]:
        """Two ``(rows, n)`` blocks that every block of a sweep reuses (fresh large
        tensors per block cost page faults comparable to the arithmetic)."""
        n = self.x.shape[0]
        return (torch.empty(rows, n, dtype=torch.float64),
                torch.empty(rows, n, dtype=torch.float64))

    def _cross_block(self, c: torch.Tensor, bufs: tuple[torch.Tensor, torch.Tensor]
                     ) -> torch.Tensor:
        """Cross-covariance of a block of augmented points, in the buffers."""
        if not self.matern52:
            return self.model.covar_module(c, self.x).to_dense()
        r, k = bufs[0][: c.shape[0]], bufs[1][: c.shape[0]]
        torch.matmul(c, self._z_aug, out=r)  # r^2
        r.clamp_min_(0.0).sqrt_()
        torch.addcmul(r, r, r, value=1.0 / 3.0, out=k)
        k.add_(1.0).div_(r.exp_())  # (1 + r + r^2 / 3) / e^r
        if self._var != 1.0:
            k.mul_(self.prior_var)
        return k

    def _ucb_block(self, k: torch.Tensor, mu: torch.Tensor) -> torch.Tensor:
        """Exact UCB of a block's rows (a multiple of :data:`ROWS` of them, so that each
        row's bits depend on that row alone, not on the block it came in)."""
        v = torch.linalg.solve_triangular(self.chol, k.T, upper=False)
        q = (v * v).sum(0)
        return mu + self.sqrt_beta * (self.prior_var - q).clamp_min_(VAR_FLOOR).sqrt_()

    def _exact(self, c: torch.Tensor, idx: np.ndarray, mu: torch.Tensor,
               bufs: tuple[torch.Tensor, torch.Tensor]) -> torch.Tensor:
        """Exact UCB of the augmented points ``c[idx]``, given their means."""
        idx_t = torch.from_numpy(np.asarray(idx, dtype=np.int64))
        part, mu_part = _pad(c[idx_t]), _pad(mu[idx_t])
        out = torch.empty(part.shape[0], dtype=torch.float64)
        for i in range(0, part.shape[0], CHUNK):
            k = self._cross_block(part[i : i + CHUNK], bufs)
            out[i : i + CHUNK] = self._ucb_block(k, mu_part[i : i + CHUNK])
        return out[: len(idx)]

    def _bounds(self, c: torch.Tensor, bufs: tuple[torch.Tensor, torch.Tensor]
                ) -> tuple[torch.Tensor, torch.Tensor]:
        """Every candidate's posterior mean and an upper bound on its UCB.

        Blocks, cross-covariances and means are :meth:`batch`'s own, bit for bit; the
        bound's columns are gathered from each block.
        """
        n = self.x.shape[0]
        sub = torch.sort(torch.argsort(-self.model.train_targets, stable=True)
                         [: min(BOUND_POINTS, n)]).values
        chol_sub = torch.linalg.cholesky(self.k_xx[sub][:, sub])
        m = c.shape[0]
        mu = torch.empty(m, dtype=torch.float64)
        q = torch.empty(m, dtype=torch.float64)
        k_sub = torch.empty(min(CHUNK, m), len(sub), dtype=torch.float64)
        for i in range(0, m, CHUNK):
            k = self._cross_block(c[i : i + CHUNK], bufs)
            torch.addmv(self.mean_const.expand(k.shape[0]), k, self.alpha, out=mu[i : i + CHUNK])
            part = torch.index_select(k, 1, sub, out=k_sub[: k.shape[0]])
            v = torch.linalg.solve_triangular(chol_sub, part.T, upper=False)
            torch.sum(v * v, 0, out=q[i : i + CHUNK])
        bound = q.neg_().add_(self._var * (1.0 + self._slack)).clamp_min_(VAR_FLOOR).sqrt_()
        return mu, bound.mul_(self.sqrt_beta).add_(mu)


def _pad(a: torch.Tensor) -> torch.Tensor:
    """``a`` followed by zero rows up to a multiple of :data:`ROWS` rows."""
    extra = -a.shape[0] % ROWS
    if not extra:
        return a
    return torch.cat([a, a.new_zeros((extra, *a.shape[1:]))])


def _best(values: np.ndarray, k: int) -> np.ndarray:
    """Indices of the ``k`` largest values, largest first, ties by index."""
    return np.argsort(-values, kind="stable")[:k]

