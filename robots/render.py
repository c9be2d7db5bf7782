"""Offscreen pictures and frames of a body, through MuJoCo's own renderer.

Needs an OpenGL back end without a screen: ``MUJOCO_GL=egl`` (Mesa's software EGL) or
``MUJOCO_GL=osmesa`` (Debian's libosmesa6). Set it before mujoco is first imported.

What is drawn besides the body:

* a body picture (:func:`body_picture`) marks the core's forward axis (the heading the
  target direction is measured from) with a green arrow on the floor, and numbers each
  hinge ``0 .. k-1`` in the controllers' order: hinge ``i`` is the one whose oscillator
  weight is parameter ``i`` (``w_osc[<hinge path>]``, ``robots.body.Body.parameter_names``);
* a gait (:class:`FrameRecorder`) draws the target direction as a green arrow on the
  floor from the start, the start as a disc and the path so far as a line, with a camera
  that follows the core at a distance set from the body's extent (the whole robot stays
  in frame), and writes the trial time in a corner.

The software renderer spends most of a frame on the shadow map and the floor's
reflection; frames here have neither (the light is straight above, so the shadow is
hardly seen, and its map left dashes on the far floor): about 5x faster at 480x360.
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from robots.mjcf import hinge_joint_name
from robots.sim import Simulation

ELEVATION = -35.0
"""Camera elevation, degrees (negative: looking down)."""
VIEW_TURN = 60.0
"""The camera looks this many degrees left of the arrow it shows (the body's forward axis
or the target direction), so the arrow points to the right and a little away."""
MARGIN = 1.15
"""Room around the body's bounding sphere in the frame."""

ARROW_RGBA = (0.13, 0.63, 0.24, 1.0)
"""The forward / target direction arrow (green)."""
TRAIL_RGBA = (0.15, 0.15, 0.20, 0.85)
TRAIL_SEGMENTS = 80
"""Line segments of the path drawn in a frame at most."""
TRAIL_WIDTH_PX = 3.0
START_RGBA = (1.0, 1.0, 1.0, 1.0)
LABEL_FILL = (255, 255, 255)
LABEL_EDGE = (20, 20, 30)
LABEL_TEXT = (20, 20, 30)
FLOOR_Z = 0.002
"""Height of the marks drawn on the floor (above it, so that they are not z-fighting)."""


# ----------------------------------------------------------------------------- camera


def bounding_sphere(sim: Simulation) -> tuple[np.ndarray, float]:
    """Centre and radius of the sphere around the body's bounding box now, m."""
    lo, hi = sim.bounding_box()
    return (lo + hi) / 2, max(0.05, 0.5 * float(np.linalg.norm(hi - lo)))


def fit_distance(radius: float, width: int, height: int, fovy: float = 45.0) -> float:
    """Camera distance at which a sphere of ``radius`` fits the frame (with MARGIN)."""
    half_v = math.radians(fovy) / 2
    half_h = math.atan(math.tan(half_v) * width / height)
    return MARGIN * radius / math.sin(min(half_v, half_h))


def free_camera(lookat: np.ndarray, distance: float, azimuth: float,
                elevation: float = ELEVATION) -> mujoco.MjvCamera:
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = lookat
    cam.distance = distance
    cam.azimuth = azimuth
    cam.elevation = elevation
    return cam


def _camera(sim: Simulation, width: int = 640, height: int = 480,
            azimuth: float | None = None) -> mujoco.MjvCamera:
    """A camera on the settled body, the whole of it in frame, its forward axis to the
    right."""
    centre, radius = bounding_sphere(sim)
    if azimuth is None:
        azimuth = math.degrees(sim.core_heading()) + VIEW_TURN
    fovy = float(sim.model.vis.global_.fovy)
    return free_camera(centre, fit_distance(radius, width, height, fovy), azimuth)


