"""Pictures of bodies and animated gaits of best trials, rendered offscreen on demand.

Rendering costs seconds (MuJoCo through Mesa's software EGL), so every result is cached
on disk under ``settings.media_dir``, keyed by what determines it: the body's MJCF hash
for a picture; the experiment, its best trial and the size for a gait. A new best trial
(an extended experiment) is a new key, so a stale gait is never served.
"""

from __future__ import annotations

import hashlib
import os
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from service.bodies import Body, render_body_png
from workers.spec import ExperimentSpec

GAIT_FRAMES = 120
"""Frames of a gait animation at most (a 60 s trial: one every 0.5 s)."""
GAIT_FPS = 10.0

_locks: dict[str, threading.Lock] = {}
_locks_guard = threading.Lock()


def _lock(key: str) -> threading.Lock:
    with _locks_guard:
        return _locks.setdefault(key, threading.Lock())


def cached(media_dir: Path, key: str, suffix: str, make: Callable[[], bytes]) -> bytes:
    """The cached bytes of ``key``, made once (concurrent requests wait for the first)."""
    name = hashlib.sha256(key.encode()).hexdigest()[:32] + suffix
    path = media_dir / name
    with _lock(key):
        if path.is_file():
            return path.read_bytes()
        data = make()
        media_dir.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(path.suffix + f".{os.getpid()}.tmp")
        tmp.write_bytes(data)
        tmp.replace(path)
        return data


def body_picture(media_dir: Path, body: Body, width: int = 480, height: int = 360) -> bytes:
    """A PNG of the settled body."""
    from robots.mjcf import mjcf_hash

    key = f"body:{mjcf_hash(body)}:{width}x{height}"
    return cached(media_dir, key, ".png", lambda: render_body_png(body, width, height))


def render_gait(spec: dict[str, Any], params: list[float], checkpoint_before: bytes | None,
                width: int = 320, height: int = 240) -> bytes:
    """An animated GIF of one trial replayed without noise, the camera on the core."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    from robots.render import FrameRecorder, gif_bytes
    from workers.experiment import ExperimentContext

    exp = ExperimentSpec.from_dict(spec)
    ctx = ExperimentContext(exp)
    if checkpoint_before is not None:
        ctx.load(checkpoint_before)
    every = max(1, -(-exp.control_steps // GAIT_FRAMES))
    ctx.sim.reset()
    with FrameRecorder(ctx.sim, every=every, width=width, height=height) as rec:
        rec.capture()
        params_array = np.asarray(params, dtype=np.float64)
        ctx.run_trial(params_array, 0.0, 0, on_step=lambda _sim: rec.capture())
    return gif_bytes(rec.frames, fps=GAIT_FPS)


def gait(media_dir: Path, experiment_id: int, trial: int, spec: dict[str, Any],
         params: list[float], checkpoint_before: bytes | None,
         width: int = 320, height: int = 240) -> bytes:
    """The cached gait GIF of an experiment's best trial."""
    key = f"gait:{experiment_id}:{trial}:{spec['seed']}:{width}x{height}"
    return cached(media_dir, key, ".gif",
                  lambda: render_gait(spec, params, checkpoint_before, width, height))

