"""A real nursery service holding one tiny finished grid, and a headless Chromium.

The service is the app of ``api.app.create_app`` with its dispatcher on (Ray), a SQLite
file in a temporary folder, served by uvicorn on a free loopback port; the dashboard is
mounted on it with ``mount_dashboard`` unless the app factory already does. The grid
is 1 body x 2 controllers x 2 runs x 3 trials of 1 s, run to the end before any test.
"""

from __future__ import annotations

import os
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx
import pytest

from tests.service.support import ServerThread, ensure_ray, settings_for, wait_for

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
REPO = Path(__file__).resolve().parents[2]
SCREENSHOTS = REPO / "out" / "screenshots"

TINY_GRID = {
    "name": "tiny",
    "bodies": ["spider"],
    "controllers": ["open_loop", "imc_vanilla"],
    "runs": 2,
    "trials": 3,
    "trial_seconds": 1.0,
    "seed": 7,
}
GRID_TIMEOUT_S = 240.0


def finished(grid: dict[str, Any]) -> bool:
    s = grid["states"]
    return s["queued"] == 0 and s["running"] == 0


def with_dashboard(app):
    """The app with the dashboard, mounted here only if the factory did not."""
    from api.dashboard import dashboard_mounted, mount_dashboard

    if not dashboard_mounted(app):
        mount_dashboard(app)
    return app


@dataclass
class Service:
    url: str
    client: httpx.Client
    grid: dict[str, Any]
    experiments: list[dict[str, Any]]
    db_url: str


@pytest.fixture(scope="session")
def service(tmp_path_factory) -> Iterator[Service]:
    from api.app import create_app

    ensure_ray()
    tmp = tmp_path_factory.mktemp("dashboard")
    settings = settings_for(tmp)
    app = with_dashboard(create_app(settings))
    with ServerThread(app) as srv, httpx.Client(base_url=srv.url, timeout=30) as client:
        r = client.post("/api/v1/grids", json=TINY_GRID)
        assert r.status_code == 201, r.text
        gid = r.json()["id"]
        t0 = time.monotonic()
        grid = wait_for(
            lambda: (g := client.get(f"/api/v1/grids/{gid}").json()) and finished(g) and g,
            timeout=GRID_TIMEOUT_S,
            every=0.5,
        )
        print(f"tiny grid finished in {time.monotonic() - t0:.1f} s")
        assert grid["states"]["completed"] == 4, grid
        exps = client.get("/api/v1/experiments", params={"grid_id": gid}).json()["data"]
        yield Service(srv.url, client, grid, exps, settings.db_url)


@pytest.fixture(scope="session")
def browser():
    if not CHROMIUM.exists():
        pytest.skip(f"{CHROMIUM} is missing (install Debian's chromium to run the browser tests)")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        yield b
        b.close()


@dataclass
class Tab:
    """A page with what it logged: console errors, page errors, off-host requests."""

    page: Any
    errors: list[str] = field(default_factory=list)
    offhost: list[str] = field(default_factory=list)

    def assert_clean(self) -> None:
        assert not self.errors, "console errors:\n" + "\n".join(self.errors)
        assert not self.offhost, "requests off the loopback host:\n" + "\n".join(self.offhost)

    def shot(self, name: str) -> Path:
        SCREENSHOTS.mkdir(parents=True, exist_ok=True)
        path = SCREENSHOTS / f"{name}.png"
        self.page.screenshot(path=str(path), full_page=True)
        print(f"screenshot: {path}")
        return path


@pytest.fixture
def tab(browser, service) -> Iterator[Tab]:
    """A fresh browser context; only the service's own host may be reached."""
    context = browser.new_context(viewport={"width": 1400, "height": 900})
    page = context.new_page()
    t = Tab(page)

    def on_console(msg) -> None:
        if msg.type == "error":
            loc = msg.location or {}
            t.errors.append(f"{msg.text} ({loc.get('url', '')})")

    page.on("console", on_console)
    page.on("pageerror", lambda exc: t.errors.append(f"page error: {exc}"))

    def guard(route) -> None:
        url = route.request.url
        if url.startswith((service.url + "/", "blob:", "data:")):
            route.continue_()
        else:
            t.offhost.append(url)
            route.abort()

    context.route("**/*", guard)
    yield t
    context.close()


def pytest_report_header(config) -> str:
    have = "found" if CHROMIUM.exists() else "missing: browser tests skip"
    return f"dashboard: {CHROMIUM} {have}; screenshots under {SCREENSHOTS}"


os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