def project(scene: mujoco.MjvScene, point: np.ndarray, width: int,
            height: int) -> tuple[float, float] | None:
    """Pixel (x right, y down) of a world point in the last rendered scene; None if it
    is behind the camera."""
    cam = scene.camera[0]
    pos = np.asarray(cam.pos, dtype=float)
    forward = np.asarray(cam.forward, dtype=float)
    up = np.asarray(cam.up, dtype=float)
    right = np.cross(forward, up)
    rel = np.asarray(point, dtype=float) - pos
    z = float(rel @ forward)
    if z <= 1e-9:
        return None
    near = float(cam.frustum_near)
    xn = float(rel @ right) * near / z
    yn = float(rel @ up) * near / z
    top, bottom = float(cam.frustum_top), float(cam.frustum_bottom)
    half = float(cam.frustum_width) or 0.5 * (width / height) * (top - bottom)
    left = float(cam.frustum_center) - half
    return (xn - left) / (2 * half) * width, (top - yn) / (top - bottom) * height


# ---------------------------------------------------------------------------- marks


def _room(scene: mujoco.MjvScene) -> bool:
    return scene.ngeom < scene.maxgeom


def add_connector(scene: mujoco.MjvScene, kind: int, start, end, width: float,
                  rgba) -> None:
    """A capsule, arrow or cylinder from ``start`` to ``end`` in the scene (decor)."""
    if not _room(scene):
        return
    g = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(g, kind, np.zeros(3), np.zeros(3), np.eye(3).ravel(),
                        np.asarray(rgba, dtype=np.float32))
    mujoco.mjv_connector(g, kind, width, np.asarray(start, dtype=float),
                         np.asarray(end, dtype=float))
    g.category = mujoco.mjtCatBit.mjCAT_DECOR
    scene.ngeom += 1


def add_arrow(scene: mujoco.MjvScene, start, end, width: float, rgba=ARROW_RGBA) -> None:
    """A flat arrow from ``start`` to ``end`` (level points, on the floor): a shaft and
    two barbs, each a capsule of radius ``width``."""
    start = np.asarray(start, dtype=float)
    end = np.asarray(end, dtype=float)
    d = end - start
    length = float(np.linalg.norm(d[:2]))
    if length <= 0:
        return
    capsule = mujoco.mjtGeom.mjGEOM_CAPSULE
    add_connector(scene, capsule, start, end, width, rgba)
    barb = min(0.35 * length, max(8 * width, 0.15 * length))
    back = math.atan2(d[1], d[0]) + math.pi
    for turn in (-0.5, 0.5):
        a = back + turn
        add_connector(scene, capsule, end,
                      end + barb * np.array([math.cos(a), math.sin(a), 0.0]), width, rgba)


def add_disc(scene: mujoco.MjvScene, centre, radius: float, rgba=START_RGBA) -> None:
    if not _room(scene):
        return
    g = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_CYLINDER,
                        np.array([radius, radius, 0.001]), np.asarray(centre, dtype=float),
                        np.eye(3).ravel(), np.asarray(rgba, dtype=np.float32))
    g.category = mujoco.mjtCatBit.mjCAT_DECOR
    scene.ngeom += 1


def _flat(xy, z: float = FLOOR_Z) -> np.ndarray:
    return np.array([float(xy[0]), float(xy[1]), z])


def _renderer(sim: Simulation, width: int, height: int) -> mujoco.Renderer:
    return mujoco.Renderer(sim.model, height=height, width=width)


def check_renderer(sim: Simulation) -> None:
    """Raises what MuJoCo raises where offscreen rendering does not work (no GL)."""
    _renderer(sim, 8, 8).close()


def _scene_flags(renderer: mujoco.Renderer) -> None:
    """No shadows, no reflection (set after each ``update_scene``)."""
    renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
    renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0


# --------------------------------------------------------------------------- labels


def _font(size: int):
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow without FreeType: the small bitmap font
        return ImageFont.load_default()


def draw_badges(image: np.ndarray, badges: list[tuple[str, float, float]],
                size: int = 13) -> np.ndarray:
    """Round white badges with text (hinge numbers) centred on pixels, drawn over
    ``image``; returns a new array."""
    from PIL import Image, ImageDraw

    pic = Image.fromarray(image)
    draw = ImageDraw.Draw(pic)
    font = _font(size)
    for text, x, y in badges:
        box = draw.textbbox((0, 0), text, font=font)
        r = max(box[2] - box[0], box[3] - box[1]) / 2 + 3
        draw.ellipse((x - r, y - r, x + r, y + r), fill=LABEL_FILL, outline=LABEL_EDGE, width=1)
        draw.text((x, y), text, font=font, fill=LABEL_TEXT, anchor="mm")
    return np.asarray(pic).copy()


