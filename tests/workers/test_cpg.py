import numpy as np
import pytest
import scipy.linalg

from robots.body import load_body
from robots.modules import HINGE_MAX_SPEED, HINGE_RANGE
from workers.cpg import (
    RESET_STATE,
    CPGNetwork,
    output_of,
    params_to_weights,
    step_matrix,
    system_matrix,
)


def _period_and_amplitude(w: float, integrator: str, seconds: float = 60.0):
    dt = 0.125
    cpg = CPGNetwork(1, [], [(w + 1.0) / 2.0], dt=dt, integrator=integrator)
    n = int(seconds / dt)
    states = [cpg.state.copy()]
    for _ in range(n):
        states.append(cpg.step().copy())
    s = np.array(states)
    x = s[:, 0]
    # upward zero crossings, linearly interpolated
    idx = np.where((x[:-1] < 0) & (x[1:] >= 0))[0]
    times = (idx + (-x[idx] / (x[idx + 1] - x[idx]))) * dt
    period = np.diff(times).mean()
    amp = np.linalg.norm(s, axis=1)
    return period, amp


@pytest.mark.parametrize("integrator", ["heun", "exact"])
@pytest.mark.parametrize("w", [1.0, 0.6, -0.8])
def test_single_oscillator_period_and_amplitude(w, integrator):
    period, amp = _period_and_amplitude(w, integrator)
    assert period == pytest.approx(2 * np.pi / abs(w), rel=0.02)
    assert np.all(np.abs(amp - 1.0) <= 0.05)


def test_reset_state():
    body = load_body("spider")
    cpg = CPGNetwork.from_body(body, np.full(body.weight_count, 0.7))
    k = body.hinge_count
    np.testing.assert_array_equal(cpg.state[:k], -1 / np.sqrt(2))
    np.testing.assert_array_equal(cpg.state[k:], 1 / np.sqrt(2))
    cpg.step()
    cpg.reset()
    assert RESET_STATE == (-1 / np.sqrt(2), 1 / np.sqrt(2))
    np.testing.assert_array_equal(cpg.state[:k], -1 / np.sqrt(2))


@pytest.mark.parametrize("name", ["spider", "gecko", "babyB"])
def test_coupled_matrix_has_the_body_pairs_and_nothing_else(name):
    body = load_body(name)
    k, pairs = body.hinge_count, body.neighbour_pairs
    rng = np.random.default_rng(0)
    s = rng.uniform(0.05, 0.95, body.weight_count)
    w = params_to_weights(s)
    a = system_matrix(w, k, pairs)
    xx = a[:k, :k]
    expected = np.zeros((k, k))
    for j, (p, q) in enumerate(pairs):
        expected[q, p] = w[k + j]
        expected[p, q] = -w[k + j]
    np.testing.assert_array_equal(xx, expected)
    np.testing.assert_array_equal(a[:k, k:], np.diag(w[:k]))
    np.testing.assert_array_equal(a[k:, :k], -np.diag(w[:k]))
    np.testing.assert_array_equal(a[k:, k:], 0.0)
    np.testing.assert_array_equal(a, -a.T)  # skew-symmetric
    sym = system_matrix(w, k, pairs, coupling="symmetric")
    expected_sym = np.zeros((k, k))
    for j, (p, q) in enumerate(pairs):
        expected_sym[q, p] = expected_sym[p, q] = w[k + j]
    np.testing.assert_array_equal(sym[:k, :k], expected_sym)


def test_spider_has_18_weights_and_10_pairs():
    body = load_body("spider")
    assert body.hinge_count == 8 and len(body.neighbour_pairs) == 10
    CPGNetwork.from_body(body, np.full(18, 0.5))


def test_propagators():
    rng = np.random.default_rng(1)
    a = system_matrix(rng.uniform(-1, 1, 5), 3, [(0, 1), (1, 2)])
    dt = 0.125
    heun = step_matrix(a, dt, "heun")
    # Heun: predictor v + dt A v, corrector v + dt/2 (A v + A v_pred)
    v = rng.normal(size=6)
    pred = v + dt * a @ v
    np.testing.assert_allclose(heun @ v, v + dt / 2 * (a @ v + a @ pred), atol=1e-15)
    np.testing.assert_allclose(step_matrix(a, dt, "exact"), scipy.linalg.expm(dt * a))
    with pytest.raises(ValueError, match="integrator"):
        step_matrix(a, dt, "euler")


def test_output_and_reference():
    body = load_body("gecko")
    rng = np.random.default_rng(2)
    cpg = CPGNetwork.from_body(body, rng.uniform(size=body.weight_count), integrator="exact")
    ref = cpg.reference(480)
    k = body.hinge_count
    assert ref.phi.shape == (481, k) and ref.normalised.shape == (481, 2 * k)
    np.testing.assert_allclose(ref.phi[0], output_of(np.full(k, -1 / np.sqrt(2))) * HINGE_RANGE)
    assert np.all(np.abs(ref.phi) <= HINGE_RANGE)
    np.testing.assert_allclose(output_of(np.array([0.3])), np.tanh(0.3))
    np.testing.assert_allclose(ref.normalised[:, :k], ref.phi / HINGE_RANGE)
    np.testing.assert_allclose(ref.normalised[:, k:], ref.phidot / HINGE_MAX_SPEED)
    # phidot is the analytic derivative: compare with a central difference of the exact flow
    h = 1e-5
    for t in (0, 17, 300):
        v = np.linalg.matrix_power(cpg.propagator, t) @ np.concatenate(
            [np.full(k, -1 / np.sqrt(2)), np.full(k, 1 / np.sqrt(2))]
        )
        plus = output_of((scipy.linalg.expm(h * cpg.matrix) @ v)[:k])
        minus = output_of((scipy.linalg.expm(-h * cpg.matrix) @ v)[:k])
        fd = (plus - minus) / (2 * h) * HINGE_RANGE
        np.testing.assert_allclose(ref.phidot[t], fd, atol=1e-6)


def test_bad_params_raise():
    with pytest.raises(ValueError, match="parameters"):
        CPGNetwork(2, [(0, 1)], [0.5, 0.5])
    with pytest.raises(ValueError, match="in \\[0, 1\\]"):
        CPGNetwork(2, [(0, 1)], [0.5, 0.5, 1.5])
    with pytest.raises(ValueError, match="pair"):
        system_matrix(np.zeros(3), 2, [(1, 0)])
    with pytest.raises(ValueError, match="coupling"):
        system_matrix(np.zeros(3), 2, [(0, 1)], coupling="odd")
