"""MJCF from a body tree: one MuJoCo model per body, the servo inside MuJoCo's C loop.

Frames: every module's MJCF body has its origin on the face it attaches by, its x axis
pointing away from its parent (the core's origin is its centre). A hinge is two MJCF
bodies, the frame fixed to the parent and the arm, joined at the module's centre by a
joint about the module's local y axis; a hinge turned 90 degrees therefore swings about
a vertical axis, one at 0 lifts its child.

The servo: a position actuator (kp, force limit) plus damping and armature on the joint.
At full torque the damping alone caps the speed at force_limit / damping, which with the
defaults is the servo's 5.24 rad/s no-load speed. Damping lives on the joint, not as the
actuator's kv, because MuJoCo clips an actuator's kv term together with its force.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field
from xml.sax.saxutils import quoteattr

from robots.body import Body, ModuleNode
from robots.modules import (
    CORE,
    HINGE,
    HINGE_MAX_SPEED,
    HINGE_RANGE,
    HINGE_STALL_TORQUE,
)

_DIRECTIONS = ((1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0))
_SPAWN_CLEARANCE = 0.002
"""Gap below the core at spawn, m: the body drops this far and settles."""


@dataclass(frozen=True)
class ServoParams:
    """The servo model; the defaults give the thesis' 0.92 N*m and 5.24 rad/s."""

    kp: float = 3.0
    force_limit: float = HINGE_STALL_TORQUE
    damping: float = HINGE_STALL_TORQUE / HINGE_MAX_SPEED
    armature: float = 0.001
    joint_range: float = HINGE_RANGE


@dataclass(frozen=True)
class PhysicsParams:
    """World settings: the thesis' flat plane, gravity, and the integrator."""

    timestep: float = 0.005
    gravity: float = -9.81
    floor_friction: float = 1.0
    servo: ServoParams = field(default_factory=ServoParams)
    fixed_base: bool = False
    """Weld the core to the world (for tests of a single servo)."""


def hinge_joint_name(i: int) -> str:
    return f"hinge{i}"


