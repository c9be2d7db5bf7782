"""``/health``: liveness and whether the service works as it should; no token needed.

``status`` is ``ok``, or ``degraded`` with a ``reason`` (database writes failing, the
Ray cluster lost and being restarted, the service lease in trouble). Either way the
answer is a 200: the process is alive and answers.
"""

from __future__ import annotations

import importlib.metadata

from fastapi import APIRouter

from api.deps import NurseryDep
from api.schemas import Health

router = APIRouter(tags=["health"])


def _version() -> str:
    try:
        return importlib.metadata.version("nursery")
    except importlib.metadata.PackageNotFoundError:
        return "0+unknown"


@router.get("/health", response_model=Health)
def health(nursery: NurseryDep) -> Health:
    d = nursery.dispatcher
    reason = nursery.health()
    return Health(
        status="degraded" if reason else "ok",
        reason=reason,
        dispatcher=bool(d and d.running),
        version=_version(),
    )
