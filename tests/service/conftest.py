import os

import pytest

# MuJoCo picks its GL backend when first imported: offscreen EGL for pictures and gaits.
os.environ.setdefault("MUJOCO_GL", "egl")

from tests.service.support import ensure_ray


@pytest.fixture
def ray_address() -> str:
    """The address of the session's local Ray cluster (started once, on first use)."""
    return ensure_ray()
