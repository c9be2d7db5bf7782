"""Central pattern generator (CPG) network built from a body's topology.

One oscillator ``(x_i, y_i)`` per hinge (thesis eq. 1-4) with

    dx_i/dt = w_i * y_i + coupling_i(x),     dy_i/dt = -w_i * x_i,

and one x-x coupling weight per neighbour pair. For a pair ``(a, b)`` with ``a < b`` and
weight ``w`` the default *antisymmetric* coupling (what Revolve ran) adds
``dx_b += w * x_a`` and ``dx_a -= w * x_b``: the whole system matrix is then
skew-symmetric, so the exact flow preserves the norm of the state and the oscillation
stays bounded. The *symmetric* option (the thesis' eq. 3 read literally:
``dx_b += w * x_a`` and ``dx_a += w * x_b``) can have real positive eigenvalues and
grow without bound; it is there for comparison only.

The state is advanced once per control period with Heun's method (default, as in the
thesis) or exactly with the matrix exponential; explicit Euler is deliberately not
offered (its amplitude grows every step).

The output is ``out_i = 2 / (1 + exp(-2 x_i)) - 1`` (= ``tanh(x_i)``, ``w_xo = 1``) and
the target hinge angle is ``out_i * 0.25 * pi``. The reference velocity is the analytic
time derivative of the continuous-time output at the sample:
``d/dt phi_ref = 0.25 * pi * (1 - out_i^2) * dx_i/dt``, with ``dx/dt`` taken from the
system matrix at the sampled state.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from robots.modules import HINGE_MAX_SPEED, HINGE_RANGE

RESET_STATE = (-1.0 / np.sqrt(2.0), 1.0 / np.sqrt(2.0))
"""(x, y) of every oscillator at the start of each trial."""

COUPLINGS = ("antisymmetric", "symmetric")
INTEGRATORS = ("heun", "exact")


def params_to_weights(params: Sequence[float] | np.ndarray) -> np.ndarray:
    """Map optimiser parameters in [0, 1] to CPG weights in [-1, 1].

    Args:
        params: ``(d,)`` values in [0, 1].

    Returns:
        ``(d,)`` float64 weights ``w = 2 s - 1``.
    """
    s = np.asarray(params, dtype=np.float64)
    return 2.0 * s - 1.0


def system_matrix(
    weights: np.ndarray,
    k: int,
    pairs: Sequence[tuple[int, int]],
    coupling: str = "antisymmetric",
) -> np.ndarray:
    """Build the continuous-time matrix ``A`` of ``dv/dt = A v`` with ``v = [x, y]``.

    Args:
        weights: ``(k + len(pairs),)``: first ``k`` oscillator weights, then one per pair.
        k: number of oscillators (hinges).
        pairs: neighbour pairs ``(a, b)``, ``a < b``, indices into the hinges.
        coupling: ``"antisymmetric"`` (default) or ``"symmetric"``.

    Returns:
        ``(2k, 2k)`` float64 matrix.

    Raises:
        ValueError: on a wrong weight count, a bad pair or an unknown coupling.
    """
    if coupling not in COUPLINGS:
        raise ValueError(f"coupling must be one of {COUPLINGS}, got {coupling!r}")
    w = np.asarray(weights, dtype=np.float64)
    if w.shape != (k + len(pairs),):
        raise ValueError(f"expected {k + len(pairs)} weights, got shape {w.shape}")
    a_mat = np.zeros((2 * k, 2 * k))
    idx = np.arange(k)
    a_mat[idx, k + idx] = w[:k]  # dx_i += w_i y_i
    a_mat[k + idx, idx] = -w[:k]  # dy_i -= w_i x_i
    sign = -1.0 if coupling == "antisymmetric" else 1.0
    for j, (a, b) in enumerate(pairs):
        if not (0 <= a < b < k):
            raise ValueError(f"pair {j} = {(a, b)} must satisfy 0 <= a < b < {k}")
        a_mat[b, a] += w[k + j]
        a_mat[a, b] += sign * w[k + j]
    return a_mat


def step_matrix(a_mat: np.ndarray, dt: float, integrator: str = "heun") -> np.ndarray:
    """The one-period propagator ``M`` with ``v(t + dt) = M v(t)``.

    Heun: ``M = I + dt A + dt^2 A^2 / 2`` (predictor-corrector, exact for this linear
    system up to its second-order truncation). Exact: ``M = expm(dt A)``.

    Args:
        a_mat: ``(n, n)`` system matrix.
        dt: integration step in seconds (the control period).
        integrator: ``"heun"`` or ``"exact"``.

    Returns:
        ``(n, n)`` float64 propagator.
    """
    if integrator not in INTEGRATORS:
        raise ValueError(f"integrator must be one of {INTEGRATORS}, got {integrator!r}")
    if integrator == "exact":
        return scipy.linalg.expm(dt * a_mat)
    eye = np.eye(a_mat.shape[0])
    ad = dt * a_mat
    return eye + ad + 0.5 * (ad @ ad)


@dataclass(frozen=True)
class Reference:
    """A sampled CPG reference trajectory.

    Attributes:
        phi: ``(n + 1, k)`` target angles in rad, samples 0..n.
        phidot: ``(n + 1, k)`` target angular velocities in rad/s (analytic).
        normalised: ``(n + 1, 2k)`` ``[phi / (0.25 pi), phidot / 5.24]`` per sample.
    """

    phi: np.ndarray
    phidot: np.ndarray
    normalised: np.ndarray


class CPGNetwork:
    """A network of coupled oscillators driving ``k`` hinges.

    Args:
        k: number of hinges.
        pairs: neighbour pairs ``(a, b)`` with ``a < b``.
        params: ``(k + len(pairs),)`` parameters in [0, 1] (weights ``2 s - 1``).
        dt: control period in seconds.
        coupling: ``"antisymmetric"`` (default) or ``"symmetric"``.
        integrator: ``"heun"`` (default) or ``"exact"``.
    """

    def __init__(
        self,
        k: int,
        pairs: Sequence[tuple[int, int]],
        params: Sequence[float] | np.ndarray,
        dt: float = 0.125,
        coupling: str = "antisymmetric",
        integrator: str = "heun",
    ) -> None:
        s = np.asarray(params, dtype=np.float64)
        if s.shape != (k + len(pairs),):
            raise ValueError(f"expected {k + len(pairs)} CPG parameters, got shape {s.shape}")
        if not np.all(np.isfinite(s)) or s.min() < 0.0 or s.max() > 1.0:
            raise ValueError("CPG parameters must be finite and in [0, 1]")
        if dt <= 0:
            raise ValueError(f"dt must be positive, got {dt}")
        self.k = int(k)
        self.pairs = [(int(a), int(b)) for a, b in pairs]
        self.dt = float(dt)
        self.coupling = coupling
        self.integrator = integrator
        self.weights = params_to_weights(s)
        self.matrix = system_matrix(self.weights, self.k, self.pairs, coupling)
        self.propagator = step_matrix(self.matrix, self.dt, integrator)
        self.state = np.empty(2 * self.k)
        self.reset()

    @classmethod
    def from_body(cls, body: object, params: Sequence[float] | np.ndarray, **kw: object):
        """Build the network of a ``robots.body.Body`` (its hinge count and neighbour pairs)."""
        return cls(body.hinge_count, body.neighbour_pairs, params, **kw)  # type: ignore[attr-defined]

    def reset(self) -> None:
        """Set every oscillator to ``(x, y) = (-1/sqrt 2, 1/sqrt 2)``."""
        self.state[: self.k] = RESET_STATE[0]
        self.state[self.k :] = RESET_STATE[1]

    def step(self) -> np.ndarray:
        """Advance one control period; returns the new ``(2k,)`` state ``[x, y]``."""
        self.state = self.propagator @ self.state
        return self.state

    def output(self) -> np.ndarray:
        """``(k,)`` outputs ``2 / (1 + exp(-2 x)) - 1`` in [-1, 1] (normalised target angle)."""
        return output_of(self.state[: self.k])

    def reference(self, n: int) -> Reference:
        """Sample the reference from the reset state for ``n`` periods (samples 0..n).

        Resets the network first and leaves it at sample ``n``.

        Args:
            n: number of control periods.

        Returns:
            The :class:`Reference` with ``n + 1`` samples.
        """
        self.reset()
        states = np.empty((n + 1, 2 * self.k))
        states[0] = self.state
        m_t = self.propagator.T
        for t in range(n):
            states[t + 1] = states[t] @ m_t
        self.state = states[n].copy()
        out = output_of(states[:, : self.k])
        xdot = states @ self.matrix[: self.k].T
        phi = out * HINGE_RANGE
        phidot = HINGE_RANGE * (1.0 - out * out) * xdot
        normalised = np.concatenate([out, phidot / HINGE_MAX_SPEED], axis=1)
        return Reference(phi=phi, phidot=phidot, normalised=normalised)


def output_of(x: np.ndarray) -> np.ndarray:
    """The output neuron, eq. 2 with ``w_xo = 1``: ``2 / (1 + exp(-2 x)) - 1``."""
    return 2.0 / (1.0 + np.exp(-2.0 * x)) - 1.0
