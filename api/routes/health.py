"""``/health``: liveness, no token needed."""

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
    return Health(status="ok", dispatcher=bool(d and d.running), version=_version())
