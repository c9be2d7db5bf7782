import pytest

from tests.service.support import ensure_ray


@pytest.fixture(scope="session")
def ray_address() -> str:
    """The session's local Ray cluster (started once)."""
    return ensure_ray()
