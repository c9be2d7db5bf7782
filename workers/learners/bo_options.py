"""BO's options: the thesis' values by default, every number within a documented range."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

from workers.learners.local_search import N_INIT_RANGE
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
        n_starts: candidates refined by a projected L-BFGS, 0..64.
        refine_steps: L-BFGS iterations per start, 0..1000.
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
    refine_steps: int = 50

    @classmethod
    def parse(cls, options: Mapping[str, Any]) -> BOOptions:
        """Build from ``learner_options`` (a JSON list of radii becomes a tuple), not yet
        validated; unknown keys raise ValueError."""
        known = {f.name for f in fields(cls)}
        bad = sorted(set(options) - known)
        if bad:
            raise ValueError(f"unknown learner_options {bad}; known: {sorted(known)}")
        if "shell_radii" in options and isinstance(options["shell_radii"], list):
            options = {**options, "shell_radii": tuple(options["shell_radii"])}
        return cls(**options)

    @classmethod
    def from_dict(cls, options: Mapping[str, Any]) -> BOOptions:
        """Build from ``learner_options`` and validate; unknown keys raise ValueError."""
        opts = cls.parse(options)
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
