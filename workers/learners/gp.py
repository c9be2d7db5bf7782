"""BO's model: a GP with fixed hyperparameters fitted on the data, and its exact posterior.

The model is BoTorch's ``SingleTaskGP`` with a GPyTorch ``ScaleKernel(Matern 5/2)``
(lengthscale and outputscale fixed, no marginal-likelihood fit), a fixed observation
noise and a ``ConstantMean`` set to the mean of the targets. Its posterior is evaluated
here from the model's own kernel and mean modules by one Cholesky factorisation of the
training covariance and triangular solves: BoTorch's posterior costs 0.3-1 s a search
step at the number of points the acquisition search evaluates.
"""

from __future__ import annotations

import math
from typing import Protocol

import torch
from botorch.models import SingleTaskGP
from gpytorch.kernels import MaternKernel, ScaleKernel
from gpytorch.means import ConstantMean

VAR_FLOOR = 1e-12
"""Posterior variances are clamped to at least this (rounding can make them negative
next to an observed point)."""
_ROOT5 = math.sqrt(5.0)


class GPHyperparameters(Protocol):
    """The fixed hyperparameters (:class:`~workers.learners.bo_options.BOOptions` has them)."""

    lengthscale: float
    variance: float
    noise: float


def build_gp(x: torch.Tensor, y: torch.Tensor, opts: GPHyperparameters) -> SingleTaskGP:
    """The fixed-hyperparameter GP on the data.

    Args:
        x: ``(n, d)`` float64 inputs in [0, 1]^d.
        y: ``(n,)`` float64 targets (already standardised if that option is on).
        opts: the lengthscale, outputscale (``variance``) and noise variance.

    Returns:
        The model in eval mode; its prior mean is the mean of ``y``.
    """
    n = y.shape[0]
    covar = ScaleKernel(MaternKernel(nu=2.5)).to(torch.float64)
    covar.base_kernel.lengthscale = opts.lengthscale
    covar.outputscale = opts.variance
    mean = ConstantMean().to(torch.float64)
    mean.constant = float(y.mean())
    model = SingleTaskGP(
        x,
        y.unsqueeze(-1),
        train_Yvar=torch.full((n, 1), opts.noise, dtype=torch.float64),
        covar_module=covar,
        mean_module=mean,
        outcome_transform=None,
    )
    model.eval()
    return model


