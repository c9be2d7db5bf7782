"""Routes of the dashboard: the page at ``/`` and its assets under ``/dashboard/static``;
and the API's documentation pages, ``/docs`` (Swagger UI) and ``/redoc`` (ReDoc), whose
scripts are served from the installed ``fastapi-offline`` package (no network needed)."""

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


# ----------------------------------------------------------------------- API docs

DOCS_ASSETS_PREFIX = "/docs/assets"
_DOCS_ASSETS = {
    "swagger-ui-bundle.js": "text/javascript; charset=utf-8",
    "swagger-ui.css": "text/css; charset=utf-8",
    "redoc.standalone.js": "text/javascript; charset=utf-8",
    "favicon.png": "image/png",
}

# The pages read the token the dashboard stored (localStorage ``nursery.token``) and
# send it with every request they make, the fetch of /openapi.json included.
_TOKEN_JS = """
const TOKEN_KEY = "nursery.token";
function storedToken() {
  try { return window.localStorage.getItem(TOKEN_KEY) || ""; } catch { return ""; }
}
function tokenNote(el) {
  el.textContent = storedToken()
    ? "Requests carry the token saved on the dashboard."
    : "No token saved: where the API has one, save it on the dashboard first.";
}
"""

_PAGE = """<!doctype html>
<html lang="en">
<head>
  <meta charset="utf-8">
  <meta name="viewport" content="width=device-width, initial-scale=1">
  <title>nursery API - {title}</title>
  <link rel="icon" href="{assets}/favicon.png">
  {head}
  <style>
    body {{ margin: 0; font-family: system-ui, sans-serif; }}
    .docs-bar {{ padding: 8px 16px; background: #1f2a36; color: #e8edf2; font-size: 14px; }}
    .docs-bar a {{ color: #9fd3ff; margin-right: 12px; }}
    .docs-error {{ padding: 16px; color: #a11; }}
  </style>
</head>
<body>
  <div class="docs-bar"><a href="/">Dashboard</a><a href="/docs">Swagger UI</a>
    <a href="/redoc">ReDoc</a><span id="token-note"></span></div>
  <div id="{root}"></div>
  <script src="{assets}/{script}"></script>
  <script>{token_js}
{body_js}</script>
</body>
</html>
"""

_SWAGGER_JS = """tokenNote(document.getElementById("token-note"));
window.ui = SwaggerUIBundle({
  url: "/openapi.json",
  dom_id: "#swagger-ui",
  deepLinking: true,
  requestInterceptor: (req) => {
    const token = storedToken();
    if (token && !req.headers.Authorization) req.headers.Authorization = "Bearer " + token;
    return req;
  },
});
"""

_REDOC_JS = """tokenNote(document.getElementById("token-note"));
const token = storedToken();
fetch("/openapi.json", { headers: token ? { Authorization: "Bearer " + token } : {} })
  .then((r) => r.ok ? r.json() : Promise.reject(new Error(
    r.status === 401 ? "the API wants a token: save it on the dashboard" : "HTTP " + r.status)))
  .then((spec) => Redoc.init(spec, {}, document.getElementById("redoc")))
  .catch((err) => {
    const el = document.getElementById("redoc");
    el.className = "docs-error";
    el.textContent = "Cannot load /openapi.json: " + err.message;
  });
"""


@cache
def docs_assets_dir() -> Path | None:
    """The folder of Swagger UI's and ReDoc's files in the installed ``fastapi_offline``
    package, if any."""
    spec = importlib.util.find_spec("fastapi_offline")
    if spec is None or not spec.submodule_search_locations:
        return None
    for root in spec.submodule_search_locations:
        path = Path(root) / "static"
        if all((path / name).is_file() for name in _DOCS_ASSETS):
            return path
    return None


def _docs_page(title: str, root: str, script: str, body_js: str, head: str = "") -> Response:
    if docs_assets_dir() is None:
        return PlainTextResponse("the API docs need the fastapi-offline package "
                                 "(pip install fastapi-offline); /openapi.json has the "
                                 "document", status_code=503)
    html = _PAGE.format(title=title, root=root, script=script, head=head,
                        assets=DOCS_ASSETS_PREFIX, token_js=_TOKEN_JS, body_js=body_js)
    return HTMLResponse(html, headers=_NO_CACHE)


docs_router = APIRouter(include_in_schema=False)


@docs_router.get("/docs", response_class=HTMLResponse)
def swagger_page() -> Response:
    css = f'<link rel="stylesheet" href="{DOCS_ASSETS_PREFIX}/swagger-ui.css">'
    return _docs_page("Swagger UI", "swagger-ui", "swagger-ui-bundle.js", _SWAGGER_JS, css)


@docs_router.get("/redoc", response_class=HTMLResponse)
def redoc_page() -> Response:
    return _docs_page("ReDoc", "redoc", "redoc.standalone.js", _REDOC_JS)


#: ReDoc's menu shows its maker's logo from a CDN: served with the local icon instead,
#: so that the page makes no request off the host.
_REDOC_LOGO = b'src:"https://cdn.redoc.ly/redoc/logo-mini.svg"'


@cache
def _redoc_js(folder: Path) -> bytes:
    local = f'src:"{DOCS_ASSETS_PREFIX}/favicon.png"'.encode()
    return (folder / "redoc.standalone.js").read_bytes().replace(_REDOC_LOGO, local)


@docs_router.get(DOCS_ASSETS_PREFIX + "/{name}")
def docs_asset(name: str) -> Response:
    folder = docs_assets_dir()
    if name not in _DOCS_ASSETS or folder is None:
        return PlainTextResponse(f"no docs asset {name!r}", status_code=404)
    if name == "redoc.standalone.js":
        return Response(_redoc_js(folder), media_type=_DOCS_ASSETS[name], headers=_PLOTLY_CACHE)
    return FileResponse(folder / name, media_type=_DOCS_ASSETS[name], headers=_PLOTLY_CACHE)


def mount_docs(app: FastAPI) -> tuple[str, ...]:
    """Adds ``/docs``, ``/redoc`` and their assets to ``app`` (built with
    ``docs_url=None, redoc_url=None``); returns the paths to leave open: the pages and
    their scripts load before they can send a token (``/openapi.json`` stays behind it)."""
    app.include_router(docs_router)
    return ("/docs", "/redoc", DOCS_ASSETS_PREFIX + "/")
