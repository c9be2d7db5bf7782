"""The dashboard's layout in headless Chromium at a desktop and a phone width: on every
page no two plot boxes intersect and none is wider than the viewport, the page itself
never scrolls sideways (wide tables scroll in their own frame), notes lie outside the
plots, Plotly's toolbar stays clear of each title, x tick labels do not run into each
other, and a plot follows its box when the window changes width. A page whose subject
does not exist says so ("no grid 999") instead of "loading...".
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest
from playwright.sync_api import TimeoutError as PlaywrightTimeout

from tests.dashboard.conftest import SCREENSHOTS

WIDTHS = {"desktop": (1400, 900), "phone": (390, 844)}
WAIT_MS = 30_000

# A page has settled once nothing says "loading", and every plot box has been drawn by
# plotly (or holds a note instead).
SETTLED = """() => {
    const view = document.getElementById('view');
    if (!view || !view.children.length) return false;
    if (/loading/i.test(view.innerText)) return false;
    return [...view.querySelectorAll('.plot')].every(
        (b) => b.classList.contains('js-plotly-plot') ? !!b.querySelector('.main-svg')
                                                       : !!b.querySelector('.note'));
}"""

# Every box the layout is judged by, in page coordinates.
GEOMETRY = """() => {
    const box = (el) => {
        const r = el.getBoundingClientRect();
        return {x: r.left + window.scrollX, y: r.top + window.scrollY, w: r.width, h: r.height};
    };
    const plots = [...document.querySelectorAll('#view .plot')];
    return {
        viewport: document.documentElement.clientWidth,
        scrollWidth: document.documentElement.scrollWidth,
        plots: plots.map((el) => ({key: el.dataset.plot || '', ...box(el)})),
        notes: [...document.querySelectorAll('#view .note')]
            .filter((n) => n.offsetParent !== null && !n.closest('.plot'))
            .map((n) => ({text: n.textContent.slice(0, 60), ...box(n)})),
        charts: [...document.querySelectorAll('#view .js-plotly-plot')].map((el) => ({
            key: el.dataset.plot || '',
            box: box(el),
            title: el.querySelector('.gtitle') ? box(el.querySelector('.gtitle')) : null,
            modebar: el.querySelector('.modebar') ? box(el.querySelector('.modebar')) : null,
            xticks: [...el.querySelectorAll('.xaxislayer-above .xtick text')]
                .filter((t) => t.textContent.trim() !== '').map(box),
        })),
    };
}"""


def overlap(a: dict[str, float], b: dict[str, float], slack: float = 0.5) -> bool:
    """Whether two boxes share more than a hairline."""
    return (
        a["x"] + slack < b["x"] + b["w"]
        and b["x"] + slack < a["x"] + a["w"]
        and a["y"] + slack < b["y"] + b["h"]
        and b["y"] + slack < a["y"] + a["h"]
    )


def pages(service) -> dict[str, str]:
    """Every page of the dashboard, on the session's finished grid."""
    exp = service.experiments[0]
    return {
        "grids": "#/",
        "grid": f"#/grids/{service.grid['id']}",
        "experiment": f"#/experiments/{exp['id']}",
        "bodies": "#/bodies",
        "body": f"#/bodies/{exp['body']}",
        "submit": "#/submit",
        "trial": f"#/experiments/{exp['id']}/trials/1",
    }


PAGES = ["grids", "grid", "experiment", "bodies", "body", "submit", "trial"]
REPLAY_MS = 180_000  # the trial page's path is replayed on the workers when asked


@pytest.fixture(params=list(WIDTHS), ids=list(WIDTHS))
def sized(request, browser, service) -> Iterator[tuple[Any, str]]:
    """A page at one of the two widths, and the width's name."""
    width, height = WIDTHS[request.param]
    context = browser.new_context(viewport={"width": width, "height": height})
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    yield page, request.param
    context.close()
    assert not errors, errors


