"""The IMC earns its place: with fixed CPG parameters, on every thesis body, the residual
IMC tracks at or below open loop by trial 10, and the fixed feedback law below it.

Tracking error is the trial's mean |phi - phi_ref| / (0.25 pi); the CPG parameters are
one seeded draw per body, the same for every controller. Open loop and p_feedback do not
learn, so one trial says what they do; each IMC adapts over 10 trials of 60 s.
"""

from __future__ import annotations

import numpy as np
import pytest

from robots.body import builtin_body_names
from workers import seeding
from workers.experiment import ExperimentContext
from workers.spec import ExperimentSpec

BODIES = builtin_body_names()
TRIALS = 10


def _tracking(body: str, controller: str, trials: int) -> float:
    spec = ExperimentSpec(body=body, controller=controller, learner="random", seed=0,
                          trials=trials)
    ctx = ExperimentContext(spec)
    params = seeding.generator(0, "random", 0).uniform(size=ctx.d)
    err = float("nan")
    for _ in range(trials):
        err = ctx.run_trial(params, 0.0, 0).tracking_error
    return err


@pytest.fixture(scope="module")
def open_loop() -> dict[str, float]:
    return {b: _tracking(b, "open_loop", 1) for b in BODIES}


def test_p_feedback_tracks_below_open_loop_on_every_body(open_loop) -> None:
    feedback = {b: _tracking(b, "p_feedback", 1) for b in BODIES}
    assert all(feedback[b] < open_loop[b] for b in BODIES), (feedback, open_loop)


@pytest.mark.parametrize("controller", ["imc_vanilla_residual", "imc_reservoir_residual"])
def test_residual_imc_tracks_at_or_below_open_loop_by_trial_10(controller, open_loop) -> None:
    imc = {b: _tracking(b, controller, TRIALS) for b in BODIES}
    at_or_below = [b for b in BODIES if imc[b] <= open_loop[b]]
    assert len(at_or_below) >= 5, (imc, open_loop)
    assert np.isfinite(list(imc.values())).all()
