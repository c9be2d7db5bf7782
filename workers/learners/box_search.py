"""Many independent maximisations in [0, 1]^d at once: a projected L-BFGS per start.

The refinement of BO's best candidates is 16 separate local problems. Solved as one
L-BFGS-B problem in 16d variables they share one line search and one curvature memory
(which then mixes curvature across starts), and SciPy's driver costs about as much per
evaluation as the evaluation itself. Here each start keeps its own memory, step and
stopping test, and every step evaluates the starts still moving in one batched call.

Per start and step (for ``f = -value``, minimised): the variables on a bound whose
gradient points out of the box are held; the L-BFGS two-loop recursion turns the free
part of the gradient into a direction (the first step is steepest descent scaled to a
0.1 move); the step shrinks (to the minimum of a quadratic fit, within a tenth and a
half of it) until the projected point satisfies Armijo's condition.
A start stops when its projected gradient is below :data:`GTOL`, its value stops
improving (relative change :data:`FTOL`), or no step length improves it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

ValueAndGrad = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
"""``(m, d)`` points -> ``(values (m,), gradients (m, d))``, float64 numpy."""

MEMORY = 10
"""Curvature pairs kept per start (SciPy's L-BFGS-B default)."""
GTOL = 1e-5
"""A start has converged when its largest projected-gradient entry is at most this."""
FTOL = 1e-6
"""... or when a step improves its value by at most this, relative: over three orders
below the shortfall that matters to BO (0.5 %). On real histories SciPy's default,
2.2e-9, cost 40 % more evaluations for the same maxima."""
ARMIJO = 1e-4
"""Sufficient decrease: the step gains at least this share of its first-order gain."""
HALVINGS = 10
"""Step reductions tried before a start is left where it is."""
FIRST_MOVE = 0.1
"""The first step's largest coordinate change (no curvature known yet)."""


@dataclass(frozen=True)
class BoxMaxima:
    """Local maxima found from each start.

    Attributes:
        x: ``(m, d)`` the points, in [0, 1]^d; none is worse than its start.
        value: ``(m,)`` the value at each.
        evaluations: batched calls of the objective made.
    """

    x: np.ndarray
    value: np.ndarray
    evaluations: int


class _Memory:
    """The last :data:`MEMORY` steps ``s`` and gradient changes ``y`` of every start."""

    def __init__(self, m: int, d: int) -> None:
        self.s = np.zeros((m, MEMORY, d))
        self.y = np.zeros((m, MEMORY, d))
        self.rho = np.zeros((m, MEMORY))  # 1 / (s . y); 0 marks an empty slot
        self.head = np.zeros(m, dtype=np.intp)
        self.count = np.zeros(m, dtype=np.intp)  # pairs stored, at most MEMORY

    def direction(self, idx: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(-H q, whether any pair is known)`` for the starts ``idx`` (two-loop
        recursion over their pairs, newest first; empty slots have ``rho = 0``)."""
        filled = int(self.count[idx].max())  # slots beyond every start's count are empty
        order = (self.head[idx, None] - 1 - np.arange(filled)) % MEMORY  # newest first
        rows = idx[:, None]
        s, y, rho = self.s[rows, order], self.y[rows, order], self.rho[rows, order]
        if filled == 0:
            return np.zeros_like(q), np.zeros(idx.size, dtype=bool)
        q = q.copy()
        alphas = np.empty((idx.size, filled))
        for j in range(filled):
            alphas[:, j] = a = rho[:, j] * np.vecdot(s[:, j], q)
            q -= a[:, None] * y[:, j]
        known = rho[:, 0] > 0
        yy = np.vecdot(y[:, 0], y[:, 0])
        sy = np.vecdot(s[:, 0], y[:, 0])
        q *= np.where(known, sy / np.where(known, yy, 1.0), 0.0)[:, None]
        for j in reversed(range(filled)):
            b = rho[:, j] * np.vecdot(y[:, j], q)
            q += (alphas[:, j] - b)[:, None] * s[:, j]
        return -q, known

    def push(self, idx: np.ndarray, s: np.ndarray, y: np.ndarray) -> None:
        """Stores each start's new pair where it keeps the curvature positive."""
        sy = np.vecdot(s, y)
        keep = sy > np.finfo(np.float64).eps * np.vecdot(y, y)
        idx, s, y, sy = idx[keep], s[keep], y[keep], sy[keep]
        slot = self.head[idx]
        self.s[idx, slot], self.y[idx, slot], self.rho[idx, slot] = s, y, 1.0 / sy
        self.head[idx] = (slot + 1) % MEMORY
        self.count[idx] = np.minimum(self.count[idx] + 1, MEMORY)


def maximise_in_box(value_and_grad: ValueAndGrad, starts: np.ndarray,
                    iterations: int) -> BoxMaxima:
    """Local maxima of a function on [0, 1]^d from each of ``(m, d)`` starts.

    Args:
        value_and_grad: the function and its gradient at a batch of points.
        starts: the starting points (clipped into the box).
        iterations: steps per start at most.
    """
    z = np.clip(np.array(starts, dtype=np.float64, ndmin=2), 0.0, 1.0)
    m, d = z.shape
    v, g = value_and_grad(z)
    f, g = -np.asarray(v, dtype=np.float64), -np.asarray(g, dtype=np.float64)
    evaluations = 1
    memory = _Memory(m, d)
    moving = np.ones(m, dtype=bool)
    for _ in range(int(iterations)):
        idx = np.flatnonzero(moving)
        if idx.size == 0:
            break
        zi, gi, fi = z[idx], g[idx], f[idx]
        held = ((zi <= 0.0) & (gi > 0.0)) | ((zi >= 1.0) & (gi < 0.0))
        pg = np.where(held, 0.0, gi)
        converged = np.abs(pg).max(axis=1) <= GTOL
        p, known = memory.direction(idx, pg)
        p[held] = 0.0
        slope = np.vecdot(p, pg)
        steepest = ~known | (slope >= 0.0)
        if steepest.any():
            scale = FIRST_MOVE / np.maximum(np.abs(pg[steepest]).max(axis=1), 1e-300)
            p[steepest] = -pg[steepest] * scale[:, None]
        step = np.ones(idx.size)
        accepted = np.zeros(idx.size, dtype=bool)
        z_new, f_new, g_new = zi.copy(), fi.copy(), gi.copy()
        for _ in range(HALVINGS + 1):
            trying = np.flatnonzero(~converged & ~accepted)
            if trying.size == 0:
                break
            zt = np.clip(zi[trying] + step[trying, None] * p[trying], 0.0, 1.0)
            vt, gt = value_and_grad(zt)
            evaluations += 1
            ft = -np.asarray(vt, dtype=np.float64)
            gain = np.vecdot(gi[trying], zt - zi[trying])
            ok = (ft < fi[trying]) & (ft <= fi[trying] + ARMIJO * gain)
            done = trying[ok]
            z_new[done], f_new[done], g_new[done] = zt[ok], ft[ok], -np.asarray(gt)[ok]
            accepted[done] = True
            # the minimum of the quadratic through f(0), f'(0) and f(step), kept
            # within [0.1, 0.5] of the step (the halving when the fit says nothing)
            fail = trying[~ok]
            t0, rise = step[fail], ft[~ok] - fi[fail] - gain[~ok]
            fit = np.where(rise > 0.0, -gain[~ok] * t0 / (2.0 * np.where(rise > 0, rise, 1.0)),
                           0.5 * t0)
            step[fail] = np.clip(fit, 0.1 * t0, 0.5 * t0)
        memory.push(idx[accepted], (z_new - zi)[accepted], (g_new - gi)[accepted])
        z[idx], f[idx], g[idx] = z_new, f_new, g_new
        stalled = (fi - f_new) <= FTOL * np.maximum(np.maximum(np.abs(fi), np.abs(f_new)), 1.0)
        moving[idx[converged | ~accepted | stalled]] = False
    return BoxMaxima(x=z, value=-f, evaluations=evaluations)
