"""Typed errors of the service, which the API maps to HTTP statuses."""

from __future__ import annotations

from collections.abc import Sequence


class ServiceError(Exception):
    """Base of the service's errors."""


class NotFound(ServiceError):
    """No such grid, experiment or body (HTTP 404)."""


class Conflict(ServiceError):
    """An action the object's current state does not allow (HTTP 409)."""


class InvalidInput(ServiceError):
    """A request that names something that does not exist or is out of range (HTTP 422).

    Attributes:
        loc: where in the request, e.g. ``("body", "bodies", 2)``.
        msg: what is wrong, in words.
    """

    def __init__(self, loc: Sequence[str | int], msg: str) -> None:
        super().__init__(f"{'.'.join(str(p) for p in loc)}: {msg}")
        self.loc = tuple(loc)
        self.msg = msg


class RenderUnavailable(ServiceError):
    """A picture or animation that cannot be rendered on this server (HTTP 503)."""