def settle(page, url: str) -> None:
    page.goto(url)
    page.wait_for_function(SETTLED, timeout=WAIT_MS)
    replay = page.locator("#trial-path button.replay-path")
    if replay.count():  # the trial page: its plot comes once the path is replayed
        replay.click()
        page.locator("#trial-path .js-plotly-plot .main-svg").first.wait_for(timeout=REPLAY_MS)
    # two frames: the resize observers' refits have run
    page.evaluate("() => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r)))")
    page.wait_for_function(SETTLED, timeout=WAIT_MS)


@pytest.mark.parametrize("name", PAGES)
def test_plots_never_overlap_nor_leave_the_viewport(sized, service, name):
    page, width = sized
    settle(page, f"{service.url}/{pages(service)[name]}")
    geo = page.evaluate(GEOMETRY)
    vw = geo["viewport"]
    assert geo["scrollWidth"] <= vw, f"{name} at {width}: the page scrolls sideways"
    plots = geo["plots"]
    if name in ("grid", "experiment", "trial"):
        assert plots, f"{name} at {width}: no plot found"
    for p in plots:
        assert p["x"] >= -0.5 and p["x"] + p["w"] <= vw + 0.5, (name, width, p)
        assert p["w"] > 0 and p["h"] > 0, (name, width, p)
    for i, a in enumerate(plots):
        for b in plots[i + 1 :]:
            assert not overlap(a, b), f"{name} at {width}: {a['key']} overlaps {b['key']}"
    for n in geo["notes"]:
        for p in plots:
            assert not overlap(n, p), f"{name} at {width}: note {n['text']!r} over {p['key']}"
    for c in geo["charts"]:
        if c["title"] and c["modebar"]:
            assert not overlap(c["title"], c["modebar"]), f"toolbar over {c['key']}'s title"
        if c["title"]:  # the whole title shows: none of it cut off at the plot's edge
            t, b = c["title"], c["box"]
            assert b["x"] - 0.5 <= t["x"] and t["x"] + t["w"] <= b["x"] + b["w"] + 0.5, (
                f"{c['key']} at {width}: title wider than its plot")
        ticks = c["xticks"]
        for i, a in enumerate(ticks):
            for b in ticks[i + 1 :]:
                assert not overlap(a, b, slack=1.0), f"{c['key']} at {width}: x ticks collide"
    shoot(page, f"layout-{name}-{width}")


def shoot(page, name: str) -> None:
    """A full-page screenshot once the pictures have come (or said they cannot)."""
    try:
        page.wait_for_function(
            "() => !/rendering/i.test(document.getElementById('view').innerText)",
            timeout=WAIT_MS)
    except PlaywrightTimeout:
        pass  # the layout was judged above; the picture is still on its way
    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(SCREENSHOTS / f"{name}.png"), full_page=True)


def test_a_plot_follows_its_box_when_the_window_narrows(browser, service):
    context = browser.new_context(viewport={"width": 1400, "height": 900})
    page = context.new_page()
    try:
        settle(page, f"{service.url}/{pages(service)['grid']}")
        fits = """() => [...document.querySelectorAll('#view .js-plotly-plot')].every((el) =>
            Math.abs(el.querySelector('.main-svg').getBoundingClientRect().width
                     - el.getBoundingClientRect().width) < 2)"""
        widths = """() => [...document.querySelectorAll('#view .js-plotly-plot')]
            .map((el) => el.querySelector('.main-svg').getBoundingClientRect().width)"""
        wide = page.evaluate(widths)
        assert page.evaluate(fits)
        page.set_viewport_size({"width": 390, "height": 844})
        page.wait_for_function(fits, timeout=WAIT_MS)
        narrow = page.evaluate(widths)
        assert len(narrow) == len(wide)
        assert all(n < 390 < w for n, w in zip(narrow, wide, strict=True)), (wide, narrow)
    finally:
        context.close()


@pytest.mark.parametrize(("hash_", "says"), [
    ("#/grids/999", "no grid 999"),
    ("#/experiments/999", "no experiment 999"),
])
def test_a_missing_subject_is_named_instead_of_loading(sized, service, hash_, says):
    page, _ = sized
    page.goto(f"{service.url}/{hash_}")
    page.locator("#missing").get_by_text(says).wait_for(timeout=WAIT_MS)
    assert "loading" not in page.locator("#view").inner_text().lower()
