"""Who may talk to the service: the Host allow-list, same-origin state changes and the
bearer token. Each is an ASGI middleware, so a refused request is answered before any
of it is parsed (docs/service.md, "Security").

- :class:`HostGuard`: the ``Host`` header must name this service (loopback names, the
  configured host, ``NURSERY_ALLOWED_HOSTS``), else 421. A web page that rebinds its
  own DNS name to 127.0.0.1 sends its own name as the Host and is refused.
- :class:`OriginGuard`: a POST, PUT, PATCH or DELETE sent by a page of another origin
  (``Origin`` not this service's own ``scheme://host:port``, or
  ``Sec-Fetch-Site: cross-site``) is refused with 403, with or without a token.
- :class:`BearerAuth`: with a token set, ``Authorization: Bearer <token>`` (the scheme
  in any case) on every request but the open paths, else 401.
"""

from __future__ import annotations

import hmac
from collections.abc import Iterable

from starlette.types import ASGIApp, Receive, Scope, Send

from api.errors import send_error

#: Methods that change something; only these are checked for their origin and body.
STATE_CHANGING = frozenset({"POST", "PUT", "PATCH", "DELETE"})
#: Names that always reach a service on this machine only.
LOOPBACK_HOSTS = ("localhost", "127.0.0.1", "[::1]")
_DEFAULT_PORTS = {"http": 80, "https": 443, "ws": 80, "wss": 443}


def header(scope: Scope, name: bytes) -> str | None:
    """The first value of a request header (``name`` in lower case), as text."""
    for k, v in scope.get("headers", ()):
        if k == name:
            return v.decode("latin-1")
    return None


def split_host(value: str) -> tuple[str, int | None]:
    """``"Example.org:8000"`` -> ``("example.org", 8000)``; ``"[::1]"`` -> ``("[::1]",
    None)``. A port that is not a number is kept as part of the name (and so refused)."""
    value = value.strip().lower()
    if value.startswith("["):
        end = value.find("]")
        name, rest = (value[: end + 1], value[end + 1:]) if end > 0 else (value, "")
        port = rest[1:] if rest.startswith(":") else None
    elif value.count(":") == 1:
        name, port = value.split(":")
    else:
        name, port = value, None
    if port is not None and not port.isdigit():
        return value, None
    return name.rstrip(".") or name, int(port) if port else None


def host_name(name: str) -> str:
    """A configured host as the Host header spells it: lower case, IPv6 in brackets."""
    name = name.strip().lower()
    if ":" in name and not name.startswith("["):
        return f"[{name}]"
    return name


def allowed_host_names(configured_host: str, extra: Iterable[str]) -> frozenset[str] | None:
    """The names a request's Host may give; ``None`` when any is allowed (``*``)."""
    extra = [e.strip() for e in extra if e.strip()]
    if "*" in extra:
        return None
    return frozenset(host_name(n) for n in (*LOOPBACK_HOSTS, configured_host, *extra))


class HostGuard:
    """Refuses a request whose ``Host`` names another server (421, ``host_not_allowed``).

    A request without a Host header (HTTP/1.0, no browser sends one) is let through.
    """

    def __init__(self, app: ASGIApp, allowed: frozenset[str] | None) -> None:
        self.app = app
        self.allowed = allowed

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] in ("http", "websocket") and self.allowed is not None:
            host = header(scope, b"host")
            if host is not None and split_host(host)[0] not in self.allowed:
                if scope["type"] == "websocket":
                    await send({"type": "websocket.close", "code": 1008})
                    return
                await send_error(
                    scope, receive, send, 421,
                    f"host {host!r} is not served here; add it to NURSERY_ALLOWED_HOSTS "
                    "to allow it",
                )
                return
        await self.app(scope, receive, send)


def _origin_tuple(scheme: str, host: str) -> tuple[str, str, int | None]:
    name, port = split_host(host)
    return scheme.lower(), name, port if port is not None else _DEFAULT_PORTS.get(scheme.lower())


def same_origin(origin: str, scheme: str, host: str | None) -> bool:
    """Whether ``Origin: origin`` is this service's own ``scheme://host``."""
    if host is None or "://" not in origin:
        return False
    o_scheme, _, o_host = origin.partition("://")
    if "/" in o_host:
        return False
    return _origin_tuple(o_scheme, o_host) == _origin_tuple(scheme, host)


class OriginGuard:
    """Refuses a state-changing request from a page of another origin (403,
    ``cross_origin``): an ``Origin`` header that is not this service's own
    ``scheme://host:port`` (``null`` included), or ``Sec-Fetch-Site: cross-site``.

    A request without either header (curl, the CLI, any non-browser client) passes:
    only a browser sends them, and a browser always sends ``Origin`` on these methods.
    """

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] == "http" and scope.get("method") in STATE_CHANGING:
            refused = None
            fetch_site = header(scope, b"sec-fetch-site")
            origin = header(scope, b"origin")
            if fetch_site is not None and fetch_site.strip().lower() == "cross-site":
                refused = "a cross-site request may not change anything here"
            elif origin is not None and not same_origin(
                origin.strip(), scope.get("scheme", "http"), header(scope, b"host")
            ):
                refused = (f"origin {origin!r} is not this service's own; a page of another "
                           "site may not change anything here")
            if refused:
                await send_error(scope, receive, send, 403, refused, "cross_origin")
                return
        await self.app(scope, receive, send)


class BearerAuth:
    """Every request needs ``Authorization: Bearer <token>`` (the scheme in any case),
    else 401, except ``/health`` and the dashboard's page and static files
    (``open_paths``: a path ending in ``/`` is a prefix, any other is exact).

    An ASGI middleware rather than a dependency, so that the check comes before any
    parsing of the request (a malformed body without a token is a 401, not a 422).
    """

    def __init__(self, app: ASGIApp, token: str, open_paths: tuple[str, ...] = ("/health",)):
        if not token:
            raise ValueError("the bearer token must not be empty")
        self.app = app
        self.token = token.encode()
        self.exact = frozenset(p for p in open_paths if not p.endswith("/") or p == "/")
        self.prefixes = tuple(p for p in open_paths if p.endswith("/") and p != "/")

    def _open(self, path: str) -> bool:
        return path in self.exact or path.startswith(self.prefixes)

    def _authorised(self, value: str | None) -> bool:
        scheme, _, credentials = (value or "").strip().partition(" ")
        got = credentials.strip().encode("latin-1")
        return scheme.lower() == "bearer" and hmac.compare_digest(got, self.token)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or self._open(scope.get("path", "")):
            await self.app(scope, receive, send)
            return
        if not self._authorised(header(scope, b"authorization")):
            await send_error(scope, receive, send, 401, "missing or wrong bearer token",
                             headers={"WWW-Authenticate": "Bearer"})
            return
        await self.app(scope, receive, send)
