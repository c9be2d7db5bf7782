"""BO's model: a GP with fixed hyperparameters fitted on the data, and its exact posterior.

The model is BoTorch's ``SingleTaskGP`` with a GPyTorch ``ScaleKernel(Matern 5/2)``
(lengthscale and outputscale fixed, no marginal-likelihood fit), a fixed observation
noise and a ``ConstantMean`` set to the mean of the targets. Its posterior is evaluated
here by one Cholesky factorisation of the training covariance and triangular solves:
BoTorch's posterior costs 0.3-1 s a search step at the number of points the acquisition
search evaluates. The learner makes the posterior straight from the data and the
options (:meth:`GPPosterior.of_fixed_gp`, equal to the model's to the last bit); the
model is then built only where something asks for it (the reference paths, the tests).
"""

from __future__ import annotations

import functools
import math
from typing import Protocol

import numpy as np
import torch
from botorch.models import SingleTaskGP
from gpytorch.kernels import MaternKernel, ScaleKernel
from gpytorch.means import ConstantMean
from scipy.linalg import solve_triangular

VAR_FLOOR = 1e-12
"""Posterior variances are clamped to at least this (rounding can make them negative
next to an observed point)."""
_ROOT5 = math.sqrt(5.0)
TORCH_KERNEL_SIZE = 16384
"""Entries from which the kernel's exponential is torch's (a sweep's block is about
77,000; a refinement step's at most about 5,000)."""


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


@functools.cache
def _as_stored(lengthscale: float, outputscale: float) -> tuple[torch.Tensor, torch.Tensor]:
    """``(lengthscale (1,), outputscale ())`` as :func:`build_gp`'s kernel gives them back:
    GPyTorch stores both through a softplus, so they can differ from the options in the
    last bit; read once from such a kernel, the posterior matches the model's exactly."""
    covar = ScaleKernel(MaternKernel(nu=2.5)).to(torch.float64)
    covar.base_kernel.lengthscale = lengthscale
    covar.outputscale = outputscale
    with torch.no_grad():
        return (covar.base_kernel.lengthscale.detach().reshape(-1).clone(),
                covar.outputscale.detach().reshape(()).clone())


def _mean_as_stored(value: float) -> torch.Tensor:
    """``value`` as :func:`build_gp`'s ``ConstantMean`` gives it back (a float set on it
    passes through float32: the model's prior mean is the targets' mean to ~1e-7)."""
    mean = ConstantMean().to(torch.float64)
    mean.constant = value
    return mean.constant.detach().reshape(()).clone()


