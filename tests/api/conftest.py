import pytest

from tests.service.support import ensure_ray


@pytest.fixture
def ray_address() -> str:
    """The address of the session's local Ray cluster (started once, on first use)."""
    return ensure_ray()