def draw_caption(image: np.ndarray, text: str, xy: tuple[float, float], size: int = 13,
                 colour=(20, 110, 40), anchor: str = "lm") -> np.ndarray:
    """Text with a light outline at a pixel of ``image``; returns a new array."""
    from PIL import Image, ImageDraw

    pic = Image.fromarray(image)
    draw = ImageDraw.Draw(pic)
    draw.text(xy, text, font=_font(size), fill=colour, anchor=anchor, stroke_width=2,
              stroke_fill=(255, 255, 255))
    return np.asarray(pic).copy()


# ------------------------------------------------------------------------- pictures


@dataclass
class Picture:
    """A rendered body picture and where its marks are (pixels, x right, y down).

    Attributes:
        image: RGB (height, width, 3), uint8, with the marks drawn.
        hinges: ``(hinge number, x, y)`` of each hinge's badge, in hinge order.
        forward: pixel of the core and of the forward arrow's tip.
    """

    image: np.ndarray
    hinges: list[tuple[int, float, float]] = field(default_factory=list)
    forward: tuple[tuple[float, float], tuple[float, float]] | None = None


def hinge_anchors(sim: Simulation) -> list[np.ndarray]:
    """World position of each hinge's axis, in hinge order, m."""
    out = []
    for i in range(sim.k):
        jid = sim.model.joint(hinge_joint_name(i)).id
        out.append(sim.data.xanchor[jid].copy())
    return out


def reach(sim: Simulation, direction: np.ndarray) -> float:
    """How far the body reaches from the core along a level unit ``direction``, m."""
    core = sim.core_position()
    far = 0.0
    for g in range(1, sim.model.ngeom):
        rot = sim.data.geom_xmat[g].reshape(3, 3)
        half = float(np.abs(rot.T @ direction) @ sim.model.geom_size[g])
        far = max(far, float((sim.data.geom_xpos[g] - core) @ direction) + half)
    return far


def fill_frame(renderer: mujoco.Renderer, sim: Simulation, cam: mujoco.MjvCamera,
               points: np.ndarray, width: int, height: int, fill: float = 0.86) -> None:
    """Moves ``cam`` along its view until ``points`` span ``fill`` of the frame's
    width or height (whichever they reach first), centred."""
    for _ in range(4):
        renderer.update_scene(sim.data, camera=cam)
        pix = [project(renderer.scene, p, width, height) for p in points]
        if any(p is None for p in pix):
            cam.distance *= 1.5
            continue
        xs = np.array([p[0] for p in pix])
        ys = np.array([p[1] for p in pix])
        span = max((xs.max() - xs.min()) / width, (ys.max() - ys.min()) / height)
        if span <= 0:
            return
        # re-centre: shift the look-at point by the offset of the points' middle
        mid = np.array([(xs.max() + xs.min()) / 2 - width / 2,
                        (ys.max() + ys.min()) / 2 - height / 2])
        glcam = renderer.scene.camera[0]
        forward = np.asarray(glcam.forward, dtype=float)
        up = np.asarray(glcam.up, dtype=float)
        right = np.cross(forward, up)
        top, bottom = float(glcam.frustum_top), float(glcam.frustum_bottom)
        metres_per_px = cam.distance * (top - bottom) / float(glcam.frustum_near) / height
        shift = (mid[0] * right - mid[1] * up) * metres_per_px
        shift[2] = 0.0
        cam.lookat[:] = np.asarray(cam.lookat) + shift
        ratio = span / fill
        cam.distance *= ratio
        if abs(ratio - 1) < 0.03 and np.abs(mid).max() < 0.02 * width:
            return


