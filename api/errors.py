"""One shape for every error the API answers: ``{"detail": ..., "code": "<snake_case>"}``.

``detail`` says what is wrong: a sentence, or for a 422 a list of
``{"loc", "msg", "type"}`` items (FastAPI's own shape; ``input`` where the offending
value is a plain, finite scalar). ``code`` is a short stable name a client can branch on
(see :data:`CODES`, and docs/service.md, "Errors").
"""

from __future__ import annotations

import math
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.types import Receive, Scope, Send

from service.errors import Conflict, InvalidInput, NotFound, RenderUnavailable

#: The code of each status when nothing more precise is known.
CODES: dict[int, str] = {
    400: "bad_request",
    401: "unauthorized",
    403: "forbidden",
    404: "not_found",
    405: "method_not_allowed",
    409: "conflict",
    413: "body_too_large",
    415: "unsupported_media_type",
    421: "host_not_allowed",
    422: "validation_error",
    500: "internal_error",
    503: "unavailable",
}


def code_for(status: int) -> str:
    return CODES.get(status, "bad_request" if status < 500 else "internal_error")


def error_body(status: int, detail: Any, code: str | None = None) -> dict[str, Any]:
    return {"detail": detail, "code": code or code_for(status)}


def error_response(
    status: int, detail: Any, code: str | None = None, headers: dict[str, str] | None = None
) -> JSONResponse:
    return JSONResponse(error_body(status, detail, code), status_code=status, headers=headers)


async def send_error(
    scope: Scope, receive: Receive, send: Send, status: int, detail: Any,
    code: str | None = None, headers: dict[str, str] | None = None,
) -> None:
    """Answers an error from an ASGI middleware, before the app sees the request."""
    await error_response(status, detail, code, headers)(scope, receive, send)


def _plain(value: Any) -> bool:
    """Whether a value may be echoed back: a JSON scalar that is not NaN or infinite."""
    if isinstance(value, float):
        return math.isfinite(value)
    return isinstance(value, (str, int, bool, type(None)))


def validation_item(loc: Any, msg: str, type_: str, value: Any = ...) -> dict[str, Any]:
    """One ``detail`` item of a 422; ``value`` is echoed as ``input`` only if plain."""
    item: dict[str, Any] = {"loc": list(loc), "msg": msg, "type": type_}
    if value is not ... and _plain(value) and not (isinstance(value, str) and len(value) > 200):
        item["input"] = value
    return item


def install_error_handlers(app: FastAPI) -> None:
    """Maps the service's errors, FastAPI's validation errors and Starlette's HTTP errors
    (unknown path, method not allowed) to the one shape."""

    @app.exception_handler(NotFound)
    async def _not_found(_req: Request, exc: NotFound) -> JSONResponse:
        return error_response(404, str(exc))

    @app.exception_handler(Conflict)
    async def _conflict(_req: Request, exc: Conflict) -> JSONResponse:
        return error_response(409, str(exc))

    @app.exception_handler(RenderUnavailable)
    async def _render(_req: Request, exc: RenderUnavailable) -> JSONResponse:
        return error_response(503, str(exc), "render_unavailable")

    @app.exception_handler(InvalidInput)
    async def _invalid(_req: Request, exc: InvalidInput) -> JSONResponse:
        return error_response(422, [validation_item(exc.loc, exc.msg, "value_error")])

    @app.exception_handler(RequestValidationError)
    async def _validation(_req: Request, exc: RequestValidationError) -> JSONResponse:
        detail = [
            validation_item(e.get("loc", ()), str(e.get("msg", "")), str(e.get("type", "")),
                            e.get("input", ...))
            for e in exc.errors()
        ]
        return error_response(422, detail)

    @app.exception_handler(StarletteHTTPException)
    async def _http(_req: Request, exc: StarletteHTTPException) -> JSONResponse:
        status = exc.status_code
        # FastAPI answers a body it cannot read (not UTF-8, say) with a 400: the body
        # is what is wrong, so it is a 422 like any other bad body.
        if status == 400 and "parsing the body" in str(exc.detail):
            return error_response(
                422, [validation_item(("body",), "the body is not valid JSON", "json_invalid")]
            )
        return error_response(status, exc.detail, headers=getattr(exc, "headers", None))

    @app.exception_handler(Exception)
    async def _unexpected(_req: Request, _exc: Exception) -> JSONResponse:
        # Starlette logs the exception (and re-raises it) after this answer is sent.
        return error_response(500, "internal error; the service's log has the details")
