"""The names and numbers every part of nursery holds a grid, an experiment and a local run
to: the limits with their range checks, the controllers, learners and servo models, the
thesis' body order.

One module, so that the REST schemas, the service's checks, the CLI and the dashboard
(``GET /api/v1/vocabulary``) cannot drift apart. It imports no database and no torch:
``nursery run`` and the CLI's parser read it. The experiment states are the store's
(:data:`db.STATES`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from robots.names import PHYSICS_NAMES, SERVO_MODELS, THESIS_BODIES
from workers.names import CONTROLLERS, LEARNERS

__all__ = ["CONTROLLERS", "LEARNERS", "LEARNER_LABELS", "LIMITS", "PHYSICS_PRESETS", "RUNS",
           "SEED", "SERVOS", "THESIS_BODIES", "TRIALS", "TRIAL_SECONDS", "Limit"]

SERVOS = SERVO_MODELS
PHYSICS_PRESETS = PHYSICS_NAMES
#: What each learner is, in the words the dashboard's legends use.
LEARNER_LABELS = {"bo": "Bayesian optimisation", "random": "random search",
                  "local": "local search, (1+1)-ES"}


@dataclass(frozen=True)
class Limit:
    """The range a number must lie in: ``low..high``, ``low`` excluded when ``low_open``.

    ``integer`` limits compare the value as an ``int``, the others as a ``float``.
    """

    low: int | float
    high: int | float
    integer: bool = True
    low_open: bool = False

    def __contains__(self, value: object) -> bool:
        number = int(value) if self.integer else float(value)  # type: ignore[call-overload]
        above = number > self.low if self.low_open else number >= self.low
        return above and number <= self.high

    def problem(self, value: Any) -> str | None:
        """What is wrong with ``value`` (``must be 1..10000, got 0``); None if nothing."""
        if value in self:
            return None
        if self.low_open:
            return f"must be > {self.low} and <= {self.high}, got {value}"
        return f"must be {self.low}..{self.high}, got {value}"

    def bounds(self) -> dict[str, int | float]:
        """The range as pydantic ``Field`` keywords (``ge``/``gt`` and ``le``; a whole
        bound as an ``int``, so that its 422 says ``600``, not ``600.0``)."""
        def whole(x: int | float) -> int | float:
            return int(x) if float(x).is_integer() else x

        return {"gt" if self.low_open else "ge": whole(self.low), "le": whole(self.high)}

    def public(self) -> dict[str, Any]:
        return {"low": self.low, "high": self.high, "integer": self.integer,
                "low_open": self.low_open}


#: Runs per (body, controller, learner, variant) of a grid.
RUNS = Limit(1, 1000)
#: Trials of one experiment, also after it is extended.
TRIALS = Limit(1, 10_000)
#: Simulated seconds per trial (the spec also wants a multiple of the control period).
TRIAL_SECONDS = Limit(0, 600.0, integer=False, low_open=True)
#: A grid's seed (a signed 32-bit integer >= 0).
SEED = Limit(0, 2**31 - 1)

LIMITS = {"runs": RUNS, "trials": TRIALS, "trial_seconds": TRIAL_SECONDS, "seed": SEED}
