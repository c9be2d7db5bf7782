"""GP-UCB Bayesian optimisation with fixed hyperparameters (thesis Table 1).

The surrogate is BoTorch's ``SingleTaskGP`` with a GPyTorch ``ScaleKernel(Matern 5/2)``
(lengthscale 0.2, outputscale 1.0, both fixed, no marginal-likelihood fit), a fixed
observation noise of 1e-3 and a ``ConstantMean`` set to the mean of the observed
fitnesses. The acquisition is UCB ``mu + sqrt(beta) sigma`` with ``beta = 9`` (the
thesis' ``mu + 3 sigma``), i.e. BoTorch's ``UpperConfidenceBound(model, beta=9)``.

Searching the acquisition: BoTorch's ``optimize_acqf`` costs 0.3-1 s a step, so the UCB
is evaluated here from the same model's kernel and mean modules by one Cholesky
factorisation of the training covariance and triangular solves (the exact GP
posterior, tested equal to BoTorch's UCB), over a few thousand scrambled-Sobol
candidates plus the best observed points, followed by a short projected-Adam ascent
from the best few. The point returned is the best UCB among everything evaluated.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
import torch
from botorch.models import SingleTaskGP
from gpytorch.kernels import MaternKernel, ScaleKernel
from gpytorch.means import ConstantMean

from workers import seeding
from workers.learners.base import clean_fitness
from workers.learners.lhs import latin_hypercube


@dataclass(frozen=True)
class BOOptions:
    """BO options; defaults are the thesis' values.

    Attributes:
        n_init: initial Latin hypercube samples.
        lengthscale: Matern 5/2 lengthscale (fixed).
        variance: kernel outputscale (fixed).
        noise: observation noise variance (fixed).
        beta: UCB ``beta`` (``mu + sqrt(beta) sigma``; 9 = the thesis' alpha 3).
        standardize: fit the GP to ``(y - mean) / std`` instead of raw fitness.
        n_candidates: scrambled-Sobol candidates per step.
        n_starts: candidates refined by gradient ascent.
        refine_steps: Adam steps of the refinement.
        refine_lr: Adam step size of the refinement (in units of [0, 1]).
    """

    n_init: int = 50
    lengthscale: float = 0.2
    variance: float = 1.0
    noise: float = 1e-3
    beta: float = 9.0
    standardize: bool = False
    n_candidates: int = 4096
    n_starts: int = 4
    refine_steps: int = 20
    refine_lr: float = 0.01

    @classmethod
    def from_dict(cls, options: dict) -> BOOptions:
        """Build from ``learner_options``; unknown keys raise ValueError."""
        known = {f.name for f in fields(cls)}
        bad = sorted(set(options) - known)
        if bad:
            raise ValueError(f"unknown learner_options {bad}; known: {sorted(known)}")
        opts = cls(**options)
        opts.validate()
        return opts

    def validate(self) -> None:
        """Raise ValueError naming the first bad option."""
        for name in ("n_init", "n_candidates"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < 1:
                raise ValueError(f"learner_options.{name} must be an integer >= 1, got {v!r}")
        for name in ("n_starts", "refine_steps"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < 0:
                raise ValueError(f"learner_options.{name} must be an integer >= 0, got {v!r}")
        for name in ("lengthscale", "variance", "noise", "refine_lr"):
            v = getattr(self, name)
            if not isinstance(v, int | float) or not np.isfinite(v) or v <= 0:
                raise ValueError(f"learner_options.{name} must be a positive number, got {v!r}")
        if not isinstance(self.beta, int | float) or not np.isfinite(self.beta) or self.beta < 0:
            raise ValueError(f"learner_options.beta must be >= 0, got {self.beta!r}")
        if not isinstance(self.standardize, bool):
            raise ValueError(
                f"learner_options.standardize must be a bool, got {self.standardize!r}"
            )


def build_gp(x: torch.Tensor, y: torch.Tensor, opts: BOOptions) -> SingleTaskGP:
    """The fixed-hyperparameter GP on the data.

    Args:
        x: ``(n, d)`` float64 inputs in [0, 1]^d.
        y: ``(n,)`` float64 targets (already standardised if that option is on).
        opts: options.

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


class CholeskyUCB:
    """UCB of a ``SingleTaskGP`` with fixed noise, by Cholesky and triangular solves.

    Args:
        model: the GP (its kernel, mean and noise are read, not copied).
        beta: UCB ``beta``.
    """

    def __init__(self, model: SingleTaskGP, beta: float) -> None:
        self.model = model
        self.sqrt_beta = float(beta) ** 0.5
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

    def __call__(self, c: torch.Tensor) -> torch.Tensor:
        """UCB at ``(m, d)`` points, shape ``(m,)`` (differentiable in ``c``)."""
        k_cx = self.model.covar_module(c, self.x).to_dense()
        return self._ucb_from_cross(k_cx)

    def batch(self, c: torch.Tensor, chunk: int = 1024) -> torch.Tensor:
        """UCB at ``(m, d)`` points without autograd, in chunks (the candidate sweep).

        For the Matern 5/2 kernel the cross-covariance is computed in place from the
        kernel module's own lengthscale and outputscale (equal to GPyTorch's to ~1e-9,
        tested), which is several times faster than the module's generic path.
        """
        out = []
        with torch.no_grad():
            for i in range(0, c.shape[0], chunk):
                part = c[i : i + chunk]
                if self._matern52:
                    s = torch.cdist(part / self._ls, self._x_scaled)
                    s *= math.sqrt(5.0)
                    k = s * s
                    k /= 3.0
                    k += s
                    k += 1.0
                    s.neg_()
                    s.exp_()
                    k *= s
                    k *= self.prior_var
                else:
                    k = self.model.covar_module(part, self.x).to_dense()
                out.append(self._ucb_from_cross(k))
        return torch.cat(out)

    def _ucb_from_cross(self, k_cx: torch.Tensor) -> torch.Tensor:
        mu = self.mean_const + k_cx @ self.alpha
        v = torch.linalg.solve_triangular(self.chol, k_cx.T, upper=False)
        var = (self.prior_var - (v * v).sum(0)).clamp_min(1e-12)
        return mu + self.sqrt_beta * var.sqrt()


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
        self.initial = latin_hypercube(self.options.n_init, self.d, seeding.generator(seed, "lhs"))
        self.last_search: dict | None = None

    def targets(self, y: np.ndarray) -> np.ndarray:
        """What the GP is fitted to: raw fitness, or standardised if that option is on."""
        y = clean_fitness(y)
        if not self.options.standardize:
            return y
        std = y.std()
        return (y - y.mean()) / (std if std > 0 else 1.0)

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
        return self._search(number, x, self.targets(y))

    def _search(self, number: int, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        opts = self.options
        xt = torch.from_numpy(x)
        model = build_gp(xt, torch.from_numpy(y), opts)
        ucb = CholeskyUCB(model, opts.beta)
        sobol = torch.quasirandom.SobolEngine(
            self.d, scramble=True, seed=seeding.int_seed(self.seed, "learner", number)
        )
        cand = sobol.draw(opts.n_candidates, dtype=torch.float64)
        top_obs = xt[torch.argsort(torch.from_numpy(y), descending=True)[: opts.n_starts]]
        cand = torch.cat([cand, top_obs], dim=0)
        values = ucb.batch(cand)
        best_i = int(torch.argmax(values))
        best_x, best_v = cand[best_i].clone(), float(values[best_i])
        if opts.n_starts and opts.refine_steps:
            order = torch.argsort(values, descending=True)[: opts.n_starts]
            z = cand[order].clone().requires_grad_(True)
            adam = torch.optim.Adam([z], lr=opts.refine_lr)
            for _ in range(opts.refine_steps):
                adam.zero_grad()
                v = ucb(z)
                vd = v.detach()
                i = int(torch.argmax(vd))
                if float(vd[i]) > best_v:
                    best_v, best_x = float(vd[i]), z[i].detach().clone()
                (-v.sum()).backward()
                adam.step()
                with torch.no_grad():
                    z.clamp_(0.0, 1.0)
            with torch.no_grad():
                v = ucb(z)
                i = int(torch.argmax(v))
                if float(v[i]) > best_v:
                    best_v, best_x = float(v[i]), z[i].detach().clone()
        self.last_search = {"model": model, "candidates": cand, "values": values,
                            "best_value": best_v}
        return best_x.numpy().astype(np.float64).clip(0.0, 1.0)
