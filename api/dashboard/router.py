"""Routes of the dashboard: the page at ``/`` and its assets under ``/dashboard/static``."""

from __future__ import annotations

import importlib.util
from functools import cache
from pathlib import Path

from fastapi import APIRouter, FastAPI
from fastapi.responses import FileResponse, HTMLResponse, PlainTextResponse, Response
from fastapi.staticfiles import StaticFiles
from starlette.routing import Mount

STATIC_DIR = Path(__file__).resolve().parent / "static"
STATIC_PREFIX = "/dashboard/static"
PLOTLY_PATH = f"{STATIC_PREFIX}/vendor/plotly.min.js"

# The page and the assets change with the code, not per request: let the browser
# revalidate them (ETag) instead of caching blindly; plotly.js changes only with the
# installed package, so it may be cached for a day.
_NO_CACHE = {"Cache-Control": "no-cache"}
_PLOTLY_CACHE = {"Cache-Control": "public, max-age=86400"}


@cache
def plotly_js() -> Path | None:
    """The ``plotly.min.js`` shipped in the installed ``plotly`` package, if any."""
    spec = importlib.util.find_spec("plotly")
    if spec is None or not spec.submodule_search_locations:
        return None
    for root in spec.submodule_search_locations:
        path = Path(root) / "package_data" / "plotly.min.js"
        if path.is_file():
            return path
    return None


def open_paths() -> tuple[str, ...]:
    """What a browser loads before it can send a bearer token: ``/`` exactly and every
    path under ``/dashboard/static/`` (a prefix)."""
    return ("/", f"{STATIC_PREFIX}/")


router = APIRouter(include_in_schema=False)


@router.get("/", response_class=HTMLResponse)
def index() -> Response:
    return FileResponse(STATIC_DIR / "index.html", media_type="text/html", headers=_NO_CACHE)


@router.get(PLOTLY_PATH)
def plotly_bundle() -> Response:
    path = plotly_js()
    if path is None:
        return PlainTextResponse("the plotly package is not installed", status_code=404)
    return FileResponse(path, media_type="text/javascript", headers=_PLOTLY_CACHE)


class _Static(StaticFiles):
    """StaticFiles with explicit JavaScript/CSS types and revalidation."""

    _TYPES = {
        ".js": "text/javascript; charset=utf-8",
        ".css": "text/css; charset=utf-8",
        ".svg": "image/svg+xml",
    }

    def file_response(self, full_path, stat_result, scope, status_code=200):  # type: ignore[override]
        resp = super().file_response(full_path, stat_result, scope, status_code)
        kind = self._TYPES.get(Path(str(full_path)).suffix)
        if kind:
            resp.headers["content-type"] = kind
        resp.headers.update(_NO_CACHE)
        return resp


def dashboard_mounted(app: FastAPI) -> bool:
    """Whether ``mount_dashboard`` already ran on ``app``.

    (Looking for a route with path ``/`` in ``app.routes`` does not work on every
    FastAPI: recent ones keep an included router as one opaque entry there.)
    """
    if getattr(app.state, "dashboard_mounted", False):
        return True
    return any(isinstance(r, Mount) and r.path == STATIC_PREFIX for r in app.routes)


def mount_dashboard(app: FastAPI) -> None:
    """Adds the dashboard to ``app``: ``GET /`` and ``/dashboard/static/...``.

    Idempotent: a second call on the same app does nothing. With a bearer token
    configured, the paths of :func:`open_paths` must be exempt from it (the browser
    loads them before the page can send the token).
    """
    if dashboard_mounted(app):
        return
    app.include_router(router)
    app.mount(STATIC_PREFIX, _Static(directory=STATIC_DIR), name="dashboard-static")
    app.state.dashboard_mounted = True
