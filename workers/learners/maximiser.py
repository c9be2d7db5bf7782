"""BO's acquisition maximiser: a candidate sweep, then L-BFGS from the best candidates.

With a short lengthscale in 18-22 dimensions the UCB's maximum sits on a thin shell
around the best observed points, where uniform candidates almost never land; so the
candidates are a scrambled-Sobol sweep, the best observed points and points on shells
of several radii around them, and the best few are then refined by a projected L-BFGS
inside [0, 1]^d, each on its own. The point returned is the best value among everything
evaluated. Every draw comes from the trial's own streams (the experiment's seed and the
trial number).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
import torch

from workers import seeding
from workers.learners.bo_options import BOOptions
from workers.learners.box_search import maximise_in_box
from workers.learners.local_search import reflect_unit


class Acquisition(Protocol):
    """A function on [0, 1]^d to maximise (the UCB)."""

    def __call__(self, c: torch.Tensor) -> torch.Tensor:
        """Values at ``(m, d)`` points, ``(m,)``, differentiable in ``c``."""
        ...

    def batch(self, c: torch.Tensor) -> torch.Tensor:
        """Values at ``(m, d)`` points, ``(m,)``, without autograd (the sweep)."""
        ...


@runtime_checkable
class FastAcquisition(Acquisition, Protocol):
    """An acquisition that also finds its best candidates and writes out its gradient
    (:class:`~workers.learners.acquisition.UCB`), so the search needs no autograd."""

    def top(self, c: torch.Tensor, k: int) -> tuple[torch.Tensor, torch.Tensor]:
        """``(indices of the best k of (m, d) points, best first; values (m,), NaN
        where a candidate was ruled out without its value)``."""
        ...

    def value_and_grad(self, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Values ``(m,)`` and gradients ``(m, d)`` at ``(m, d)`` points (numpy)."""
        ...


class SearchOptions(Protocol):
    """The search's options (:class:`~workers.learners.bo_options.BOOptions` has them)."""

    n_candidates: int
    n_local: int
    shell_radii: tuple[float, ...]
    shell_points: int
    n_starts: int
    refine_steps: int


@dataclass(frozen=True)
class Maximum:
    """What a search found.

    Attributes:
        x: ``(d,)`` the best point, in [0, 1]^d.
        value: the acquisition there.
        candidates: ``(m, d)`` the swept candidates.
        values: ``(m,)`` the acquisition at each candidate (NaN where a
            :class:`FastAcquisition` ruled one out without computing it).
    """

    x: np.ndarray
    value: float
    candidates: torch.Tensor
    values: torch.Tensor


#: BO's defaults, the one place the search settings are written down.
_BO = BOOptions()


@dataclass(frozen=True)
class SweepAndRefine:
    """The maximiser: candidates swept, the best ``n_starts`` refined by a projected L-BFGS.

    Attributes:
        n_candidates: scrambled-Sobol candidates.
        n_local: observed points (the best ones) with shells of candidates around them.
        shell_radii: the shells' radii (Euclidean, in units of [0, 1]^d).
        shell_points: candidates per shell.
        n_starts: candidates refined (0: the sweep alone).
        refine_steps: L-BFGS iterations per start (0: the sweep alone).
    """

    n_candidates: int = _BO.n_candidates
    n_local: int = _BO.n_local
    shell_radii: tuple[float, ...] = _BO.shell_radii
    shell_points: int = _BO.shell_points
    n_starts: int = _BO.n_starts
    refine_steps: int = _BO.refine_steps

    @classmethod
    def from_options(cls, opts: SearchOptions) -> SweepAndRefine:
        """The maximiser with BO's search options (already validated there)."""
        return cls(n_candidates=opts.n_candidates, n_local=opts.n_local,
                   shell_radii=opts.shell_radii, shell_points=opts.shell_points,
                   n_starts=opts.n_starts, refine_steps=opts.refine_steps)

    def candidates(self, d: int, seed: int, number: int, x: np.ndarray,
                   y: np.ndarray) -> torch.Tensor:
        """``(m, d)`` points to sweep: Sobol, the best observed points and shells around
        them (drawn from trial ``number``'s streams of ``seed``).

        Args:
            d: dimension.
            seed: the experiment's seed.
            number: the trial proposed for.
            x: ``(n, d)`` observed points (``n`` may be 0).
            y: ``(n,)`` their targets (which rank the observed points).
        """
        sobol = torch.quasirandom.SobolEngine(
            d, scramble=True, seed=seeding.int_seed(seed, "learner", number)
        )
        parts = [sobol.draw(self.n_candidates, dtype=torch.float64)]
        order = np.argsort(-y, kind="stable")[: max(self.n_local, self.n_starts)]
        parts.append(torch.from_numpy(x[order]))
        local = x[order[: self.n_local]]
        if len(local) and self.shell_points and self.shell_radii:
            rng = seeding.generator(seed, "learner", number, 1)
            radii = np.repeat(np.asarray(self.shell_radii, dtype=np.float64), self.shell_points)
            dirs = rng.standard_normal((len(local), radii.size, d))
            dirs /= np.linalg.norm(dirs, axis=-1, keepdims=True)
            shells = local[:, None, :] + radii[None, :, None] * dirs
            parts.append(torch.from_numpy(reflect_unit(shells.reshape(-1, d))))
        return torch.cat(parts, dim=0)

    def maximise(self, acq: Acquisition, candidates: torch.Tensor) -> Maximum:
        """The best point of ``acq`` among ``candidates`` and the refinements of the best
        ``n_starts`` of them."""
        k = max(1, self.n_starts)
        if isinstance(acq, FastAcquisition):
            top, values = acq.top(candidates, k)
        else:
            values = acq.batch(candidates)
            top = torch.argsort(values, descending=True, stable=True)[:k]
        best_i = int(top[0])
        best_x, best_v = candidates[best_i].numpy().copy(), float(values[best_i])
        if self.n_starts and self.refine_steps:
            z, v = refine(acq, candidates[top].numpy(), self.refine_steps)
            i = int(np.argmax(v))
            if v[i] > best_v:
                best_x, best_v = z[i], float(v[i])
        return Maximum(x=best_x.astype(np.float64).clip(0.0, 1.0), value=best_v,
                       candidates=candidates, values=values)


def refine(acq: Acquisition, starts: np.ndarray,
           iterations: int) -> tuple[np.ndarray, np.ndarray]:
    """Local maxima of ``acq`` from ``(m, d)`` starts in [0, 1]^d.

    Each start is its own problem, solved by a projected L-BFGS
    (:func:`~workers.learners.box_search.maximise_in_box`) at one batched evaluation a
    step for the starts still moving: the gradient written out where the acquisition
    gives it (:class:`FastAcquisition`), else autograd.

    Returns:
        ``(points (m, d), value at each (m,))``; no point is worse than its start.
    """
    starts = np.clip(np.atleast_2d(np.asarray(starts, dtype=np.float64)), 0.0, 1.0)

    def autograd(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        zt = torch.from_numpy(z).requires_grad_(True)
        v = acq(zt)
        (g,) = torch.autograd.grad(v.sum(), zt)
        return v.detach().numpy(), g.numpy()

    objective = acq.value_and_grad if isinstance(acq, FastAcquisition) else autograd
    found = maximise_in_box(objective, starts, iterations)
    with torch.no_grad():
        z = found.x.copy()
        v = acq(torch.from_numpy(z)).numpy()
        v0 = acq(torch.from_numpy(starts)).numpy()
    worse = v < v0
    z[worse], v[worse] = starts[worse], v0[worse]
    return z, v
