"""Dependencies, as ``Annotated`` aliases (FastAPI's full-stack template)."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request

from db import Database
from service.nursery import Nursery
from service.settings import Settings


def get_nursery(request: Request) -> Nursery:
    return request.app.state.nursery


def get_settings(request: Request) -> Settings:
    return request.app.state.nursery.settings


def get_db(request: Request) -> Database:
    return request.app.state.nursery.db


NurseryDep = Annotated[Nursery, Depends(get_nursery)]
SettingsDep = Annotated[Settings, Depends(get_settings)]
DbDep = Annotated[Database, Depends(get_db)]
