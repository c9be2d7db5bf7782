"""The module catalogue: the thesis' Table 6 constants and the V1 module geometry.

Sizes are full edge lengths in metres, masses in kilograms. The servo figures (range,
top speed, stall torque) are the Towerpro MG996R's as the thesis gives them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

HINGE_RANGE = 0.25 * math.pi
"""Joint range of a hinge, +- this many radians."""
HINGE_MAX_SPEED = 5.24
"""No-load speed of the servo, rad/s."""
HINGE_STALL_TORQUE = 0.92
"""Stall torque of the servo, N*m."""


@dataclass(frozen=True)
class ModuleType:
    """One kind of module: its box, its mass and the slots its children attach to.

    Attributes:
        name: the type's name in body files.
        size: (length along the attachment axis, width, height) in m.
        mass: in kg.
        slots: child slot names, each with its direction in quarter turns
            counter-clockwise from the module's forward axis.
    """

    name: str
    size: tuple[float, float, float]
    mass: float
    slots: dict[str, int]


CORE = ModuleType(
    name="core",
    size=(0.089, 0.089, 0.0603),
    mass=0.250,
    slots={"front": 0, "left": 1, "back": 2, "right": 3},
)
BRICK = ModuleType(
    name="brick",
    size=(0.063, 0.063, 0.0603),
    mass=0.030,
    slots={"front": 0, "left": 1, "right": 3},
)
HINGE = ModuleType(
    name="hinge",
    size=(0.1035, 0.053, 0.053),
    mass=0.069,
    slots={"front": 0},
)

MODULE_TYPES: dict[str, ModuleType] = {m.name: m for m in (CORE, BRICK, HINGE)}
"""Every module type a body file may name (the core only at the root)."""
