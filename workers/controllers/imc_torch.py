"""Adaptive internal model control, ``nn.Module`` reference implementation.

Same rules, shapes and initial values as :class:`workers.controllers.imc.IMCController`
(the implementation that runs by default) but written the plain way: ``nn.Sequential``
models, the losses' gradients by autograd and ``torch.optim.Adam``. It is the
specification the fast implementation is tested against and can be chosen in an
experiment with ``controller_options: {impl: torch}`` (several times slower).
"""

from __future__ import annotations

from contextlib import AbstractContextManager, nullcontext

import numpy as np
import torch
from torch import nn

from workers.controllers.imc import IMCConfig
from workers.controllers.layout import init_params, layer_sizes, learned_count, make_layout


def _mlp(sizes: list[int]) -> nn.Sequential:
    return nn.Sequential(
        nn.Linear(sizes[0], sizes[1]),
        nn.ReLU(),
        nn.Linear(sizes[1], sizes[2]),
        nn.ReLU(),
        nn.Linear(sizes[2], sizes[3]),
        nn.Tanh(),
    ).double()


class TorchIMCController:
    """IMC with ``nn.Module`` models (reference).

    Args:
        k: number of hinges.
        config: hyperparameters.
        rng: generator for the initial parameters (same draws as the fast path).
        name: the controller's name (``imc_<variant>`` unless a preset names it).
    """

    impl = "torch"

    def __init__(self, k: int, config: IMCConfig, rng: np.random.Generator,
                 name: str | None = None) -> None:
        config.validate()
        self.k = int(k)
        self.config = config
        self.name = name or f"imc_{config.variant}"
        sizes = layer_sizes(self.k)
        self.inverse = _mlp(sizes["inv"])
        self.forward_model = _mlp(sizes["fwd"])
        self.slots, self.n_total, self.n_output = make_layout(self.k)
        self.n_learned = learned_count(self.k, config.variant)
        self._load_flat(init_params(self.k, rng, config.init, residual=config.residual))
        for model in (self.inverse, self.forward_model):
            for i, layer in enumerate(m for m in model if isinstance(m, nn.Linear)):
                learn = config.variant == "vanilla" or i == 2
                layer.weight.requires_grad_(learn)
                layer.bias.requires_grad_(learn)
        self.optimizer = torch.optim.Adam(
            self.learned_parameters(),
            lr=config.lr,
            betas=(config.beta1, config.beta2),
            eps=config.eps,
            weight_decay=config.weight_decay,
        )
        self.reset_trial()

    def _tensor(self, model: str, layer: int, kind: str) -> torch.Tensor:
        net = self.inverse if model == "inv" else self.forward_model
        lin = [m for m in net if isinstance(m, nn.Linear)][layer]
        return lin.weight if kind == "W" else lin.bias

    def _load_flat(self, flat: np.ndarray) -> None:
        with torch.no_grad():
            for s in self.slots:
                vals = flat[s.offset : s.offset + s.size].reshape(s.shape)
                self._tensor(s.model, s.layer, s.kind).copy_(torch.from_numpy(vals))

    def flat_params(self) -> np.ndarray:
        """``(n_total,)`` all parameters in the shared flat layout."""
        flat = np.empty(self.n_total)
        for s in self.slots:
            t = self._tensor(s.model, s.layer, s.kind).detach().numpy().reshape(-1)
            flat[s.offset : s.offset + s.size] = t
        return flat

    def learned_parameters(self) -> list[torch.Tensor]:
        """The tensors that learn, in flat-layout order."""
        out = []
        for s in self.slots:
            if s.offset < self.n_learned:
                out.append(self._tensor(s.model, s.layer, s.kind))
        return out

    def trial_scope(self) -> AbstractContextManager:
        """Nothing to set up: this reference learns through autograd, outside any mode."""
        return nullcontext()

    def reset_trial(self) -> None:
        """Forget the previous prediction and the statistics."""
        self._y_pred: torch.Tensor | None = None
        self._pred_err_sum = 0.0
        self._base_err_sum = 0.0
        self._pred_err_n = 0

    def command(self, y: np.ndarray, r_next: np.ndarray) -> np.ndarray:
        """``u = inv([y, r_next + e_fb])``; keeps the graph for :meth:`observe`."""
        self._y_now = np.asarray(y, dtype=np.float64).copy()
        yt = torch.from_numpy(self._y_now)
        rt = torch.from_numpy(np.asarray(r_next, dtype=np.float64))
        if self._y_pred is None or not self.config.feedback:
            e_fb = torch.zeros_like(yt)
        else:
            e_fb = self._y_pred - yt
        self._u = self.inverse(torch.cat([yt, rt + e_fb]))
        cmd = self._u.detach()
        self._grad_mask = torch.ones(self.k, dtype=torch.float64)
        if self.config.residual:
            cmd = rt[: self.k] + cmd
            self._grad_mask = (cmd.abs() < 1.0).to(torch.float64)
            cmd = cmd.clamp(-1.0, 1.0)
        self._y_pred_next = self.forward_model(torch.cat([yt, cmd]))
        return cmd.numpy().copy()

    def observe(self, y_next: np.ndarray, r_next: np.ndarray) -> None:
        """One Adam step on ``1/2 |y_pred - y|^2`` plus the feedback-error term ``<u, g_u>``."""
        k = self.k
        yn = torch.from_numpy(np.asarray(y_next, dtype=np.float64))
        rn = torch.from_numpy(np.asarray(r_next, dtype=np.float64))
        err_f = self._y_pred_next - yn
        self._pred_err_sum += float(err_f.detach().abs().mean())
        self._base_err_sum += float(np.abs(np.asarray(y_next) - self._y_now).mean())
        self._pred_err_n += 1
        loss_f = 0.5 * (err_f * err_f).sum()
        g_u = (yn[:k] - rn[:k]).detach() * self._grad_mask
        loss_i = (self._u * g_u).sum()
        self.optimizer.zero_grad(set_to_none=False)
        (loss_f + loss_i).backward()
        self.optimizer.step()
        self._y_pred = self._y_pred_next.detach().clone()

    def prediction_error(self) -> float | None:
        """Mean over this trial's steps of mean |y_pred - y|."""
        return None if self._pred_err_n == 0 else self._pred_err_sum / self._pred_err_n

    def prediction_baseline(self) -> float | None:
        """Mean |y(t+1) - y(t)| this trial (the "no change" predictor's error)."""
        return None if self._pred_err_n == 0 else self._base_err_sum / self._pred_err_n

    def predict(self, y: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The forward model's prediction ``fwd([y, u])`` now (no state changes)."""
        with torch.no_grad():
            x = torch.from_numpy(np.concatenate([y, u]).astype(np.float64))
            return self.forward_model(x).numpy().copy()

    def state_arrays(self) -> dict[str, np.ndarray]:
        """Same format as the fast path's checkpoint arrays."""
        m = np.zeros(self.n_learned)
        v = np.zeros(self.n_learned)
        step = 0
        for s, p in zip((s for s in self.slots if s.offset < self.n_learned),
                        self.learned_parameters(), strict=True):
            st = self.optimizer.state.get(p)
            if st:
                m[s.offset : s.offset + s.size] = st["exp_avg"].numpy().reshape(-1)
                v[s.offset : s.offset + s.size] = st["exp_avg_sq"].numpy().reshape(-1)
                step = int(st["step"])
        return {
            "params": self.flat_params()[: self.n_learned],
            "adam_m": m,
            "adam_v": v,
            "adam_step": np.array([step], dtype=np.int64),
        }

    def load_state_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        """Restore :meth:`state_arrays`."""
        flat = self.flat_params()
        flat[: self.n_learned] = arrays["params"]
        self._load_flat(flat)
        step = int(np.asarray(arrays["adam_step"]).reshape(-1)[0])
        if step == 0:
            return
        for s, p in zip((s for s in self.slots if s.offset < self.n_learned),
                        self.learned_parameters(), strict=True):
            sl = slice(s.offset, s.offset + s.size)
            self.optimizer.state[p] = {
                "step": torch.tensor(float(step), dtype=torch.float64),
                "exp_avg": torch.from_numpy(arrays["adam_m"][sl].reshape(s.shape).copy()),
                "exp_avg_sq": torch.from_numpy(arrays["adam_v"][sl].reshape(s.shape).copy()),
            }
