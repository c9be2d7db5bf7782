"""Fixtures every test folder may use: one headless Chromium for the whole session;
and the compiled IMC step built before the first test.

The step's first build on a machine takes about 35 s; built here, it never runs inside
a test that waits on an experiment with a deadline (a Ray worker would otherwise build
it during its first IMC trial).

Playwright's sync API runs one driver per thread, so two fixtures each starting their
own would collide when the suite runs in a shuffled order (the second start finds the
first's event loop running); the dashboard's and the API docs' browser tests share
this one.
"""

from __future__ import annotations

from pathlib import Path

import pytest

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]


def pytest_sessionstart(session: pytest.Session) -> None:
    from workers.controllers.imc_compiled import step_module

    step_module()


@pytest.fixture(scope="session")
def browser():
    if not CHROMIUM.exists():
        pytest.skip(f"{CHROMIUM} is missing (install Debian's chromium to run the browser tests)")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        yield b
        b.close()
