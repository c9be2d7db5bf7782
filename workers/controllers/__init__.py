"""Controllers: open loop, a fixed feedback law and adaptive IMC (vanilla and reservoir,
as the thesis built them or residual).

Two IMC controllers are presets: ``imc_vanilla_residual`` and ``imc_reservoir_residual``
are ``imc_vanilla`` / ``imc_reservoir`` with :data:`RESIDUAL_PRESET` (``residual: true,
lr: 0.001``) under the grid's own ``controller_options``, so one grid can hold the
thesis' IMC, the residual IMC and the baselines side by side.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from workers.controllers.base import Controller, OpenLoop
from workers.controllers.feedback import DEFAULT_GAIN, ProportionalFeedback, check_gain
from workers.controllers.imc import IMCConfig, IMCController

CONTROLLERS = (
    "open_loop",
    "p_feedback",
    "imc_vanilla",
    "imc_reservoir",
    "imc_vanilla_residual",
    "imc_reservoir_residual",
)
IMC_OPTION_KEYS = ("init", "lr", "beta1", "beta2", "eps", "weight_decay", "feedback",
                   "residual", "impl")
FEEDBACK_OPTION_KEYS = ("gain",)
CONTROLLER_OPTION_KEYS = IMC_OPTION_KEYS + FEEDBACK_OPTION_KEYS
IMC_IMPLS = ("fast", "torch")
"""The IMC implementations (``controller_options.impl``): ``fast`` (the default,
:class:`~workers.controllers.imc.IMCController`: torch tensors, hand-written gradients,
torch's fused Adam) and ``torch`` (:class:`~workers.controllers.imc_torch.TorchIMCController`,
the ``nn.Module`` + autograd reference it is tested against, several times slower). Both
are torch and float64, and start from the same parameters."""
DEFAULT_IMPL = "fast"
RESIDUAL_PRESET: dict[str, Any] = {"residual": True, "lr": 0.001}
"""What the ``*_residual`` controllers add: a correction on top of the reference,
learned at a rate below the one-sample gradient-noise floor of the thesis' 0.005."""


def is_imc(name: str) -> bool:
    """Whether the controller is an IMC (learns, needs a checkpoint to resume)."""
    return name.startswith("imc_")


def controller_config(name: str, options: Mapping[str, object]) -> IMCConfig | float | None:
    """What a controller name and the grid's options make, validated.

    Returns:
        The :class:`IMCConfig` of an IMC, the gain of ``p_feedback``, None for open loop.

    Raises:
        ValueError: an unknown controller, a bad option, or a residual preset whose
            ``residual`` option is switched off.
    """
    if name not in CONTROLLERS:
        raise ValueError(f"controller must be one of {CONTROLLERS}, got {name!r}")
    # Options belong to a whole grid: every value is checked, whichever controller runs.
    gain = check_gain(options.get("gain", DEFAULT_GAIN))
    kw: dict[str, Any] = {}
    if name.endswith("_residual"):
        if options.get("residual", True) is not True:
            raise ValueError(f"residual: {name} is the residual preset; it cannot be "
                             "residual: false (use the controller without _residual)")
        kw.update(RESIDUAL_PRESET)
    kw.update({key: options[key] for key in IMC_OPTION_KEYS if key in options and key != "impl"})
    variant = name.removeprefix("imc_").removesuffix("_residual") if is_imc(name) else "reservoir"
    config = IMCConfig(variant=variant, **kw)
    config.validate()
    if name == "open_loop":
        return None
    if name == "p_feedback":
        return gain
    return config


def make_controller(
    name: str, k: int, options: Mapping[str, object], rng: np.random.Generator
) -> Controller:
    """Build a controller by name.

    Args:
        name: one of :data:`CONTROLLERS`.
        k: number of hinges.
        options: the controller options (IMC: ``init``, ``lr``, ``beta1``, ``beta2``,
            ``eps``, ``weight_decay``, ``feedback``, ``residual``, ``impl``, one of
            :data:`IMC_IMPLS`; p_feedback: ``gain``); CPG options are ignored here.
        rng: generator for the IMC initialisation.

    Returns:
        A fresh controller.
    """
    config = controller_config(name, options)
    if config is None:
        return OpenLoop(k)
    if isinstance(config, float):
        return ProportionalFeedback(k, config)
    impl = options.get("impl", DEFAULT_IMPL)
    if impl == "torch":
        from workers.controllers.imc_torch import TorchIMCController

        return TorchIMCController(k, config, rng, name=name)
    if impl != "fast":
        raise ValueError(f"controller_options.impl must be one of {IMC_IMPLS}, got {impl!r}")
    return IMCController(k, config, rng, name=name)


__all__ = ["CONTROLLERS", "CONTROLLER_OPTION_KEYS", "DEFAULT_IMPL", "IMC_IMPLS",
           "RESIDUAL_PRESET", "Controller",
           "IMCConfig", "IMCController", "OpenLoop", "ProportionalFeedback",
           "controller_config", "is_imc", "make_controller"]
