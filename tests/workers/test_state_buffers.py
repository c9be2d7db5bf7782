"""The control loop hands controllers one state buffer it overwrites every period.

``ExperimentContext.run_trial`` writes the hinge state into the same ``y`` array after
each control period, so a controller that keeps ``y`` (or ``r_next``) between steps
without copying it would see the next state in place of the one it was shown, and a
controller that hands back an array it later overwrites would change the recorded
commands. Each controller here is driven twice through the same sequence: once with
fresh arrays every step, once with single buffers overwritten in place; commands,
statistics and the learned state must agree bit for bit.
"""

from __future__ import annotations

import numpy as np
import pytest

from workers.controllers import make_controller

K = 4
STEPS = 25
CASES = [
    ("open_loop", {}),
    ("p_feedback", {"gain": 1.5}),
    ("imc_vanilla", {}),
    ("imc_reservoir", {}),
    ("imc_vanilla_residual", {}),
    ("imc_vanilla", {"impl": "torch"}),
    ("imc_reservoir_residual", {"impl": "torch"}),
]


def _drive(name: str, options: dict, shared: bool) -> tuple[list[np.ndarray], dict]:
    """Two trials of a synthetic plant; returns the commands (as returned) and state."""
    ctrl = make_controller(name, K, options, np.random.default_rng(3))
    data = np.random.default_rng(11)
    ys = data.uniform(-0.8, 0.8, (2, STEPS + 1, 2 * K))
    rs = data.uniform(-0.8, 0.8, (2, STEPS + 1, 2 * K))
    y_buf, r_buf = np.empty(2 * K), np.empty(2 * K)

    def give(buf: np.ndarray, value: np.ndarray) -> np.ndarray:
        if shared:
            buf[:] = value
            return buf
        return value.copy()

    returned, kept, errors = [], [], []
    for trial in range(2):
        ctrl.reset_trial()
        y = give(y_buf, ys[trial, 0])
        for t in range(STEPS):
            r = give(r_buf, rs[trial, t + 1])
            u = ctrl.command(y, r)
            returned.append(u)
            kept.append(np.array(u, copy=True))
            y = give(y_buf, ys[trial, t + 1])
            ctrl.observe(y, r)
        errors.append(ctrl.prediction_error())
    # A command array the controller overwrote after returning it would differ now.
    for u, copy in zip(returned, kept, strict=True):
        np.testing.assert_array_equal(u, copy)
    return kept, {"errors": errors, **ctrl.state_arrays()}


@pytest.mark.parametrize(("name", "options"), CASES,
                         ids=[f"{n}-{o.get('impl', 'fast')}" for n, o in CASES])
def test_a_reused_state_buffer_changes_nothing(name: str, options: dict) -> None:
    fresh_u, fresh_state = _drive(name, options, shared=False)
    shared_u, shared_state = _drive(name, options, shared=True)
    for t, (a, b) in enumerate(zip(fresh_u, shared_u, strict=True)):
        assert a.tobytes() == b.tobytes(), f"command {t} differs"
    assert fresh_state["errors"] == shared_state["errors"]
    assert sorted(fresh_state) == sorted(shared_state)
    for key in fresh_state:
        if key != "errors":
            assert np.asarray(fresh_state[key]).tobytes() == \
                np.asarray(shared_state[key]).tobytes(), key


def test_the_check_catches_a_controller_that_keeps_the_buffer() -> None:
    """A p_feedback that keeps a view of ``r_next`` gives other commands with a shared
    buffer: the comparison above is able to fail."""
    from workers.controllers import feedback

    class Aliasing(feedback.ProportionalFeedback):
        def command(self, y: np.ndarray, r_next: np.ndarray) -> np.ndarray:
            u = np.array(r_next[: self.k], dtype=np.float64)
            if self._r_now is not None:
                u += self.gain * (self._r_now - y[: self.k])
            self._r_now = r_next[: self.k]  # a view: the bug under test
            return np.clip(u, -1.0, 1.0)

    def drive(shared: bool) -> list[bytes]:
        ctrl = Aliasing(K, 1.5)
        data = np.random.default_rng(11)
        buf = np.empty(2 * K)
        out = []
        for _ in range(STEPS):
            value = data.uniform(-0.8, 0.8, 2 * K)
            if shared:
                buf[:] = value
                r = buf
            else:
                r = value
            out.append(ctrl.command(np.zeros(2 * K), r).tobytes())
        return out

    assert drive(shared=False) != drive(shared=True)
