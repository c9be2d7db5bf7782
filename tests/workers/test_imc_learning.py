"""The IMC must learn: fixed CPG parameters, fixed seed, five 60 s trials."""

import numpy as np
import pytest

from workers.experiment import ExperimentContext
from workers.spec import ExperimentSpec


def _forward_error(ctrl, probe) -> float:
    """Mean |fwd([y, u]) - y_next| of the controller's forward model on fixed data."""
    return float(np.mean([np.abs(ctrl.predict(y, u) - y_next).mean()
                          for y, u, y_next in probe]))


def _five_trials(body: str, controller: str):
    ctx = ExperimentContext(ExperimentSpec(body=body, controller=controller, seed=0,
                                           trials=5, trial_seconds=60.0))
    ctrl = ctx.controller
    assert ctrl.impl == "fast"
    params = np.random.default_rng(3).uniform(size=ctx.d)
    probe: list = []
    command, observe = ctrl.command, ctrl.observe
    last: list = []

    def recording_command(y, r_next):
        u = command(y, r_next)
        last[:] = [y.copy(), u.copy()]
        return u

    def recording_observe(y_next, r_next):
        probe.append((*last, y_next.copy()))
        observe(y_next, r_next)

    untrained = ExperimentContext(ctx.spec).controller  # same seed: the initial models
    rows = []
    for trial in range(5):
        ctrl.command = recording_command if trial == 4 else command
        ctrl.observe = recording_observe if trial == 4 else observe
        res = ctx.run_trial(params, 0.0, 0)
        rel = res.prediction_error / ctrl.prediction_baseline()
        rows.append((res.tracking_error, res.saturation, res.prediction_error, rel))
    return np.array(rows), _forward_error(untrained, probe)


@pytest.mark.parametrize("body", ["spider", "gecko"])
@pytest.mark.parametrize("controller", ["imc_vanilla", "imc_reservoir"])
def test_imc_learns(body, controller):
    rows, untrained_err = _five_trials(body, controller)
    track, sat, raw, rel = rows.T
    assert track[4] <= 0.95 * track[0], track
    assert np.all(sat < 0.5), sat
    # On trial 5's data the learned forward model predicts better than the initial one.
    assert raw[4] < 0.8 * untrained_err, (raw[4], untrained_err)
    # Online, its error relative to predicting "no change" falls. (The raw online error
    # grows with the motion the improving inverse model produces; see docs/imc.md.)
    assert rel[4] < 0.8 * rel[0], rel
