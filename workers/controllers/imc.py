"""Adaptive internal model control, fast path (numpy, hand-derived gradients).

Per control step ``t`` (docs/imc.md):

1. ``e_fb = y_pred(t) - y(t)`` (zero at the first step of a trial), where ``y_pred(t)``
   is the forward model's prediction made at ``t - 1``.
2. ``u(t) = inv([y(t), r(t+1) + e_fb])``, then ``y_pred(t+1) = fwd([y(t), u(t)])``.
   With ``residual`` the command is ``clip(r(t+1)[:k] + u(t), -1, 1)`` instead: the
   inverse model learns a correction to the open-loop command, starting from zero
   (its output layer starts at zero), rather than the identity map from scratch.
3. After the plant moved, the forward model learns from its prediction error
   (``L = 1/2 |y_pred(t+1) - y(t+1)|^2``) and the inverse model by feedback-error
   learning: the error at its output is ``dL/du = phi(t+1) - phi_ref(t+1)``
   (normalised). Both take one Adam step (L2 weight decay added to the gradient, as
   ``torch.optim.Adam(weight_decay=...)``).

The arithmetic mirrors :mod:`workers.controllers.imc_torch` (the ``nn.Module``
reference), with which it agrees to 1e-6 (tested), at a fraction of the cost.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from workers.controllers.layout import INITS, VARIANTS, init_params, learned_count, make_layout
from workers.ranges import Range

IMC_RANGES: dict[str, Range] = {
    "lr": Range(0.0, 1.0, lo_open=True),
    "beta1": Range(0.0, 1.0, hi_open=True),
    "beta2": Range(0.0, 1.0, hi_open=True),
    "eps": Range(0.0, 1.0, lo_open=True),
    "weight_decay": Range(0.0, 1.0),
}
"""The range of each numeric IMC option (``controller_options``)."""


@dataclass(frozen=True)
class IMCConfig:
    """IMC hyperparameters (thesis Table 2 by default).

    Attributes:
        variant: ``"vanilla"`` (all layers learn) or ``"reservoir"`` (output layers only).
        init: ``"default"`` (PyTorch's) or ``"thesis"`` (N(0, 1)).
        lr: Adam learning rate, in (0, 1].
        beta1: Adam first-moment decay, in [0, 1).
        beta2: Adam second-moment decay, in [0, 1).
        eps: Adam denominator constant, in (0, 1].
        weight_decay: L2 weight decay added to the gradient, in [0, 1].
        feedback: feed ``e_fb = y_pred - y`` into the inverse model (the IMC loop, on by
            default); off is an ablation (the inverse model then sees ``r(t+1)`` only).
        residual: command ``r(t+1)`` plus the inverse model's output (a learned
            correction that starts at zero) instead of the output alone.
    """

    variant: str = "reservoir"
    init: str = "default"
    lr: float = 0.005
    beta1: float = 0.9
    beta2: float = 0.99
    eps: float = 1e-6
    weight_decay: float = 1e-3
    feedback: bool = True
    residual: bool = False

    def validate(self) -> None:
        """Raise ValueError naming the first bad field."""
        if self.variant not in VARIANTS:
            raise ValueError(f"variant must be one of {VARIANTS}, got {self.variant!r}")
        if self.init not in INITS:
            raise ValueError(f"init must be one of {INITS}, got {self.init!r}")
        for name, bounds in IMC_RANGES.items():
            bounds.check(name, getattr(self, name))
        if not isinstance(self.feedback, bool):
            raise ValueError(f"feedback must be a bool, got {self.feedback!r}")
        if not isinstance(self.residual, bool):
            raise ValueError(f"residual must be a bool, got {self.residual!r}")


class _Net:
    """Views of one 3-layer MLP's tensors in the flat parameter/gradient vectors."""

    def __init__(self, model: str, slots: list, params: np.ndarray, grads: np.ndarray) -> None:
        by = {(s.model, s.layer, s.kind): s for s in slots if s.model == model}
        self.W = []
        self.b = []
        self.gW = []
        self.gb = []
        for layer in range(3):
            sw, sb = by[(model, layer, "W")], by[(model, layer, "b")]
            self.W.append(params[sw.offset : sw.offset + sw.size].reshape(sw.shape))
            self.b.append(params[sb.offset : sb.offset + sb.size])
            self.gW.append(grads[sw.offset : sw.offset + sw.size].reshape(sw.shape))
            self.gb.append(grads[sb.offset : sb.offset + sb.size])
        self.x = np.zeros(self.W[0].shape[1])
        self.h1 = np.zeros(self.W[0].shape[0])
        self.h2 = np.zeros(self.W[1].shape[0])
        self.out = np.zeros(self.W[2].shape[0])

    def forward(self) -> np.ndarray:
        """Forward pass on ``self.x``; keeps activations for :meth:`backward`."""
        w, b = self.W, self.b
        h1 = w[0] @ self.x
        h1 += b[0]
        np.maximum(h1, 0.0, out=h1)
        h2 = w[1] @ h1
        h2 += b[1]
        np.maximum(h2, 0.0, out=h2)
        z = w[2] @ h2
        z += b[2]
        self.h1, self.h2 = h1, h2
        self.out = np.tanh(z)
        return self.out

    def backward(self, g_out: np.ndarray, output_only: bool) -> None:
        """Write dL/dparams into the gradient views, given ``g_out = dL/d out``."""
        dz = g_out * (1.0 - self.out * self.out)
        np.outer(dz, self.h2, out=self.gW[2])
        self.gb[2][:] = dz
        if output_only:
            return
        dh = self.W[2].T @ dz
        dh *= self.h2 > 0.0
        np.outer(dh, self.h1, out=self.gW[1])
        self.gb[1][:] = dh
        dh1 = self.W[1].T @ dh
        dh1 *= self.h1 > 0.0
        np.outer(dh1, self.x, out=self.gW[0])
        self.gb[0][:] = dh1


