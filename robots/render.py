"""Offscreen pictures and frames of a body, through MuJoCo's own renderer.

Needs an OpenGL back end without a screen: ``MUJOCO_GL=egl`` (Mesa's software EGL) or
``MUJOCO_GL=osmesa`` (Debian's libosmesa6). Set it before mujoco is first imported.
"""

from __future__ import annotations

import io
from collections.abc import Iterator

import mujoco
import numpy as np

from robots.sim import Simulation


def _camera(sim: Simulation, distance: float | None = None) -> mujoco.MjvCamera:
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    lo, hi = sim.bounding_box()
    extent = max(0.3, float(np.max(hi - lo)))
    cam.distance = distance or 1.3 * extent
    cam.azimuth = 135.0
    cam.elevation = -35.0
    cam.lookat[:] = (lo + hi) / 2
    return cam


def render_frame(sim: Simulation, width: int = 640, height: int = 480) -> np.ndarray:
    """The current state as an RGB array (height, width, 3), uint8."""
    with mujoco.Renderer(sim.model, height=height, width=width) as renderer:
        renderer.update_scene(sim.data, camera=_camera(sim))
        return renderer.render().copy()


def frames(sim: Simulation, commands: Iterator[np.ndarray], every: int = 2,
           width: int = 320, height: int = 240) -> Iterator[np.ndarray]:
    """Frames of a trial driven by ``commands``, one for every ``every`` control periods."""
    with mujoco.Renderer(sim.model, height=height, width=width) as renderer:
        cam = _camera(sim)
        offset = cam.lookat - sim.core_position()
        for n, u in enumerate(commands):
            sim.step(u)
            if n % every == 0:
                cam.lookat[:] = sim.core_position() + offset
                renderer.update_scene(sim.data, camera=cam)
                yield renderer.render().copy()


def png_bytes(image: np.ndarray) -> bytes:
    """Encode an RGB array as PNG (matplotlib's writer, already a dependency)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.image

    buf = io.BytesIO()
    matplotlib.image.imsave(buf, image, format="png")
    return buf.getvalue()
