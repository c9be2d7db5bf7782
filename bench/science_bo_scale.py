"""How far from the best observed point the thesis' UCB maximum lies, by fitness scale.

With a fixed kernel variance of 1 and a +3 sigma bonus, the acquisition trades the
posterior mean (in fitness units) against a bonus of at most 3 (in units of the prior
SD): the larger the fitness differences, the closer to the best point the maximum of
the UCB. The same 100 points in 18 dimensions (a seeded smooth function) are scaled so
that ``y* - mean(y)`` takes several values; for each the BO learner's proposal is found
and its Euclidean distance to the best observed point printed, with
``standardize: true`` beside it (which removes the dependence).

    .venv/bin/python bench/science_bo_scale.py
"""

from __future__ import annotations

import numpy as np
import torch

from workers.learners.bo import BOLearner, BOOptions


def main() -> None:
    torch.set_num_threads(1)
    d, n = 18, 100
    rng = np.random.default_rng(0)
    x = rng.uniform(size=(n, d))
    w = rng.normal(size=d)
    base = np.sin(2.0 * x @ w / np.sqrt(d))
    base = (base - base.mean()) / (base.max() - base.mean())  # y* - mean = 1
    print(f"{'y* - mean (m^2)':>16s} {'distance, raw':>14s} {'distance, standardised':>23s}")
    for gap in (0.25, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0):
        y = 3.0 + gap * base
        best = x[np.argmax(y)]
        out = []
        for std in (False, True):
            p = BOLearner(d, 0, BOOptions(n_init=10, standardize=std)).propose(n + 1, x, y)
            out.append(float(np.linalg.norm(p - best)))
        print(f"{gap:16.2f} {out[0]:14.3f} {out[1]:23.3f}")


if __name__ == "__main__":
    main()