class IMCController:
    """Inverse + forward model IMC with online learning (fast numpy path).

    Args:
        k: number of hinges.
        config: hyperparameters.
        rng: generator for the initial parameters (used once, here).
        name: the controller's name (``imc_<variant>`` unless a preset names it).
    """

    def __init__(self, k: int, config: IMCConfig, rng: np.random.Generator,
                 name: str | None = None) -> None:
        config.validate()
        self.k = int(k)
        self.config = config
        self.name = name or f"imc_{config.variant}"
        self.slots, self.n_total, self.n_output = make_layout(self.k)
        self.n_learned = learned_count(self.k, config.variant)
        self.params = init_params(self.k, rng, config.init, residual=config.residual)
        self._unclipped = np.ones(self.k, dtype=bool)
        self.grads = np.zeros(self.n_total)
        self.m = np.zeros(self.n_learned)
        self.v = np.zeros(self.n_learned)
        self.step_count = 0
        self._tmp = np.zeros(self.n_learned)
        self._tmp2 = np.zeros(self.n_learned)
        self.inv = _Net("inv", self.slots, self.params, self.grads)
        self.fwd = _Net("fwd", self.slots, self.params, self.grads)
        self._output_only = config.variant == "reservoir"
        self.reset_trial()

    # -- trial ------------------------------------------------------------------------
    def reset_trial(self) -> None:
        """Forget the previous prediction (``e_fb = 0`` at the first step) and statistics."""
        self._y_pred: np.ndarray | None = None
        self._pred_err_sum = 0.0
        self._base_err_sum = 0.0
        self._pred_err_n = 0

    def command(self, y: np.ndarray, r_next: np.ndarray) -> np.ndarray:
        """``u = inv([y, r_next + e_fb])`` and the forward prediction of the next state.

        Args:
            y: ``(2k,)`` normalised state.
            r_next: ``(2k,)`` normalised reference of the next sample.

        Returns:
            ``(k,)`` command in (-1, 1).
        """
        k2 = 2 * self.k
        xi = self.inv.x
        xi[:k2] = y
        if self._y_pred is None or not self.config.feedback:
            xi[k2:] = r_next
        else:
            np.add(r_next, self._y_pred, out=xi[k2:])
            xi[k2:] -= y
        u = self.inv.forward()
        if self.config.residual:
            u = r_next[: self.k] + u
            np.less(np.abs(u), 1.0, out=self._unclipped)
            u = np.clip(u, -1.0, 1.0)
        xf = self.fwd.x
        xf[:k2] = y
        xf[k2:] = u
        self.fwd.forward()
        return u

    def observe(self, y_next: np.ndarray, r_next: np.ndarray) -> None:
        """Learn from the state reached: forward-model error and feedback error.

        Args:
            y_next: ``(2k,)`` normalised state after the command.
            r_next: ``(2k,)`` the reference passed to :meth:`command`.
        """
        k = self.k
        y_pred = self.fwd.out
        g_f = y_pred - y_next
        self._pred_err_sum += float(np.abs(g_f).mean())
        self._base_err_sum += float(np.abs(y_next - self.fwd.x[: 2 * k]).mean())
        self._pred_err_n += 1
        g_u = y_next[:k] - r_next[:k]
        if self.config.residual:
            g_u = g_u * self._unclipped  # a clipped command cannot be corrected further
        self.fwd.backward(g_f, self._output_only)
        self.inv.backward(g_u, self._output_only)
        self._adam()
        self._y_pred = y_pred.copy()

    def _adam(self) -> None:
        c = self.config
        n = self.n_learned
        p = self.params[:n]
        g = self.grads[:n]
        m, v, tmp = self.m, self.v, self._tmp
        self.step_count += 1
        if c.weight_decay:
            np.multiply(p, c.weight_decay, out=tmp)
            g += tmp
        # m = lerp(m, g, 1 - beta1); v = beta2 v + (1 - beta2) g^2  (torch's order)
        np.subtract(g, m, out=tmp)
        tmp *= 1.0 - c.beta1
        m += tmp
        v *= c.beta2
        np.multiply(g, g, out=tmp)
        tmp *= 1.0 - c.beta2
        v += tmp
        bc1 = 1.0 - c.beta1**self.step_count
        bc2 = 1.0 - c.beta2**self.step_count
        step_size = c.lr / bc1
        np.sqrt(v, out=tmp)
        tmp /= bc2**0.5
        tmp += c.eps
        np.divide(m, tmp, out=self._tmp2)
        self._tmp2 *= step_size
        p -= self._tmp2

    # -- statistics and state ---------------------------------------------------------
    def prediction_error(self) -> float | None:
        """Mean over this trial's steps of mean |y_pred - y| (normalised units)."""
        if self._pred_err_n == 0:
            return None
        return self._pred_err_sum / self._pred_err_n

    def prediction_baseline(self) -> float | None:
        """Mean |y(t+1) - y(t)| this trial: the error of predicting "no change".

        The forward model's raw error grows with the motion it has to predict (an
        IMC that barely moves is easy to predict); its error relative to this
        baseline is the fair measure of what it has learned.
        """
        if self._pred_err_n == 0:
            return None
        return self._base_err_sum / self._pred_err_n

    def learned_mask(self) -> np.ndarray:
        """``(n_total,)`` bool: which flat parameters learn."""
        mask = np.zeros(self.n_total, dtype=bool)
        mask[: self.n_learned] = True
        return mask

    def state_arrays(self) -> dict[str, np.ndarray]:
        """Learned parameters, Adam moments and step (frozen ones follow from the seed)."""
        return {
            "params": self.params[: self.n_learned].copy(),
            "adam_m": self.m.copy(),
            "adam_v": self.v.copy(),
            "adam_step": np.array([self.step_count], dtype=np.int64),
        }

    def load_state_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        """Restore :meth:`state_arrays` (shapes checked)."""
        for key, n in (("params", self.n_learned), ("adam_m", self.n_learned),
                       ("adam_v", self.n_learned)):
            a = np.asarray(arrays[key], dtype=np.float64)
            if a.shape != (n,):
                raise ValueError(f"checkpoint {key} has shape {a.shape}, expected {(n,)}")
        self.params[: self.n_learned] = arrays["params"]
        self.m[:] = arrays["adam_m"]
        self.v[:] = arrays["adam_v"]
        self.step_count = int(np.asarray(arrays["adam_step"]).reshape(-1)[0])
