"""The dashboard's page and assets as HTTP resources (no browser)."""

from __future__ import annotations

import re

from fastapi import FastAPI

from api.dashboard import dashboard_mounted, mount_dashboard, open_paths
from api.dashboard.router import PLOTLY_PATH, STATIC_DIR


def test_page_and_assets_served(service):
    c = service.client
    page = c.get("/")
    assert page.status_code == 200
    assert page.headers["content-type"].startswith("text/html")
    assert 'src="/dashboard/static/js/main.js"' in page.text
    for path, kind in [
        ("/dashboard/static/js/main.js", "text/javascript"),
        ("/dashboard/static/js/views/grid.js", "text/javascript"),
        ("/dashboard/static/css/dashboard.css", "text/css"),
        ("/dashboard/static/favicon.svg", "image/svg+xml"),
    ]:
        r = c.get(path)
        assert r.status_code == 200, path
        assert r.headers["content-type"].startswith(kind), (path, r.headers["content-type"])
    assert c.get("/dashboard/static/js/nothing.js").status_code == 404
    assert c.get("/dashboard/static/../router.py").status_code == 404


def test_plotly_served_from_the_installed_package(service):
    r = service.client.get(PLOTLY_PATH)
    assert r.status_code == 200
    assert r.headers["content-type"].startswith("text/javascript")
    assert "plotly.js" in r.text[:400]
    assert len(r.content) > 1_000_000


def test_every_module_the_page_imports_exists():
    """Each relative import of every module resolves to a file (a typo would only show
    up in a browser)."""
    js = STATIC_DIR / "js"
    for module in js.rglob("*.js"):
        for target in re.findall(r'from "(\.[^"]+)"', module.read_text()):
            assert (module.parent / target).resolve().is_file(), f"{module.name}: {target}"


def test_no_asset_reaches_off_the_host():
    """No CDN, no font service: the only absolute URLs are XML namespaces."""
    for f in STATIC_DIR.rglob("*"):
        if f.is_file():
            urls = re.findall(r"https?://[^\s\"'<>)]+", f.read_text())
            assert all(u.startswith("http://www.w3.org/") for u in urls), (f.name, urls)


def test_mount_is_idempotent_and_open_paths():
    app = FastAPI()
    mount_dashboard(app)
    n = len(app.routes)
    mount_dashboard(app)
    assert len(app.routes) == n
    assert dashboard_mounted(app)
    assert not dashboard_mounted(FastAPI())
    assert open_paths() == ("/", "/dashboard/static/")
