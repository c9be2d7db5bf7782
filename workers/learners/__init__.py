"""Learners of the CPG parameters: GP-UCB Bayesian optimisation and its two baselines,
random search and a local search ((1+1)-ES).

``learner_options`` belong to a whole grid, which may hold several learners: every
learner accepts every learner's option names (each checked), and uses its own.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import fields
from typing import Any

from workers.learners.base import Learner
from workers.learners.bo import BOLearner, BOOptions
from workers.learners.local_search import LocalOptions, LocalSearchLearner
from workers.learners.random_search import RandomLearner

LEARNERS = ("bo", "random", "local")
_BO_KEYS = {f.name for f in fields(BOOptions)}
_LOCAL_KEYS = {f.name for f in fields(LocalOptions)}


def _split(options: Mapping[str, Any]) -> tuple[BOOptions, LocalOptions]:
    bad = sorted(set(options) - _BO_KEYS - _LOCAL_KEYS)
    if bad:
        raise ValueError(f"unknown learner_options {bad}; known: {sorted(_BO_KEYS | _LOCAL_KEYS)}")
    bo = BOOptions.from_dict({k: v for k, v in options.items() if k in _BO_KEYS})
    local = LocalOptions(**{k: v for k, v in options.items() if k in _LOCAL_KEYS})
    local.validate()
    return bo, local


def validate_learner_options(name: str, options: Mapping[str, Any]) -> None:
    """Check a learner name and the options; raises ValueError naming what is wrong."""
    if name not in LEARNERS:
        raise ValueError(f"learner must be one of {LEARNERS}, got {name!r}")
    _split(options)


def initial_samples(name: str, options: Mapping[str, Any]) -> int | None:
    """How many Latin-hypercube samples ``name`` draws before it starts to model or to
    step (``None`` for random search, which never leaves random sampling)."""
    bo, local = _split(options)
    return {"bo": bo.n_init, "local": local.n_init}.get(name)


def make_learner(name: str, d: int, seed: int, options: Mapping[str, object]) -> Learner:
    """Build a learner by name.

    Args:
        name: ``"bo"``, ``"random"`` or ``"local"``.
        d: number of CPG parameters.
        seed: the experiment's seed.
        options: ``learner_options`` (:class:`BOOptions` and :class:`LocalOptions`
            names; random uses ``n_init``).

    Returns:
        The learner.
    """
    validate_learner_options(name, options)
    bo, local = _split(dict(options))
    if name == "bo":
        return BOLearner(d, seed, bo)
    if name == "random":
        return RandomLearner(d, seed, bo.n_init)
    return LocalSearchLearner(d, seed, local)


__all__ = ["LEARNERS", "BOLearner", "BOOptions", "Learner", "LocalOptions",
           "LocalSearchLearner", "RandomLearner", "initial_samples", "make_learner",
           "validate_learner_options"]
