"""Shapes, parameter layout and initialisation shared by both IMC implementations.

Inverse model: ``[y, r + e_fb]`` (4k) -> 4k ReLU -> 4k ReLU -> k tanh.
Forward model: ``[y, u]`` (3k) -> 3k ReLU -> 3k ReLU -> 2k tanh.

All parameters live in one flat float64 vector. The output layers come first
(inverse ``W3, b3``, forward ``W3, b3``), then the hidden layers, so that the
reservoir's learned parameters are the contiguous prefix of that vector.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

VARIANTS = ("vanilla", "reservoir")
INITS = ("default", "thesis")


@dataclass(frozen=True)
class Slot:
    """One parameter tensor in the flat vector.

    Attributes:
        model: ``"inv"`` or ``"fwd"``.
        layer: 0, 1 (hidden) or 2 (output).
        kind: ``"W"`` (shape ``(out, in)``) or ``"b"`` (shape ``(out,)``).
        shape: the tensor's shape.
        offset: start index in the flat vector.
    """

    model: str
    layer: int
    kind: str
    shape: tuple[int, ...]
    offset: int

    @property
    def size(self) -> int:
        """Number of scalars."""
        return int(np.prod(self.shape))


def layer_sizes(k: int) -> dict[str, list[int]]:
    """Widths ``[in, h1, h2, out]`` of both models for ``k`` hinges."""
    return {"inv": [4 * k, 4 * k, 4 * k, k], "fwd": [3 * k, 3 * k, 3 * k, 2 * k]}


def make_layout(k: int) -> tuple[list[Slot], int, int]:
    """The flat layout for ``k`` hinges.

    Returns:
        ``(slots, n_total, n_output)``: every tensor's slot, the total number of
        parameters and the number in the two output layers (the prefix).
    """
    sizes = layer_sizes(k)
    order = [("inv", 2), ("fwd", 2), ("inv", 0), ("inv", 1), ("fwd", 0), ("fwd", 1)]
    slots: list[Slot] = []
    off = 0
    n_output = 0
    for model, layer in order:
        fan_in, fan_out = sizes[model][layer], sizes[model][layer + 1]
        for kind, shape in (("W", (fan_out, fan_in)), ("b", (fan_out,))):
            slot = Slot(model, layer, kind, shape, off)
            slots.append(slot)
            off += slot.size
        if layer == 2:
            n_output = off
    return slots, off, n_output


def learned_count(k: int, variant: str) -> int:
    """Number of learned parameters: all (vanilla) or the output layers (reservoir).

    For ``k`` hinges: vanilla ``(36 k^2 + 9 k) + (24 k^2 + 8 k)``; reservoir
    ``(4 k^2 + k) + (6 k^2 + 2 k)``.
    """
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
    _, n_total, n_output = make_layout(k)
    return n_total if variant == "vanilla" else n_output


def init_params(k: int, rng: np.random.Generator, init: str = "default",
                residual: bool = False) -> np.ndarray:
    """Draw the initial flat parameter vector.

    ``default`` is PyTorch's ``nn.Linear`` default, drawn here from ``rng``: weights and
    biases uniform in ``+-1/sqrt(fan_in)``. ``thesis`` is N(0, 1) for every weight and
    bias (the thesis' libtorch set-up). Tensors are drawn in module order (inverse
    layers 0, 1, 2, then forward layers 0, 1, 2; weight before bias).

    Args:
        k: number of hinges.
        rng: the experiment's generator for the IMC initialisation.
        init: ``"default"`` or ``"thesis"``.
        residual: zero the inverse model's output layer afterwards (the same draws are
            made), so a residual IMC's correction starts at exactly zero.

    Returns:
        ``(n_total,)`` float64.
    """
    if init not in INITS:
        raise ValueError(f"init must be one of {INITS}, got {init!r}")
    slots, n_total, _ = make_layout(k)
    flat = np.empty(n_total)
    by_key = {(s.model, s.layer, s.kind): s for s in slots}
    for model in ("inv", "fwd"):
        for layer in range(3):
            for kind in ("W", "b"):
                s = by_key[(model, layer, kind)]
                fan_in = s.shape[1] if kind == "W" else by_key[(model, layer, "W")].shape[1]
                if init == "thesis":
                    vals = rng.standard_normal(s.size)
                else:
                    bound = 1.0 / np.sqrt(fan_in)
                    vals = rng.uniform(-bound, bound, s.size)
                flat[s.offset : s.offset + s.size] = vals
    if residual:
        for kind in ("W", "b"):
            s = by_key[("inv", 2, kind)]
            flat[s.offset : s.offset + s.size] = 0.0
    return flat
