"""The app factory ``create_app(settings)`` and ``serve(settings)`` (uvicorn).

The app's lifespan opens (and migrates) the database and, unless
``settings.dispatch`` is False, starts Ray and the dispatcher; on shutdown it stops the
dispatcher cleanly (running experiments stay ``running`` and resume on the next start).
"""

from __future__ import annotations

import contextlib
import hmac
import logging
from collections.abc import AsyncIterator

from fastapi import APIRouter, FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.types import ASGIApp, Receive, Scope, Send

from service.errors import Conflict, InvalidInput, NotFound, RenderUnavailable
from service.nursery import Nursery
from service.settings import Settings, apply_process_environment

log = logging.getLogger(__name__)

API_PREFIX = "/api/v1"
OPEN_PATHS = ("/health",)


class BearerAuth:
    """Every request needs ``Authorization: Bearer <token>``, else 401, except
    ``/health`` and the dashboard's page and static files (``open_paths``: a path
    ending in ``/`` is a prefix, any other is exact).

    An ASGI middleware rather than a dependency, so that the check comes before any
    parsing of the request (a malformed body without a token is a 401, not a 422).
    """

    def __init__(self, app: ASGIApp, token: str, open_paths: tuple[str, ...] = OPEN_PATHS):
        self.app = app
        self.expected = f"Bearer {token}".encode()
        self.exact = frozenset(p for p in open_paths if not p.endswith("/") or p == "/")
        self.prefixes = tuple(p for p in open_paths if p.endswith("/") and p != "/")

    def _open(self, path: str) -> bool:
        return path in self.exact or path.startswith(self.prefixes)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or self._open(scope.get("path", "")):
            await self.app(scope, receive, send)
            return
        got = b""
        for k, v in scope.get("headers", ()):
            if k == b"authorization":
                got = v
                break
        if not hmac.compare_digest(got, self.expected):
            resp = JSONResponse(
                {"detail": "missing or wrong bearer token"},
                status_code=401,
                headers={"WWW-Authenticate": "Bearer"},
            )
            await resp(scope, receive, send)
            return
        await self.app(scope, receive, send)


def _install_error_handlers(app: FastAPI) -> None:
    @app.exception_handler(NotFound)
    async def _not_found(_req: Request, exc: NotFound) -> JSONResponse:
        return JSONResponse({"detail": str(exc)}, status_code=404)

    @app.exception_handler(Conflict)
    async def _conflict(_req: Request, exc: Conflict) -> JSONResponse:
        return JSONResponse({"detail": str(exc)}, status_code=409)

    @app.exception_handler(RenderUnavailable)
    async def _render(_req: Request, exc: RenderUnavailable) -> JSONResponse:
        return JSONResponse({"detail": str(exc)}, status_code=503)

    @app.exception_handler(InvalidInput)
    async def _invalid(_req: Request, exc: InvalidInput) -> JSONResponse:
        # The same shape as FastAPI's own validation errors.
        detail = [{"loc": list(exc.loc), "msg": exc.msg, "type": "value_error"}]
        return JSONResponse({"detail": detail}, status_code=422)

    @app.exception_handler(RequestValidationError)
    async def _validation(_req: Request, exc: RequestValidationError) -> JSONResponse:
        detail = []
        for e in exc.errors():
            d = {"loc": list(e.get("loc", ())), "msg": e.get("msg", ""), "type": e.get("type")}
            if "input" in e and isinstance(e["input"], (str, int, float, bool, type(None))):
                d["input"] = e["input"]
            detail.append(d)
        return JSONResponse({"detail": detail}, status_code=422)


def _analysis_router() -> APIRouter | None:
    """The analysis endpoints (curves, stats, retest, figures, report), if available."""
    try:
        from api.routes import analysis
    except ImportError as exc:  # the analysis package is optional at import time
        log.warning("analysis endpoints not available: %s", exc)
        return None
    return analysis.router


def _mount_dashboard(app: FastAPI) -> tuple[str, ...]:
    """Mounts the browser dashboard if it is installed; returns the paths it needs open."""
    try:
        from api.dashboard import mount_dashboard, open_paths
    except ImportError as exc:
        log.warning("dashboard not available: %s", exc)
        return ()
    mount_dashboard(app)
    return tuple(open_paths())


def create_app(settings: Settings | None = None, *, nursery: Nursery | None = None) -> FastAPI:
    """The nursery REST app.

    Args:
        settings: the service's settings (``Settings()`` reads the environment).
        nursery: an existing service object (tests); one is made from ``settings`` else.
    """
    settings = settings or (nursery.settings if nursery else Settings())
    apply_process_environment(settings)  # before the routes import mujoco
    owned = nursery is None

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        n = app.state.nursery
        if settings.dispatch:
            n.start()
        try:
            yield
        finally:
            n.stop()
            if owned:
                n.close()

    app = FastAPI(
        title="nursery",
        summary="Newborn modular robots learning to walk: grids of learning experiments.",
        version="1",
        lifespan=lifespan,
    )
    app.state.nursery = nursery if nursery is not None else Nursery(settings)

    from api.routes import bodies, compare, experiments, exports, grids, health

    api = APIRouter(prefix=API_PREFIX)
    api.include_router(grids.router)
    api.include_router(experiments.router)
    api.include_router(bodies.router)
    api.include_router(exports.router)
    api.include_router(compare.router)
    analysis = _analysis_router()
    if analysis is not None:
        api.include_router(analysis)
    app.include_router(api)
    app.include_router(health.router)
    _install_error_handlers(app)
    open_paths = OPEN_PATHS
    if settings.dashboard:
        open_paths += _mount_dashboard(app)
    if settings.token:
        app.add_middleware(BearerAuth, token=settings.token, open_paths=open_paths)
    return app


def serve(settings: Settings | None = None) -> None:
    """Runs the app under uvicorn on ``settings.host:settings.port`` until stopped."""
    import uvicorn

    settings = settings or Settings()
    logging.basicConfig(level=settings.log_level.upper(), format="%(asctime)s %(name)s %(message)s")
    app = create_app(settings)
    uvicorn.run(app, host=settings.host, port=settings.port, log_level=settings.log_level)