class GPPosterior:
    """Posterior mean and variance of a ``SingleTaskGP`` with fixed noise, by Cholesky.

    Args:
        model: the GP (its kernel, mean and noise are read, not copied).
    """

    def __init__(self, model: SingleTaskGP) -> None:
        self.model = model
        x = model.train_inputs[0]
        y = model.train_targets
        noise = model.likelihood.noise.reshape(-1)
        with torch.no_grad():
            k_xx = model.covar_module(x).to_dense()
            k_xx = k_xx + torch.diag_embed(noise.expand(x.shape[0]))
            self.chol = torch.linalg.cholesky(k_xx)
            self.mean_const = model.mean_module.constant.detach().reshape(())
            resid = (y - self.mean_const).unsqueeze(-1)
            self.alpha = torch.cholesky_solve(resid, self.chol).squeeze(-1)
            self.prior_var = model.covar_module.outputscale.detach().reshape(())
        self.x = x

        base = model.covar_module.base_kernel
        self._matern52 = isinstance(base, MaternKernel) and base.nu == 2.5
        if self._matern52:
            ls = base.lengthscale.detach().reshape(-1)
            self._x_scaled = x / ls
            self._ls = ls
            # In units of lengthscale / sqrt(5) a distance is the kernel's r; with the
            # inputs as rows [u, 1, |u|^2] one product with [-2 z; |z|^2; 1] gives every
            # r^2 (how cdist computes it, without its passes and copies).
            self._to_r = _ROOT5 / ls
            z = x * self._to_r
            self._z = z
            self._zz = (z * z).sum(-1)
            self._z_aug = torch.cat([-2.0 * z, self._zz.unsqueeze(-1),
                                     torch.ones_like(self._zz).unsqueeze(-1)], -1).T.contiguous()
        self._unit_var = float(self.prior_var) == 1.0

    def mean_var(self, c: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(mean, variance)`` at ``(m, d)`` points, each ``(m,)`` (differentiable in ``c``).

        For Matern 5/2 the cross-covariance is written out (differentiable at zero
        distance, where a refinement that starts on an observed point begins).
        """
        if not self._matern52:
            return self._from_cross(self.model.covar_module(c, self.x).to_dense())
        diff = (c / self._ls).unsqueeze(-2) - self._x_scaled
        r = (diff * diff).sum(-1).clamp_min(1e-36).sqrt() * _ROOT5
        k_cx = self.prior_var * (1.0 + r + r * r / 3.0) * torch.exp(-r)
        return self._from_cross(k_cx)

    def mean_var_batch(self, c: torch.Tensor,
                       chunk: int = 256) -> tuple[torch.Tensor, torch.Tensor]:
        """``(mean, variance)`` at ``(m, d)`` points without autograd, in chunks (a sweep).

        For the Matern 5/2 kernel the cross-covariance is computed in place from the
        kernel module's own lengthscale and outputscale (equal to GPyTorch's to ~1e-9,
        tested), which is several times faster than the module's generic path; chunks
        of 256 rows keep each block in cache.
        """
        means, variances = [], []
        with torch.no_grad():
            for i in range(0, c.shape[0], chunk):
                mu, var = self._from_cross(self.cross_batch(c[i : i + chunk]))
                means.append(mu)
                variances.append(var)
        return torch.cat(means), torch.cat(variances)

    def cross_batch(self, c: torch.Tensor) -> torch.Tensor:
        """``(m, n)`` prior covariance between ``(m, d)`` points and the training inputs,
        without autograd (Matern 5/2 in place: one matrix product for the squared
        distances, then ``(1 + r + r^2 / 3) / e^r``)."""
        with torch.no_grad():
            if not self._matern52:
                return self.model.covar_module(c, self.x).to_dense()
            u = c * self._to_r
            rows = torch.cat([u, torch.ones_like(u[:, :1]), (u * u).sum(-1, keepdim=True)], -1)
            r = torch.matmul(rows, self._z_aug).clamp_min_(0.0).sqrt_()
            k = torch.addcmul(r, r, r, value=1.0 / 3.0).add_(1.0).div_(r.exp_())
            return k if self._unit_var else k.mul_(self.prior_var)

    def mean(self, k_cx: torch.Tensor) -> torch.Tensor:
        """``(m,)`` posterior mean from the ``(m, n)`` cross-covariance."""
        return torch.addmv(self.mean_const.expand(k_cx.shape[0]), k_cx, self.alpha)

    def mean_var_grad(self, c: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor,
                                                      torch.Tensor, torch.Tensor]:
        """Mean and variance at ``(m, d)`` points with their gradients in ``c``, without
        autograd for Matern 5/2 (the refinement's objective at one call per step).

        With ``u = sqrt(5) c / l``, ``z_j = sqrt(5) x_j / l``, ``r_j = |u - z_j|`` and
        ``k_j = s (1 + r_j + r_j^2 / 3) e^-r_j``: ``dk_j/du = -(s / 3) (1 + r_j) e^-r_j
        (u - z_j)`` (smooth at ``r_j = 0``), ``dmu/dk = alpha``, ``dvar/dk = -2 K^-1 k``.
        Other kernels: autograd.

        Returns:
            ``(mean (m,), variance (m,), dmean (m, d), dvariance (m, d))``; the
            variance is unclamped.
        """
        if not self._matern52:
            c = c.detach().clone().requires_grad_(True)
            mu, var = self._from_cross(self.model.covar_module(c, self.x).to_dense(),
                                       clamp=False)
            d_mu, d_var = (torch.autograd.grad(t.sum(), c, retain_graph=True)[0]
                           for t in (mu, var))
            return mu.detach(), var.detach(), d_mu, d_var
        with torch.no_grad():
            u = c * self._to_r
            r = torch.addmm(self._zz, u, self._z.T, alpha=-2.0)
            r += (u * u).sum(-1, keepdim=True)
            r.clamp_min_(0.0).sqrt_()
            e = torch.exp(-r)
            k = torch.addcmul(r, r, r, value=1.0 / 3.0).add_(1.0).mul_(e)
            if not self._unit_var:
                k *= self.prior_var
            mu = self.mean(k)
            v = torch.linalg.solve_triangular(self.chol, k.T, upper=False)  # (n, m)
            var = self.prior_var - (v * v).sum(0)
            kinv_k = torch.linalg.solve_triangular(self.chol.T, v, upper=True).T  # (m, n)
            # dk_j/dc = g_j (u - z_j) * (sqrt(5) / l), g_j = -(s / 3) (1 + r_j) e^-r_j
            g = e.mul_(r.add_(1.0))
            scale = self.prior_var * (-1.0 / 3.0) * self._to_r

            def through_k(w: torch.Tensor) -> torch.Tensor:
                """``sum_j w_j dk_j/dc`` for per-point weights ``w`` ``(m, n)``."""
                gw = g * w
                return torch.addmm(gw.sum(-1, keepdim=True) * u, gw, self._z,
                                   alpha=-1.0).mul_(scale)

            return mu, var, through_k(self.alpha.expand_as(g)), through_k(kinv_k).mul_(-2.0)

    def _from_cross(self, k_cx: torch.Tensor,
                    clamp: bool = True) -> tuple[torch.Tensor, torch.Tensor]:
        mu = self.mean_const + k_cx @ self.alpha
        v = torch.linalg.solve_triangular(self.chol, k_cx.T, upper=False)
        var = self.prior_var - (v * v).sum(0)
        return mu, (var.clamp_min(VAR_FLOOR) if clamp else var)
