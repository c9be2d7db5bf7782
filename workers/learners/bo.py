"""GP-UCB Bayesian optimisation with fixed hyperparameters (thesis Table 1).

The surrogate is BoTorch's ``SingleTaskGP`` with a GPyTorch ``ScaleKernel(Matern 5/2)``
(lengthscale 0.2, outputscale 1.0, both fixed, no marginal-likelihood fit), a fixed
observation noise of 1e-3 and a ``ConstantMean`` set to the mean of the observed
fitnesses. The acquisition is UCB ``mu + sqrt(beta) sigma`` with ``beta = 9`` (the
thesis' ``mu + 3 sigma``), i.e. BoTorch's ``UpperConfidenceBound(model, beta=9)``.

Searching the acquisition: BoTorch's ``optimize_acqf`` costs 0.3-1 s a step, so the UCB
is evaluated here from the same model's kernel and mean by one Cholesky factorisation
of the training covariance and triangular solves (the exact GP posterior, tested equal
to BoTorch's; :mod:`workers.learners.ucb`). With a short lengthscale in 18-22
dimensions the UCB's maximum sits on a thin shell around the best observed points,
where uniform candidates almost never land; so the candidates are a scrambled-Sobol
sweep plus points on shells of several radii around the best observed points. The best
``n_starts`` of them (found exactly, most candidates ruled out by a bound on their UCB)
are then refined together by L-BFGS-B inside [0, 1]^d, with the UCB's gradient written
out. The point returned is the best UCB among everything evaluated.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, fields

import numpy as np
import torch
from botorch.models import SingleTaskGP
from gpytorch.kernels import MaternKernel, ScaleKernel
from gpytorch.means import ConstantMean
from scipy.optimize import Bounds, minimize

from workers import seeding
from workers.learners.base import clean_fitness
from workers.learners.lhs import latin_hypercube
from workers.learners.local_search import N_INIT_RANGE, reflect_unit
from workers.learners.ucb import CholeskyUCB
from workers.ranges import Range

BO_RANGES: dict[str, Range] = {
    "n_init": N_INIT_RANGE,
    "lengthscale": Range(1e-3, 100.0),
    "variance": Range(1e-3, 1e3),
    "noise": Range(1e-6, 1e6),
    "beta": Range(0.0, 1e4),
    "n_candidates": Range(1, 65_536, integer=True),
    "n_local": Range(0, 256, integer=True),
    "shell_points": Range(0, 1024, integer=True),
    "n_starts": Range(0, 64, integer=True),
    "refine_steps": Range(0, 1000, integer=True),
}
"""The range of each numeric BO option (``learner_options``)."""
SHELL_RADIUS_RANGE = Range(0.0, 2.0, lo_open=True)
MAX_SHELL_RADII = 32
MAX_SHELL_CANDIDATES = 65_536
"""The most shell candidates a step may draw: ``n_local * len(shell_radii) *
shell_points`` (each a d-vector, drawn and scored every step)."""


@dataclass(frozen=True)
class BOOptions:
    """BO options; defaults are the thesis' values.

    Attributes (ranges in :data:`BO_RANGES`):
        n_init: initial Latin hypercube samples, 1..10000.
        lengthscale: Matern 5/2 lengthscale (fixed), in [0.001, 100].
        variance: kernel outputscale (fixed), in [0.001, 1000].
        noise: observation noise variance (fixed), in [1e-06, 1e+06].
        beta: UCB ``beta`` (``mu + sqrt(beta) sigma``; 9 = the thesis' alpha 3), in
            [0, 10000].
        standardize: fit the GP to ``(y - mean) / std`` instead of raw fitness.
        n_candidates: scrambled-Sobol candidates per step, 1..65536.
        n_local: observed points (the best ones) with shells of candidates around them,
            0..256.
        shell_radii: the shells' radii (Euclidean, in units of [0, 1]^d): at most 32,
            each in (0, 2].
        shell_points: candidates per shell, 0..1024; ``n_local * len(shell_radii) *
            shell_points`` at most 65536.
        n_starts: candidates refined by L-BFGS-B, 0..64.
        refine_steps: L-BFGS-B iterations (all starts together, one problem), 0..1000.
    """

    n_init: int = 50
    lengthscale: float = 0.2
    variance: float = 1.0
    noise: float = 1e-3
    beta: float = 9.0
    standardize: bool = False
    n_candidates: int = 2048
    n_local: int = 16
    shell_radii: tuple[float, ...] = (0.02, 0.05, 0.1, 0.2, 0.35)
    shell_points: int = 64
    n_starts: int = 16
    refine_steps: int = 20

    @classmethod
    def from_dict(cls, options: dict) -> BOOptions:
        """Build from ``learner_options``; unknown keys raise ValueError."""
        known = {f.name for f in fields(cls)}
        bad = sorted(set(options) - known)
        if bad:
            raise ValueError(f"unknown learner_options {bad}; known: {sorted(known)}")
        if "shell_radii" in options and isinstance(options["shell_radii"], list):
            options = {**options, "shell_radii": tuple(options["shell_radii"])}
        opts = cls(**options)
        opts.validate()
        return opts

    def validate(self) -> None:
        """Raise ValueError naming the first bad option."""
        for name, bounds in BO_RANGES.items():
            bounds.check(f"learner_options.{name}", getattr(self, name))
        radii = self.shell_radii
        if (not isinstance(radii, tuple) or len(radii) > MAX_SHELL_RADII
                or not all(SHELL_RADIUS_RANGE.contains(r) for r in radii)):
            raise ValueError(f"learner_options.shell_radii must be a list of at most "
                             f"{MAX_SHELL_RADII} numbers in (0, 2], got {radii!r}")
        shells = self.n_local * len(radii) * self.shell_points
        if shells > MAX_SHELL_CANDIDATES:
            raise ValueError(
                f"learner_options: n_local x len(shell_radii) x shell_points = {shells} shell "
                f"candidates a step; at most {MAX_SHELL_CANDIDATES}")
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

    def candidates(self, number: int, x: np.ndarray, y: np.ndarray) -> torch.Tensor:
        """``(m, d)`` points where the UCB is evaluated: Sobol, the best observed points
        and shells around them (every draw from the trial's own stream), written into
        one array."""
        opts = self.options
        order = np.argsort(-y, kind="stable")[: max(opts.n_local, opts.n_starts)]
        local = x[order[: opts.n_local]]
        shells = len(local) and opts.shell_points and opts.shell_radii
        n_shell = len(local) * len(opts.shell_radii) * opts.shell_points if shells else 0
        out = torch.empty(opts.n_candidates + len(order) + n_shell, self.d, dtype=torch.float64)
        sobol = torch.quasirandom.SobolEngine(
            self.d, scramble=True, seed=seeding.int_seed(self.seed, "learner", number)
        )
        sobol.draw(opts.n_candidates, out=out[: opts.n_candidates], dtype=torch.float64)
        out[opts.n_candidates : opts.n_candidates + len(order)] = torch.from_numpy(x[order])
        if shells:
            rng = seeding.generator(self.seed, "learner", number, 1)
            radii = np.repeat(np.asarray(opts.shell_radii, dtype=np.float64), opts.shell_points)
            pts = out.numpy()[opts.n_candidates + len(order):].reshape(len(local), radii.size,
                                                                       self.d)
            rng.standard_normal(out=pts)  # directions, uniform on the sphere
            pts /= np.linalg.norm(pts, axis=-1, keepdims=True)
            pts *= radii[None, :, None]
            pts += local[:, None, :]
            reflect_unit(pts, out=pts)
        return out

    def _search(self, number: int, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        opts = self.options
        t0 = time.thread_time()
        model = build_gp(torch.from_numpy(x), torch.from_numpy(y), opts)
        ucb = CholeskyUCB(model, opts.beta)
        t1 = time.thread_time()
        cand = self.candidates(number, x, y)
        t2 = time.thread_time()
        top, values = ucb.top(cand, opts.n_starts)
        best_x, best_v = cand[top[0]].numpy().copy(), float(values[top[0]])
        t3 = time.thread_time()
        if opts.n_starts and opts.refine_steps:
            z, v = refine(ucb, cand[torch.from_numpy(top)].numpy(), opts.refine_steps)
            i = int(np.argmax(v))
            if v[i] > best_v:
                best_x, best_v = z[i], float(v[i])
        t4 = time.thread_time()
        # "seconds": CPU time of this thread per part (what bench/bench_bo.py splits)
        self.last_search = {"model": model, "candidates": cand, "values": values,
                            "best_value": best_v,
                            "seconds": {"fit": t1 - t0, "candidates": t2 - t1,
                                        "sweep": t3 - t2, "refine": t4 - t3}}
        return best_x.astype(np.float64).clip(0.0, 1.0)


def refine(ucb: CholeskyUCB, starts: np.ndarray, iterations: int) -> tuple[np.ndarray, np.ndarray]:
    """Local maxima of the UCB from ``(m, d)`` starts by L-BFGS-B in [0, 1]^d.

    The starts are refined together, as one problem in ``m * d`` variables whose
    objective is the sum of their UCBs (the terms are independent, so its maximum is
    every start's local maximum): each evaluation is one call of
    :meth:`CholeskyUCB.value_and_grad` for all starts.

    Returns:
        ``(points (m, d), UCB at each (m,))``; no point is worse than its start.
    """
    starts = np.atleast_2d(np.asarray(starts, dtype=np.float64))
    m, d = starts.shape

    def negative(z: np.ndarray) -> tuple[float, np.ndarray]:
        v, g = ucb.value_and_grad(z.reshape(m, d))
        return -float(v.sum()), -g.reshape(-1)

    res = minimize(negative, starts.reshape(-1), jac=True, method="L-BFGS-B",
                   bounds=Bounds(np.zeros(m * d), np.ones(m * d)),
                   options={"maxiter": int(iterations)})
    z = np.clip(res.x.reshape(m, d), 0.0, 1.0)
    both = ucb.value_and_grad(np.concatenate([z, starts]))[0]
    v, v0 = both[:m].copy(), both[m:]
    worse = v < v0
    z[worse], v[worse] = starts[worse], v0[worse]
    return z, v