def build_mjcf(body: Body, params: PhysicsParams | None = None) -> str:
    """The MJCF document of one body on a floor.

    Args:
        body: a validated body.
        params: physics settings; the defaults are the thesis'.

    Returns:
        MJCF XML text with one joint and one position actuator per hinge, in the order of
        ``body.hinges`` (named ``hinge0``, ``hinge1``, ...), and the core body ``core``.
    """
    params = params or PhysicsParams()
    servo = params.servo
    hinge_number = {h.module: h.index for h in body.hinges}
    core_half_h = CORE.size[2] / 2
    lines: list[str] = []

    def emit(node: ModuleNode, depth: int) -> None:
        ind = "  " * depth
        mtype = node.type
        length, width, height = mtype.size
        mass = mtype.mass
        if node.parent is None:
            z = core_half_h + _SPAWN_CLEARANCE
            lines.append(f'{ind}<body name="core" pos="0 0 {z:.6f}">')
            if not params.fixed_base:
                lines.append(f'{ind}  <freejoint name="root"/>')
            lines.append(_box(ind + "  ", "core_geom", (0, 0, 0), (length, width, height), mass,
                              "core"))
            lines.append(f'{ind}  <site name="core_site" pos="0 0 0" size="0.005"/>')
            lines.append(f'{ind}  <camera name="track" mode="trackcom" pos="0 -1.4 1.0" '
                         'xyaxes="1 0 0 0 0.58 0.81"/>')
            for c in node.children:
                emit(body.modules[c], depth + 1)
            lines.append(f"{ind}</body>")
            return
        pos, quat = _attachment(body, node)
        name = f"m{node.index}"
        lines.append(f'{ind}<body name={quoteattr(name)} pos="{_v(pos)}" quat="{_v(quat)}">')
        if mtype is HINGE:
            half = length / 2
            i = hinge_number[node.index]
            lines.append(_box(ind + "  ", f"{name}_frame", (half / 2, 0, 0), (half, width, height),
                              mass / 2, "hinge"))
            lines.append(f'{ind}  <body name="{name}_arm" pos="{half:.6f} 0 0">')
            lines.append(
                f'{ind}    <joint name="{hinge_joint_name(i)}" type="hinge" axis="0 1 0" '
                f'range="{-servo.joint_range:.6f} {servo.joint_range:.6f}" limited="true" '
                f'damping="{servo.damping:.6f}" armature="{servo.armature:.6f}"/>'
            )
            lines.append(_box(ind + "    ", f"{name}_arm_geom", (half / 2, 0, 0),
                              (half, width, height), mass / 2, "hinge_arm"))
            for c in node.children:
                emit(body.modules[c], depth + 2)
            lines.append(f"{ind}  </body>")
        else:
            lines.append(_box(ind + "  ", f"{name}_geom", (length / 2, 0, 0),
                              (length, width, height), mass, "brick"))
            for c in node.children:
                emit(body.modules[c], depth + 1)
        lines.append(f"{ind}</body>")

    emit(body.modules[0], 2)
    actuators = [
        f'    <position name="servo{h.index}" joint="{hinge_joint_name(h.index)}" '
        f'kp="{servo.kp:.6f}" ctrlrange="{-servo.joint_range:.6f} {servo.joint_range:.6f}" '
        f'ctrllimited="true" forcerange="{-servo.force_limit:.6f} {servo.force_limit:.6f}" '
        'forcelimited="true"/>'
        for h in body.hinges
    ]
    mu = params.floor_friction
    return "\n".join(
        [
            f"<mujoco model={quoteattr(body.name)}>",
            '  <compiler angle="radian" autolimits="true"/>',
            f'  <option timestep="{params.timestep}" gravity="0 0 {params.gravity}" '
            'integrator="implicitfast"/>',
            '  <visual><global offwidth="1280" offheight="960"/></visual>',
            # Contacts twice as stiff as MuJoCo's default (time constant 2 timesteps):
            # slammed boxes otherwise sink up to 9 mm into the floor.
            f'  <default><geom solref="{2 * params.timestep:.6f} 1"/></default>',
            "  <asset>",
            '    <texture name="grid" type="2d" builtin="checker" rgb1=".82 .84 .86" '
            'rgb2=".72 .74 .77" width="300" height="300"/>',
            '    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0.05"/>',
            '    <material name="core" rgba="0.95 0.80 0.15 1"/>',
            '    <material name="brick" rgba="0.20 0.45 0.85 1"/>',
            '    <material name="hinge" rgba="0.85 0.30 0.25 1"/>',
            '    <material name="hinge_arm" rgba="0.95 0.55 0.45 1"/>',
            "  </asset>",
            "  <worldbody>",
            '    <light pos="0 0 3" dir="0 0 -1" directional="true"/>',
            f'    <geom name="floor" type="plane" size="0 0 0.05" material="grid" '
            f'friction="{mu} 0.005 0.0001" contype="1" conaffinity="1"/>',
            *lines,
            "  </worldbody>",
            "  <actuator>",
            *actuators,
            "  </actuator>",
            "</mujoco>",
            "",
        ]
    )


def mjcf_hash(body: Body, params: PhysicsParams | None = None) -> str:
    """SHA-256 of the body's MJCF: the provenance that says which robot ran."""
    return hashlib.sha256(build_mjcf(body, params).encode()).hexdigest()


def _box(ind: str, name: str, centre, size, mass: float, material: str) -> str:
    # Robot geoms collide with the floor only (contype 2 meets conaffinity 1 of the floor
    # one way; two robot geoms never meet): self-collision is off, as parent and child
    # boxes touch by construction.
    half = tuple(s / 2 for s in size)
    return (
        f'{ind}<geom name={quoteattr(name)} type="box" pos="{_v(centre)}" size="{_v(half)}" '
        f'mass="{mass:.6f}" material="{material}" contype="2" conaffinity="1"/>'
    )


def _attachment(body: Body, node: ModuleNode) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Position and orientation of a module's frame in its parent's MJCF body frame."""
    parent = body.modules[node.parent]
    turns = parent.type.slots[node.slot]
    dx, dy = _DIRECTIONS[turns]
    if parent.type is CORE:
        half = CORE.size[0] / 2
        pos = (dx * half, dy * half, 0.0)
    elif parent.type is HINGE:
        # The child hangs on the arm body, whose origin is the joint at the module centre.
        pos = (HINGE.size[0] / 2, 0.0, 0.0)
    else:
        half = parent.type.size[0] / 2
        pos = (half + dx * half, dy * half, 0.0)
    yaw = turns * math.pi / 2
    roll = math.radians(node.rotation)
    qz = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
    qx = (math.cos(roll / 2), math.sin(roll / 2), 0.0, 0.0)
    return pos, _quat_mul(qz, qx)


def _quat_mul(a, b) -> tuple[float, float, float, float]:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def _v(values) -> str:
    return " ".join(f"{0.0 if abs(v) < 1e-12 else v:.6f}" for v in values)
