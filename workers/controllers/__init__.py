"""Controllers: open loop and adaptive IMC (vanilla and reservoir)."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from workers.controllers.base import Controller, OpenLoop
from workers.controllers.imc import IMCConfig, IMCController

CONTROLLERS = ("open_loop", "imc_vanilla", "imc_reservoir")
IMC_OPTION_KEYS = ("init", "lr", "beta1", "beta2", "eps", "weight_decay", "feedback", "impl")


def make_controller(
    name: str, k: int, options: Mapping[str, object], rng: np.random.Generator
) -> Controller:
    """Build a controller by name.

    Args:
        name: ``"open_loop"``, ``"imc_vanilla"`` or ``"imc_reservoir"``.
        k: number of hinges.
        options: IMC options (``init``, ``lr``, ``beta1``, ``beta2``, ``eps``,
            ``weight_decay``, ``feedback``, ``impl`` = ``"fast"`` | ``"torch"``); CPG options are
            ignored here.
        rng: generator for the IMC initialisation.

    Returns:
        A fresh controller.
    """
    if name == "open_loop":
        return OpenLoop(k)
    if name not in CONTROLLERS:
        raise ValueError(f"controller must be one of {CONTROLLERS}, got {name!r}")
    kw = {key: options[key] for key in IMC_OPTION_KEYS if key in options and key != "impl"}
    config = IMCConfig(variant=name.removeprefix("imc_"), **kw)  # type: ignore[arg-type]
    impl = options.get("impl", "fast")
    if impl == "torch":
        from workers.controllers.imc_torch import TorchIMCController

        return TorchIMCController(k, config, rng)
    if impl != "fast":
        raise ValueError(f"controller_options.impl must be 'fast' or 'torch', got {impl!r}")
    return IMCController(k, config, rng)


__all__ = ["CONTROLLERS", "Controller", "IMCConfig", "IMCController", "OpenLoop",
           "make_controller"]