def body_picture(sim: Simulation, width: int = 640, height: int = 480,
                 marks: bool = True) -> Picture:
    """The body now, its forward axis pointing right, with (``marks``) the forward
    arrow on the floor in front of it and each hinge's number."""
    if not marks:
        cam = _camera(sim, width, height)
        with _renderer(sim, width, height) as renderer:
            renderer.update_scene(sim.data, camera=cam)
            _scene_flags(renderer)
            return Picture(renderer.render().copy())
    heading = sim.core_heading()
    core = sim.core_position()
    ahead = np.array([math.cos(heading), math.sin(heading), 0.0])
    _, radius = bounding_sphere(sim)
    start = _flat(core + ahead * (reach(sim, ahead) + 0.03))
    tip = start + ahead * max(0.12, 0.6 * radius)
    lo, hi = sim.bounding_box()
    lo, hi = np.minimum(lo, tip), np.maximum(hi, tip)
    centre, radius = (lo + hi) / 2, 0.5 * float(np.linalg.norm(hi - lo))
    fovy = float(sim.model.vis.global_.fovy)
    cam = free_camera(centre, fit_distance(radius, width, height, fovy),
                      math.degrees(heading) + VIEW_TURN)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                        for z in (lo[2], hi[2])])
    with _renderer(sim, width, height) as renderer:
        fill_frame(renderer, sim, cam, corners, width, height)
        renderer.update_scene(sim.data, camera=cam)
        _scene_flags(renderer)
        add_arrow(renderer.scene, start, tip, width=max(0.006, 0.02 * radius))
        image = renderer.render().copy()
        scene = renderer.scene
        hinges = []
        for i, p in enumerate(hinge_anchors(sim)):
            xy = project(scene, p, width, height)
            if xy is not None:
                hinges.append((i, xy[0], xy[1]))
        p0 = project(scene, start, width, height)
        p1 = project(scene, tip, width, height)
    forward = (p0, p1) if p0 is not None and p1 is not None else None
    size = max(11, round(height / 30))
    image = draw_badges(image, [(str(i), x, y) for i, x, y in hinges], size=size)
    if forward is not None:
        (x0, y0), (x1, y1) = forward
        label_at = ((x0 + x1) / 2, min(y0, y1) - 0.6 * size)
        image = draw_caption(image, "forward", label_at, size=size, anchor="md")
    return Picture(image, hinges, forward)


def render_frame(sim: Simulation, width: int = 640, height: int = 480) -> np.ndarray:
    """The current state as an RGB array (height, width, 3), uint8, without marks."""
    return body_picture(sim, width, height, marks=False).image


# ----------------------------------------------------------------------------- gaits


