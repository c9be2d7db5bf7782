"""Learners of the CPG parameters: GP-UCB Bayesian optimisation and random search."""

from __future__ import annotations

from collections.abc import Mapping

from workers.learners.base import Learner
from workers.learners.bo import BOLearner, BOOptions
from workers.learners.random_search import RandomLearner

LEARNERS = ("bo", "random")


def make_learner(name: str, d: int, seed: int, options: Mapping[str, object]) -> Learner:
    """Build a learner by name.

    Args:
        name: ``"bo"`` or ``"random"``.
        d: number of CPG parameters.
        seed: the experiment's seed.
        options: ``learner_options`` (see :class:`BOOptions`; random uses ``n_init``).

    Returns:
        The learner.
    """
    if name == "bo":
        return BOLearner(d, seed, BOOptions.from_dict(dict(options)))
    if name == "random":
        opts = BOOptions.from_dict(dict(options))
        return RandomLearner(d, seed, opts.n_init)
    raise ValueError(f"learner must be one of {LEARNERS}, got {name!r}")


__all__ = ["LEARNERS", "BOLearner", "BOOptions", "Learner", "RandomLearner", "make_learner"]