class GPPosterior:
    """Posterior mean and variance of a ``SingleTaskGP`` with fixed noise, by Cholesky.

    Two sets of paths: ``mean_var`` in torch, differentiable (the reference, and the
    search's fallback for other kernels), and the search's fast paths in numpy on the
    same factors (``cross``, ``mean``, ``mean_var_grad``): at the acquisition search's
    sizes (blocks of a few hundred points, a dozen small batches a step) numpy's calls
    cost a few microseconds where torch's cost tens, and its exponential is vectorised.

    Args:
        model: the GP (its kernel, mean and noise are read, not copied).
    """

    def __init__(self, model: SingleTaskGP) -> None:
        x = model.train_inputs[0]
        noise = model.likelihood.noise.detach().reshape(-1).expand(x.shape[0])
        with torch.no_grad():
            mean_const = model.mean_module.constant.detach().reshape(())
            prior_var = model.covar_module.outputscale.detach().reshape(())
        base = model.covar_module.base_kernel
        matern52 = isinstance(base, MaternKernel) and base.nu == 2.5
        ls = base.lengthscale.detach().reshape(-1) if matern52 else None
        self._model: SingleTaskGP | None = model
        self._factorise(x, model.train_targets, noise, mean_const, prior_var, ls)

    @classmethod
    def of_fixed_gp(cls, x: torch.Tensor, y: torch.Tensor,
                    opts: GPHyperparameters) -> GPPosterior:
        """The posterior of ``build_gp(x, y, opts)`` (equal to the last bit, tested) without
        building the model, which is built only if :attr:`model` is asked for: BoTorch's
        and GPyTorch's modules cost about 2 ms a BO step to set up, and the search reads
        nothing from them that the options do not give."""
        post = cls.__new__(cls)
        post._model = None
        post._data = (x, y, opts)
        lengthscale, outputscale = _as_stored(float(opts.lengthscale), float(opts.variance))
        noise = torch.full((x.shape[0],), float(opts.noise), dtype=torch.float64)
        mean_const = _mean_as_stored(float(y.mean()))
        post._factorise(x, y, noise, mean_const, outputscale, lengthscale)
        return post

    @property
    def model(self) -> SingleTaskGP:
        """The ``SingleTaskGP`` this is the posterior of (built on first use where the
        posterior was made from the data, :meth:`of_fixed_gp`)."""
        if self._model is None:
            self._model = build_gp(*self._data)
        return self._model

    def _factorise(self, x: torch.Tensor, y: torch.Tensor, noise: torch.Tensor,
                   mean_const: torch.Tensor, prior_var: torch.Tensor,
                   lengthscale: torch.Tensor | None) -> None:
        """The Cholesky factor and ``alpha`` of the data; ``lengthscale`` is None for a
        kernel other than Matern 5/2 (read from the model's kernel module then)."""
        self.x = x
        self.y = y
        self.noise = noise.numpy()
        self.mean_const = mean_const
        self.prior_var = prior_var
        self._mean0 = float(self.mean_const)
        self._prior = float(self.prior_var)
        self._matern52 = lengthscale is not None
        if lengthscale is not None:
            self._x_scaled, self._ls = x / lengthscale, lengthscale
            # In units of lengthscale / sqrt(5) a distance is the kernel's r; with the
            # inputs as rows [u, 1, |u|^2] one product with [-2 z; |z|^2; 1] gives every
            # r^2 (how cdist computes it, without its passes and copies).
            self._to_r = (_ROOT5 / lengthscale).numpy()
            z = x.numpy() * self._to_r
            self._z = z
            self._zz = np.vecdot(z, z)
            self._z_aug = np.vstack([-2.0 * z.T, self._zz, np.ones_like(self._zz)])
        k_xx = torch.from_numpy(self.cross(x) + np.diag(self.noise))
        with torch.no_grad():
            self.chol = torch.linalg.cholesky(k_xx)
            resid = (y - self.mean_const).unsqueeze(-1)
            self.alpha = torch.cholesky_solve(resid, self.chol).squeeze(-1)
        self._chol = self.chol.numpy()
        self._alpha = self.alpha.numpy()

    @functools.cached_property
    def k_inv(self) -> np.ndarray:
        """``(n, n)`` inverse of the training covariance, from its Cholesky factor: the
        refinement's variance and its gradient need ``K^-1 k`` at a few points per step,
        where one matrix product costs a fraction of two triangular solves."""
        with torch.no_grad():
            return torch.cholesky_inverse(self.chol).numpy()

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
        """``(mean, variance)`` at ``(m, d)`` points without autograd, in chunks (a sweep),
        from :meth:`cross` (equal to GPyTorch's kernel to ~1e-9, tested)."""
        means, variances = [], []
        with torch.no_grad():
            for i in range(0, c.shape[0], chunk):
                mu, var = self._from_cross(torch.from_numpy(self.cross(c[i : i + chunk])))
                means.append(mu)
                variances.append(var)
        return torch.cat(means), torch.cat(variances)

    def cross(self, c: np.ndarray | torch.Tensor) -> np.ndarray:
        """``(m, n)`` prior covariance between ``(m, d)`` points and the training inputs.

        Matern 5/2 in place: one matrix product for the squared distances, then
        ``(1 + r + r^2 / 3) e^-r``; other kernels through the kernel module."""
        if not self._matern52:
            with torch.no_grad():
                ct = c if isinstance(c, torch.Tensor) else torch.from_numpy(c)
                return self.model.covar_module(ct, self.x).to_dense().numpy()
        u = (c.numpy() if isinstance(c, torch.Tensor) else np.asarray(c)) * self._to_r
        rows = np.empty((u.shape[0], u.shape[1] + 2))
        rows[:, :-2] = u
        rows[:, -2] = 1.0
        rows[:, -1] = np.vecdot(u, u)
        return self._kernel_of_squared(rows @ self._z_aug)[2]

    def _kernel_of_squared(self, r: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(r, e^-r, s (1 + r + r^2 / 3) e^-r)`` from squared scaled distances (turned
        into ``r`` in place; rounding may leave them slightly negative).

        A sweep block's exponential is torch's: numpy vectorises its float64 ``exp`` only
        on CPUs with AVX-512, and without it ``exp`` was over half of a sweep's time
        (torch's is about 3x faster there). A refinement step's small arrays stay numpy,
        whose calls cost less."""
        np.maximum(r, 0.0, out=r)
        np.sqrt(r, out=r)
        if r.size < TORCH_KERNEL_SIZE:
            e = np.exp(-r)
        else:
            e = torch.neg(torch.from_numpy(r)).exp_().numpy()
        k = r * (1.0 / 3.0)
        k += 1.0
        k *= r
        k += 1.0
        k *= e
        if self._prior != 1.0:
            k *= self._prior
        return r, e, k

    def mean(self, k_cx: np.ndarray) -> np.ndarray:
        """``(m,)`` posterior mean from the ``(m, n)`` cross-covariance."""
        return k_cx @ self._alpha + self._mean0

    def exact_var(self, k_cx: np.ndarray) -> np.ndarray:
        """``(m,)`` posterior variance (clamped) from the cross-covariance, by a
        triangular solve with the Cholesky factor (as precise as :meth:`mean_var`)."""
        v = solve_triangular(self._chol, k_cx.T, lower=True, check_finite=False)
        return np.maximum(self._prior - np.einsum("ij,ij->j", v, v), VAR_FLOOR)

    def mean_var_grad(self, c: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                    np.ndarray, np.ndarray]:
        """Mean and variance at ``(m, d)`` points with their gradients in ``c``, without
        autograd for Matern 5/2 (the refinement's objective at one call per step).

        With ``u = sqrt(5) c / l``, ``z_j = sqrt(5) x_j / l``, ``r_j = |u - z_j|`` and
        ``k_j = s (1 + r_j + r_j^2 / 3) e^-r_j``: ``dk_j/du = -(s / 3) (1 + r_j) e^-r_j
        (u - z_j)`` (smooth at ``r_j = 0``), ``dmu/dk = alpha``, ``dvar/dk = -2 K^-1 k``.
        Other kernels: autograd.

        Returns:
            ``(mean (m,), variance (m,), dmean (m, d), dvariance (m, d))``, float64
            numpy; the variance is unclamped.
        """
        c = np.ascontiguousarray(c, dtype=np.float64)
        if not self._matern52:
            ct = torch.from_numpy(c).requires_grad_(True)
            mu, var = self._from_cross(self.model.covar_module(ct, self.x).to_dense(),
                                       clamp=False)
            d_mu, d_var = (torch.autograd.grad(t.sum(), ct, retain_graph=True)[0]
                           for t in (mu, var))
            return mu.detach().numpy(), var.detach().numpy(), d_mu.numpy(), d_var.numpy()
        u = c * self._to_r
        r = u @ self._z_aug[:-2]
        r += self._zz
        r += np.vecdot(u, u)[:, None]
        r, e, k = self._kernel_of_squared(r)
        mu = self.mean(k)
        kinv_k = k @ self.k_inv  # (m, n): one product, not two solves
        var = self._prior - np.vecdot(k, kinv_k)
        # dk_j/dc = g_j (u - z_j) * (sqrt(5) / l), g_j = -(s / 3) (1 + r_j) e^-r_j
        g = e * (r + 1.0)
        scale = self._prior * (-1.0 / 3.0) * self._to_r

        def through_k(w: np.ndarray) -> np.ndarray:
            """``sum_j w_j dk_j/dc`` for per-point weights ``w`` (``(n,)`` or ``(m, n)``)."""
            gw = g * w
            return (gw.sum(axis=1)[:, None] * u - gw @ self._z) * scale

        return mu, var, through_k(self._alpha), -2.0 * through_k(kinv_k)

    def _from_cross(self, k_cx: torch.Tensor,
                    clamp: bool = True) -> tuple[torch.Tensor, torch.Tensor]:
        mu = self.mean_const + k_cx @ self.alpha
        v = torch.linalg.solve_triangular(self.chol, k_cx.T, upper=False)
        var = self.prior_var - (v * v).sum(0)
        return mu, (var.clamp_min(VAR_FLOOR) if clamp else var)
