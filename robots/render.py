"""Offscreen pictures and frames of a body, through MuJoCo's own renderer.

Needs an OpenGL back end without a screen: ``MUJOCO_GL=egl`` (Mesa's software EGL) or
``MUJOCO_GL=osmesa`` (Debian's libosmesa6). Set it before mujoco is first imported.
"""

from __future__ import annotations

import io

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


class FrameRecorder:
    """Frames of a running trial, a camera following the core; call ``capture`` per step.

    Args:
        sim: the simulation being run (after its reset).
        every: keep one frame for every ``every`` calls to ``capture``.
    """

    def __init__(self, sim: Simulation, every: int = 1, width: int = 320,
                 height: int = 240) -> None:
        self.sim = sim
        self.every = max(1, every)
        self.frames: list[np.ndarray] = []
        self._calls = 0
        self._renderer = mujoco.Renderer(sim.model, height=height, width=width)
        self._camera = _camera(sim, distance=None)
        self._offset = self._camera.lookat - sim.core_position()

    def capture(self) -> None:
        if self._calls % self.every == 0:
            self._camera.lookat[:] = self.sim.core_position() + self._offset
            self._renderer.update_scene(self.sim.data, camera=self._camera)
            self.frames.append(self._renderer.render().copy())
        self._calls += 1

    def close(self) -> None:
        self._renderer.close()

    def __enter__(self) -> FrameRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def png_bytes(image: np.ndarray) -> bytes:
    """Encode an RGB array as PNG."""
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(image).save(buf, format="PNG")
    return buf.getvalue()


def gif_bytes(frames: list[np.ndarray], fps: float = 10.0) -> bytes:
    """Encode RGB frames as a looping animated GIF."""
    from PIL import Image

    if not frames:
        raise ValueError("no frames to encode")
    images = [Image.fromarray(f).convert("P", palette=Image.Palette.ADAPTIVE, colors=128)
              for f in frames]
    buf = io.BytesIO()
    images[0].save(buf, format="GIF", save_all=True, append_images=images[1:],
                   duration=int(round(1000 / fps)), loop=0, optimize=True)
    return buf.getvalue()
