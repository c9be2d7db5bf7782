"""Latin hypercube sampling in [0, 1]^d from an explicit generator."""

from __future__ import annotations

import numpy as np


def latin_hypercube(n: int, d: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` points in [0, 1]^d, one in each of the ``n`` strata of every axis.

    Args:
        n: number of samples.
        d: dimension.
        rng: generator (the experiment's LHS stream).

    Returns:
        ``(n, d)`` float64.
    """
    if n < 1 or d < 1:
        raise ValueError(f"need n >= 1 and d >= 1, got n={n}, d={d}")
    u = rng.uniform(size=(n, d))
    perms = np.stack([rng.permutation(n) for _ in range(d)], axis=1)
    return (perms + u) / n
