"""Query strings held to what a route declares: a key the route does not take is a 422
that names it. FastAPI drops unknown keys silently, so a typo (``?stat=failed``) would
answer the unfiltered list as if it were the filtered one."""

from __future__ import annotations

from typing import Any

from fastapi import Request
from fastapi.exceptions import RequestValidationError

#: The 422 of a list endpoint, for its ``responses`` (the OpenAPI document lists it).
UNKNOWN_QUERY_RESPONSE: dict[int | str, dict[str, Any]] = {
    422: {"description": "A query parameter the endpoint does not take, or a bad value."}
}

_DECLARED: dict[int, frozenset[str]] = {}


def _query_names(dependant: Any) -> set[str]:
    names = {p.alias for p in dependant.query_params}
    for sub in dependant.dependencies:
        names |= _query_names(sub)
    return names


def declared_query(route: Any) -> frozenset[str]:
    """The query keys ``route`` (a FastAPI ``APIRoute``) takes, its dependencies' too."""
    key = id(route)
    if key not in _DECLARED:
        _DECLARED[key] = frozenset(_query_names(route.dependant))
    return _DECLARED[key]


def known_query_only(request: Request) -> None:
    """A dependency: refuses keys the matched route does not declare, each one named
    (``loc: ["query", key]``, type ``extra_forbidden``, pydantic's name for it)."""
    route = request.scope.get("route")
    if route is None or not hasattr(route, "dependant"):
        return
    declared = declared_query(route)
    unknown = [k for k in dict.fromkeys(request.query_params.keys()) if k not in declared]
    if not unknown:
        return
    takes = ", ".join(sorted(declared)) or "no query parameters"
    raise RequestValidationError([
        {
            "loc": ("query", key),
            "msg": f"unknown query parameter {key!r}; this endpoint takes: {takes}",
            "type": "extra_forbidden",
            "input": request.query_params.get(key),
        }
        for key in unknown
    ])
