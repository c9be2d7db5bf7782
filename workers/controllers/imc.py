"""Adaptive internal model control: the implementation that runs (torch, fast path).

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
   (normalised; zero where a residual command was clipped). Both take one Adam step
   (L2 weight decay added to the gradient, as ``torch.optim.Adam(weight_decay=...)``).

How it is fast: at these sizes (k = 6-10 hinges, layers of 18-40 units) the cost of
torch is the per-call overhead of each operation, not the arithmetic, so a control
step is a fixed, short list of calls on preallocated float64 tensors:

- both networks' parameters live in one flat tensor in the shared layout
  (:mod:`workers.controllers.layout`; output layers first, so what the reservoir learns
  is a prefix), their gradients in a second one; every weight matrix, bias and
  gradient is a view made once;
- a layer is ``addmv`` (bias + matrix-vector product) then ``relu_`` / ``tanh_`` into
  its own buffer, and the gradient is written by hand into the gradient views
  (``tanh_backward``, ``outer``, ``mv`` with the transposed weight,
  ``threshold_backward``), so autograd builds no graph (everything runs under
  ``torch.inference_mode``, which a trial's loop enters once through
  :meth:`IMCController.trial_scope`);
- the learned prefix takes one step of torch's fused Adam kernel
  (``torch._fused_adam_``, what ``torch.optim.Adam(fused=True)`` calls), with
  ``torch.optim.Adam``'s functional form as the fallback where that kernel is missing;
- inputs and outputs cross between numpy and torch by copies into and out of
  tensor-owned memory (``Tensor.numpy()`` views); what is only assembled from them
  there (the inverse model's input ``r + e_fb``, the step's three error vectors, the
  per-trial sums of |error|) is numpy arithmetic on those views, a third of a torch
  call's cost each (elementwise subtraction, addition and absolute value, the same
  float64 results); the per-trial sums are read once per trial.

By default the step runs compiled (:mod:`workers.controllers.imc_compiled`: the same
ATen operations in the same order, from C++, so bit-identical; about half the cost, the
Python-side overhead of each call gone); where that cannot be built the Python calls
here run it.

It agrees with the ``nn.Module`` + autograd reference in
:mod:`workers.controllers.imc_torch` to about 1e-12 over 2 trials (tested to 1e-6).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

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

_F64 = torch.float64
_tanh_backward = torch.ops.aten.tanh_backward.grad_input
_relu_backward = torch.ops.aten.threshold_backward.grad_input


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


def _zeros(n: int) -> torch.Tensor:
    return torch.zeros(n, dtype=_F64)


class _Net:
    """One 3-layer MLP as views of the flat parameter and gradient tensors.

    Args:
        model: ``"inv"`` or ``"fwd"``.
        slots: the flat layout.
        params, grads: the flat parameter and gradient tensors.
        x: the input buffer (a view the caller fills before :meth:`forward`).
        out: where the output goes (the caller may pass a view of another buffer).
    """

    def __init__(self, model: str, slots: list, params: torch.Tensor, grads: torch.Tensor,
                 x: torch.Tensor, out: torch.Tensor) -> None:
        by = {(s.model, s.layer, s.kind): s for s in slots if s.model == model}

        def view(t: torch.Tensor, layer: int, kind: str) -> torch.Tensor:
            s = by[(model, layer, kind)]
            return t[s.offset : s.offset + s.size].view(s.shape)

        self.W = [view(params, i, "W") for i in range(3)]
        self.b = [view(params, i, "b") for i in range(3)]
        self.gW = [view(grads, i, "W") for i in range(3)]
        self.gb = [view(grads, i, "b") for i in range(3)]
        self.WT = [w.t() for w in self.W]
        self.x = x
        self.h1 = _zeros(self.W[0].shape[0])
        self.h2 = _zeros(self.W[1].shape[0])
        self.out = out

    def forward(self) -> None:
        """``out = tanh(W2 relu(W1 relu(W0 x + b0) + b1) + b2)``, activations kept."""
        w, b, h1, h2 = self.W, self.b, self.h1, self.h2
        torch.addmv(b[0], w[0], self.x, out=h1).relu_()
        torch.addmv(b[1], w[1], h1, out=h2).relu_()
        torch.addmv(b[2], w[2], h2, out=self.out).tanh_()

    def backward(self, g_out: torch.Tensor, output_only: bool) -> None:
        """Write dL/dparams into the gradient views, given ``g_out = dL/d out``.

        The bias gradient of a layer is the error at its pre-activation, so each is
        computed in place in its bias-gradient view and used from there.
        """
        gb, gW = self.gb, self.gW
        _tanh_backward(g_out, self.out, grad_input=gb[2])
        torch.outer(gb[2], self.h2, out=gW[2])
        if output_only:
            return
        torch.mv(self.WT[2], gb[2], out=gb[1])
        _relu_backward(gb[1], self.h2, 0.0, grad_input=gb[1])
        torch.outer(gb[1], self.h1, out=gW[1])
        torch.mv(self.WT[1], gb[1], out=gb[0])
        _relu_backward(gb[0], self.h1, 0.0, grad_input=gb[0])
        torch.outer(gb[0], self.x, out=gW[0])


def _has_fused_adam() -> bool:
    try:
        p, g, m, v = (torch.zeros(2, dtype=_F64) for _ in range(4))
        torch._fused_adam_([p], [g], [m], [v], [], [torch.ones((), dtype=_F64)], lr=0.1,
                           beta1=0.9, beta2=0.99, weight_decay=0.0, eps=1e-6,
                           amsgrad=False, maximize=False)
    except (AttributeError, RuntimeError, NotImplementedError):
        return False
    return True


class IMCController:
    """Inverse + forward model IMC with online learning (torch, the default ``fast``).

    Args:
        k: number of hinges.
        config: hyperparameters.
        rng: generator for the initial parameters (used once, here).
        name: the controller's name (``imc_<variant>`` unless a preset names it).
        compiled: run the compiled step (True: or raise RuntimeError where it is not
            built), the Python step (False), or the compiled one where it builds (None).
    """

    impl = "fast"
    _fused_adam: bool | None = None  # probed once per process

    def __init__(self, k: int, config: IMCConfig, rng: np.random.Generator,
                 name: str | None = None, compiled: bool | None = None) -> None:
        config.validate()
        self.k = k = int(k)
        self.config = config
        self.name = name or f"imc_{config.variant}"
        self.slots, self.n_total, self.n_output = make_layout(k)
        self.n_learned = n = learned_count(k, config.variant)
        self._output_only = config.variant == "reservoir"
        if IMCController._fused_adam is None:
            IMCController._fused_adam = _has_fused_adam()
        k2 = 2 * k
        with torch.inference_mode():
            # torch's allocator aligns every buffer alike, so each view below sits at
            # the same alignment in every process (BLAS kernels may round differently
            # on differently aligned data).
            self._p = _zeros(self.n_total)
            self._p.copy_(torch.from_numpy(
                init_params(k, rng, config.init, residual=config.residual)))
            self._g = _zeros(self.n_total)
            self._m = _zeros(n)
            self._v = _zeros(n)
            self._step = torch.zeros((), dtype=_F64)
            self._one = torch.ones((), dtype=_F64)
            self._adam_lists = ([self._p[:n]], [self._g[:n]], [self._m], [self._v], [],
                                [self._step])
            # Inputs are copied into these (through their numpy views) each step.
            self._xi = _zeros(4 * k)  # inverse input [y, r + e_fb]
            self._xf = _zeros(3 * k)  # forward input [y, u]
            self._r = _zeros(k2)
            # The three errors of a step are one (numpy) subtraction, _errors = _minuend -
            # _subtrahend, rows: y_pred(t+1) - y(t+1) (the forward model's output error,
            # g_f; row 0 of _minuend is the forward model's output buffer), y(t+1) - y(t)
            # (the "no change" predictor's error), phi(t+1) - phi_ref(t+1) (g_u, the
            # first k columns).
            self._minuend = torch.zeros(3, k2, dtype=_F64)
            self._subtrahend = torch.zeros(3, k2, dtype=_F64)
            self._errors = torch.zeros(3, k2, dtype=_F64)
            inv_out = _zeros(k) if config.residual else self._xf[k2:]
            self.inv = _Net("inv", self.slots, self._p, self._g, self._xi, inv_out)
            self.fwd = _Net("fwd", self.slots, self._p, self._g, self._xf, self._minuend[0])
            self._u = self._xf[k2:]
            self._r_k = self._r[:k]
            self._unclipped = torch.ones(k, dtype=_F64)
            self._abs_u = _zeros(k)
            self._g_f = self._errors[0]
            self._g_u = self._errors[2, :k]
            self._err_sums = torch.zeros(2, k2, dtype=_F64)
            self._abs_diffs = torch.zeros(2, k2, dtype=_F64)  # scratch for |error|
            self._y_next = _zeros(k2)  # the compiled step's copy of y(t+1)
        self._xi_np, self._xf_np = self._xi.numpy(), self._xf.numpy()
        self._r_np = self._r.numpy()
        self._minuend_np, self._subtrahend_np = self._minuend.numpy(), self._subtrahend.numpy()
        self._u_np = self._u.numpy()
        self._pred_np, self._xi_r_np = self._minuend_np[0], self._xi_np[k2:]
        self._errors_np = self._errors.numpy()
        self._diffs_np = self._errors_np[:2]
        self._abs_diffs_np = self._abs_diffs.numpy()
        self._err_sums_np = self._err_sums.numpy()
        self._y_next_np = self._y_next.numpy()
        self._kernel = self._compiled_step() if compiled is not False else None
        if compiled and self._kernel is None:
            raise RuntimeError("the compiled IMC step is not available here "
                               "(workers.controllers.imc_compiled says why)")
        self.reset_trial()

    def _compiled_step(self) -> object | None:
        """The compiled step on this controller's buffers, or None (not built here, or
        no fused Adam kernel, which it calls)."""
        from workers.controllers.imc_compiled import step_module

        module = step_module() if self._fused_adam else None
        if module is None:
            return None
        k2, n, c = 2 * self.k, self.n_learned, self.config
        bufs = {"y": self._xf[:k2], "r": self._r, "r_k": self._r_k, "xi_r": self._xi[k2:],
                "u": self._u, "abs_u": self._abs_u, "unclipped": self._unclipped,
                "y_next": self._y_next, "errors": self._errors, "g_u": self._g_u,
                "abs_diffs": self._abs_diffs, "err_sums": self._err_sums, "one": self._one,
                "learned": self._p[:n], "learned_grad": self._g[:n], "adam_m": self._m,
                "adam_v": self._v, "adam_step": self._step}
        for prefix, net in (("inv_", self.inv), ("fwd_", self.fwd)):
            for i in range(3):
                bufs.update({f"{prefix}W{i}": net.W[i], f"{prefix}b{i}": net.b[i],
                             f"{prefix}gW{i}": net.gW[i], f"{prefix}gb{i}": net.gb[i]})
            bufs.update({f"{prefix}x": net.x, f"{prefix}h1": net.h1, f"{prefix}h2": net.h2,
                         f"{prefix}out": net.out})
        return module.Step(bufs, c.lr, c.beta1, c.beta2, c.weight_decay, c.eps, c.residual,
                           self._output_only)

    @property
    def step_path(self) -> str:
        """``"compiled"`` (:mod:`workers.controllers.imc_compiled`) or ``"python"``: which
        of the two bit-identical step paths runs."""
        return "python" if self._kernel is None else "compiled"

    @property
    def params(self) -> np.ndarray:
        """``(n_total,)`` every parameter in the flat layout (a numpy view of the tensor)."""
        return self._p.numpy()

    @property
    def step_count(self) -> int:
        """Adam steps taken so far."""
        return int(self._step.item())

    def flat_params(self) -> np.ndarray:
        """``(n_total,)`` a copy of every parameter in the flat layout."""
        return self._p.numpy().copy()

    # -- trial ------------------------------------------------------------------------
    def reset_trial(self) -> None:
        """Forget the previous prediction (``e_fb = 0`` at the first step) and statistics."""
        self._have_pred = False
        self._steps = 0
        with torch.inference_mode():
            self._err_sums.zero_()

    def trial_scope(self) -> torch.inference_mode:
        """The context a trial's loop runs in: torch's inference mode, entered once.

        Every buffer is an inference tensor, which torch changes in place only in that
        mode; entering it once per trial instead of twice per control step saves about
        3 us a step. :meth:`command` and :meth:`observe` enter it themselves when
        called outside it.
        """
        return torch.inference_mode()

    def command(self, y: np.ndarray, r_next: np.ndarray) -> np.ndarray:
        """``u = inv([y, r_next + e_fb])`` and the forward prediction of the next state.

        Args:
            y: ``(2k,)`` normalised state.
            r_next: ``(2k,)`` normalised reference of the next sample.

        Returns:
            ``(k,)`` command in [-1, 1] (a new array).
        """
        if torch.is_inference_mode_enabled():
            return self._command(y, r_next)
        with torch.inference_mode():
            return self._command(y, r_next)

    def _command(self, y: np.ndarray, r_next: np.ndarray) -> np.ndarray:
        k2 = 2 * self.k
        self._xi_np[:k2] = y
        self._xf_np[:k2] = y
        if self._kernel is not None:
            self._r_np[:] = r_next
            self._kernel.command(self._have_pred and self.config.feedback)
            self._have_pred = True
            return self._u_np.copy()
        if self._have_pred and self.config.feedback:
            # The forward output still holds y_pred(t), made at the previous step.
            np.subtract(self._pred_np, y, out=self._xi_r_np)
            np.add(self._xi_r_np, r_next, out=self._xi_r_np)
        else:
            self._xi_r_np[:] = r_next
        self.inv.forward()  # writes u into the forward input unless residual
        if self.config.residual:
            self._r_np[:] = r_next
            u = torch.add(self._r_k, self.inv.out, out=self._u)
            torch.lt(torch.abs(u, out=self._abs_u), 1.0, out=self._unclipped)
            u.clamp_(-1.0, 1.0)
        self.fwd.forward()
        self._have_pred = True
        return self._u_np.copy()

    def observe(self, y_next: np.ndarray, r_next: np.ndarray) -> None:
        """Learn from the state reached: forward-model error and feedback error.

        Args:
            y_next: ``(2k,)`` normalised state after the command.
            r_next: ``(2k,)`` the reference passed to :meth:`command`.
        """
        if torch.is_inference_mode_enabled():
            self._observe(y_next, r_next)
        else:
            with torch.inference_mode():
                self._observe(y_next, r_next)

    def _observe(self, y_next: np.ndarray, r_next: np.ndarray) -> None:
        if self._kernel is not None:
            self._y_next_np[:] = y_next
            self._r_np[:] = r_next
            self._kernel.observe()
            self._steps += 1
            return
        c = self.config
        k, a, b = self.k, self._minuend_np, self._subtrahend_np
        a[1] = y_next
        a[2, :k] = y_next[:k]
        b[0] = y_next
        b[1] = self._xf_np[: 2 * k]
        b[2, :k] = r_next[:k]
        # The error vectors are assembled in the tensors' own memory, as the inputs are.
        np.subtract(a, b, out=self._errors_np)
        np.abs(self._diffs_np, out=self._abs_diffs_np)
        np.add(self._err_sums_np, self._abs_diffs_np, out=self._err_sums_np)
        g_u = self._g_u
        if c.residual:
            g_u.mul_(self._unclipped)  # a clipped command cannot be corrected further
        self.fwd.backward(self._g_f, self._output_only)
        self.inv.backward(g_u, self._output_only)
        if self._fused_adam:
            self._step.add_(self._one)
            torch._fused_adam_(*self._adam_lists, lr=c.lr, beta1=c.beta1, beta2=c.beta2,
                               weight_decay=c.weight_decay, eps=c.eps, amsgrad=False,
                               maximize=False)
        else:
            self._adam_fallback()
        self._steps += 1

    def _adam_fallback(self) -> None:
        """``torch.optim.Adam``'s own single-tensor step (for a torch without the kernel)."""
        from torch.optim.adam import adam

        c = self.config
        adam(*self._adam_lists, foreach=False, amsgrad=False, beta1=c.beta1, beta2=c.beta2,
             lr=c.lr, weight_decay=c.weight_decay, eps=c.eps, maximize=False)

    # -- statistics and state ---------------------------------------------------------
    def prediction_error(self) -> float | None:
        """Mean over this trial's steps of mean |y_pred - y| (normalised units)."""
        if self._steps == 0:
            return None
        return float(self._err_sums[0].sum()) / (self._steps * 2 * self.k)

    def prediction_baseline(self) -> float | None:
        """Mean |y(t+1) - y(t)| this trial: the error of predicting "no change".

        The forward model's raw error grows with the motion it has to predict (an
        IMC that barely moves is easy to predict); its error relative to this
        baseline is the fair measure of what it has learned.
        """
        if self._steps == 0:
            return None
        return float(self._err_sums[1].sum()) / (self._steps * 2 * self.k)

    def predict(self, y: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The forward model's prediction ``fwd([y, u])`` now (no state changes).

        Args:
            y: ``(2k,)`` normalised state.
            u: ``(k,)`` command.

        Returns:
            ``(2k,)`` predicted next state.
        """
        f = self.fwd
        with torch.inference_mode():
            x = torch.from_numpy(np.concatenate([y, u]).astype(np.float64))
            h = torch.addmv(f.b[0], f.W[0], x).relu_()
            h = torch.addmv(f.b[1], f.W[1], h).relu_()
            return torch.addmv(f.b[2], f.W[2], h).tanh_().numpy().copy()

    def learned_mask(self) -> np.ndarray:
        """``(n_total,)`` bool: which flat parameters learn."""
        mask = np.zeros(self.n_total, dtype=bool)
        mask[: self.n_learned] = True
        return mask

    def state_arrays(self) -> dict[str, np.ndarray]:
        """Learned parameters, Adam moments and step (frozen ones follow from the seed)."""
        return {
            "params": self._p[: self.n_learned].numpy().copy(),
            "adam_m": self._m.numpy().copy(),
            "adam_v": self._v.numpy().copy(),
            "adam_step": np.array([self.step_count], dtype=np.int64),
        }

    def load_state_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        """Restore :meth:`state_arrays` (shapes checked)."""
        n = self.n_learned
        vals = {}
        for key in ("params", "adam_m", "adam_v"):
            a = np.ascontiguousarray(arrays[key], dtype=np.float64)
            if a.shape != (n,):
                raise ValueError(f"checkpoint {key} has shape {a.shape}, expected {(n,)}")
            vals[key] = torch.from_numpy(a)
        step = int(np.asarray(arrays["adam_step"]).reshape(-1)[0])
        with torch.inference_mode():
            self._p[:n].copy_(vals["params"])
            self._m.copy_(vals["adam_m"])
            self._v.copy_(vals["adam_v"])
            self._step.fill_(float(step))