class FrameRecorder:
    """Frames of a running trial; call ``capture`` after each control period.

    The camera follows the core: it looks at the core (at the settled body's mid
    height) from a distance that fits the body's bounding sphere (the largest seen so
    far, so it never zooms in again), at a fixed azimuth: the target direction points
    right and a little away. On the floor: the target direction as an arrow from the
    start, the start as a disc, and (``trail``) the core's path so far.

    Args:
        sim: the simulation being run (after its reset).
        every: keep one frame for every ``every`` calls to ``capture``.
        target: the target direction in the world frame, rad (None: no arrow; the
            camera then looks as for the body's forward axis).
        trail: draw the path so far.
        clock: write the simulated time in a corner.
    """

    def __init__(self, sim: Simulation, every: int = 1, width: int = 320,
                 height: int = 240, target: float | None = None, trail: bool = True,
                 clock: bool = True) -> None:
        self.sim = sim
        self.every = max(1, every)
        self.width, self.height = width, height
        self.frames: list[np.ndarray] = []
        self.trail = trail
        self.clock = clock
        self._calls = 0
        self._renderer = _renderer(sim, width, height)
        self._fovy = float(sim.model.vis.global_.fovy)
        centre, self._radius = bounding_sphere(sim)
        self._height = float(centre[2])
        self._start = sim.core_position()
        self.target = target
        heading = sim.core_heading() if target is None else target
        self._camera = free_camera(self._lookat(), self._distance(), math.degrees(heading)
                                   + VIEW_TURN, ELEVATION + 5.0)
        self._path: list[np.ndarray] = [self._start[:2].copy()]

    def _lookat(self) -> np.ndarray:
        p = self.sim.core_position()
        return np.array([p[0], p[1], self._height])

    def _distance(self) -> float:
        return fit_distance(self._radius, self.width, self.height, self._fovy)

    def _marks(self) -> None:
        scene = self._renderer.scene
        r = self._radius
        start = _flat(self._start)
        add_disc(scene, start, max(0.02, 0.12 * r))
        if self.target is not None:
            ahead = np.array([math.cos(self.target), math.sin(self.target), 0.0])
            length = max(4 * r, 1.0)
            add_arrow(scene, start, start + ahead * length, width=max(0.015, 0.06 * r))
        if self.trail and len(self._path) > 1:
            # Lines, not capsules (a capsule costs the software renderer ~0.7 ms), at
            # most TRAIL_SEGMENTS of them.
            pts = self._path
            stride = max(1, -(-(len(pts) - 1) // TRAIL_SEGMENTS))
            keep = pts[::stride] if (len(pts) - 1) % stride == 0 else [*pts[::stride], pts[-1]]
            for a, b in zip(keep[:-1], keep[1:], strict=True):
                add_connector(scene, mujoco.mjtGeom.mjGEOM_LINE, _flat(a, 2 * FLOOR_Z),
                              _flat(b, 2 * FLOOR_Z), TRAIL_WIDTH_PX, TRAIL_RGBA)

    def capture(self) -> None:
        if self.trail:
            self._path.append(self.sim.core_position()[:2].copy())
        if self._calls % self.every == 0:
            _, radius = bounding_sphere(self.sim)
            self._radius = max(self._radius, radius)
            self._camera.lookat[:] = self._lookat()
            self._camera.distance = self._distance()
            self._renderer.update_scene(self.sim.data, camera=self._camera)
            _scene_flags(self._renderer)
            self._marks()
            frame = self._renderer.render().copy()
            if self.clock:
                frame = draw_caption(frame, f"t = {self.sim.time:5.1f} s", (8, 12),
                                     size=max(11, round(self.height / 24)),
                                     colour=(30, 30, 40))
            self.frames.append(frame)
        self._calls += 1

    def close(self) -> None:
        self._renderer.close()

    def __enter__(self) -> FrameRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# --------------------------------------------------------------------------- encoding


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


def webp_bytes(frames: list[np.ndarray], fps: float = 10.0, quality: int = 70,
               method: int = 2) -> bytes:
    """Encode RGB frames as a looping animated WebP (lossy; ``method`` 0 fastest .. 6)."""
    from PIL import Image

    if not frames:
        raise ValueError("no frames to encode")
    images = [Image.fromarray(f) for f in frames]
    buf = io.BytesIO()
    images[0].save(buf, format="WEBP", save_all=True, append_images=images[1:],
                   duration=int(round(1000 / fps)), loop=0, quality=quality, method=method)
    return buf.getvalue()


def webm_available() -> bool:
    """Whether WebM video can be encoded here (the ``imageio-ffmpeg`` package)."""
    try:
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        return False
    return True


def webm_bytes(frames: list[np.ndarray], fps: float = 10.0) -> bytes:
    """Encode RGB frames as a WebM video (VP8, the encoder's real-time mode): every
    browser's ``<video>`` plays it, at a fraction of an animated WebP's size."""
    import tempfile
    from pathlib import Path

    import imageio_ffmpeg

    if not frames:
        raise ValueError("no frames to encode")
    height, width = frames[0].shape[:2]
    with tempfile.TemporaryDirectory(prefix="nursery-webm-") as tmp:
        out = Path(tmp) / "gait.webm"
        writer = imageio_ffmpeg.write_frames(
            str(out), (width, height), fps=fps, codec="libvpx", quality=None,
            bitrate="900k", pix_fmt_out="yuv420p", macro_block_size=1,
            output_params=["-deadline", "realtime", "-cpu-used", "8", "-an"],
        )
        writer.send(None)  # start the encoder
        for frame in frames:
            writer.send(np.ascontiguousarray(frame))
        writer.close()
        return out.read_bytes()
