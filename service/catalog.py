"""Bodies, controllers and learners a grid may name: the builtin bodies plus the custom
bodies stored in the database."""

from __future__ import annotations

import functools
import re
from dataclasses import dataclass
from typing import Any

from sqlalchemy.orm import Session

from db import store
from robots.body import (
    MAX_BODY_MODULES,
    MAX_BODY_MODULES_CEILING,
    Body,
    BodyError,
    builtin_body_names,
    load_body,
    parse_body_yaml,
)
from robots.mjcf import mjcf_hash
from service import bodies
from service.errors import InvalidInput, NotFound, RenderUnavailable

#: A custom body's name, matched whole (``\Z``: a trailing newline is no part of a name).
BODY_NAME_RE = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}\Z")


def controller_names() -> tuple[str, ...]:
    from workers.controllers import CONTROLLERS

    return tuple(CONTROLLERS)


def servo_names() -> tuple[str, ...]:
    from robots.mjcf import SERVO_MODELS

    return tuple(SERVO_MODELS)


def learner_names() -> tuple[str, ...]:
    from workers.learners import LEARNERS

    return tuple(LEARNERS)


@dataclass(frozen=True)
class ResolvedBody:
    """A body a grid can run: its name, the parsed body, and its YAML if custom."""

    name: str
    body: Body
    yaml_text: str | None
    mjcf_sha256: str

    @property
    def builtin(self) -> bool:
        return self.yaml_text is None


@functools.cache
def _builtin(name: str) -> ResolvedBody:
    body = load_body(name)
    return ResolvedBody(name=name, body=body, yaml_text=None, mjcf_sha256=mjcf_hash(body))


def builtin_names() -> list[str]:
    return list(builtin_body_names())


def resolve_body(session: Session, name: str) -> ResolvedBody | None:
    """A builtin body by name, else a custom body stored in the database, else None."""
    if name in builtin_names():
        return _builtin(name)
    row = store.get_body(session, name)
    if row is None:
        return None
    # Stored bodies passed the cap in force when they were added.
    body = parse_body_yaml(row.yaml_text, default_name=name, max_modules=MAX_BODY_MODULES_CEILING)
    return ResolvedBody(
        name=name,
        body=body,
        yaml_text=row.yaml_text,
        mjcf_sha256=row.mjcf_sha256 or mjcf_hash(body),
    )


def describe(resolved: ResolvedBody, *, detail: bool = False) -> dict[str, Any]:
    d = dict(bodies.describe_body(resolved.body) if detail else resolved.body.summary())
    d["name"] = resolved.name
    d["builtin"] = resolved.builtin
    d["mjcf_sha256"] = resolved.mjcf_sha256
    if resolved.yaml_text is not None:
        d["yaml"] = resolved.yaml_text
    return d


def list_bodies(session: Session) -> list[dict[str, Any]]:
    out = [describe(_builtin(n)) for n in builtin_names()]
    for row in store.list_custom_bodies(session):
        out.append(
            {
                "name": row.name,
                "builtin": False,
                "hinges": row.hinge_count,
                "mjcf_sha256": row.mjcf_sha256,
            }
        )
    return out


def get_body(session: Session, name: str) -> dict[str, Any]:
    resolved = resolve_body(session, name)
    if resolved is None:
        raise NotFound(f"no body named {name!r}")
    return describe(resolved, detail=True)


def add_body(
    session: Session, name: str, yaml_text: str, *, max_modules: int = MAX_BODY_MODULES
) -> dict[str, Any]:
    """Validates a custom body and stores it.

    Args:
        max_modules: the most modules a body may have (``Settings.max_body_modules``).

    Raises:
        InvalidInput: a bad name, a taken name, or a body that cannot be built
            (the message names the offending module path), has more than
            ``max_modules`` modules or is too large a YAML text.
    """
    if not isinstance(name, str) or not BODY_NAME_RE.match(name):
        raise InvalidInput(
            ("body", "name"), "must be 1-64 letters, digits, '_', '.' or '-', starting alnum"
        )
    if name in builtin_names() or store.get_body(session, name) is not None:
        raise InvalidInput(("body", "name"), f"a body named {name!r} exists already")
    try:
        body = bodies.validate_body_text(yaml_text, default_name=name, max_modules=max_modules)
        digest = mjcf_hash(body)
        bodies.describe_body(body)  # the body must also build and settle in the simulator
    except BodyError as exc:
        raise InvalidInput(("body", "yaml"), str(exc)) from None
    except Exception as exc:  # a YAML that parses but cannot make a model
        raise InvalidInput(("body", "yaml"), f"invalid body: {exc}") from None
    if body.hinge_count < 1:
        raise InvalidInput(("body", "yaml"), "a body needs at least one hinge to learn to walk")
    store.add_body(
        session, name=name, yaml_text=yaml_text, hinge_count=body.hinge_count, mjcf_sha256=digest
    )
    return describe(ResolvedBody(name=name, body=body, yaml_text=yaml_text, mjcf_sha256=digest))


def body_picture(session: Session, name: str, media_dir: Any) -> bytes:
    """A PNG of the settled body (rendered once, then cached under ``media_dir``).

    Raises:
        NotFound: no such body.
        RenderUnavailable: offscreen rendering does not work here.
    """
    from service import media

    resolved = resolve_body(session, name)
    if resolved is None:
        raise NotFound(f"no body named {name!r}")
    try:
        return media.body_picture(media_dir, resolved.body)
    except Exception as exc:  # noqa: BLE001 - no GL, no EGL, a driver problem
        raise RenderUnavailable(f"rendering failed: {type(exc).__name__}: {exc}") from None
