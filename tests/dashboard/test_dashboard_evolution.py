"""The evolution pages in headless Chromium, against a service whose experiments run on
a fake launcher (synthetic trials, real bodies): the list, a finished evolution's page
(its fitness traces against the REST statistics, the population's rendered pictures,
the lineage of the fittest parent against the stored parents), cancel and resume of a
running one, an unknown id, and the layout at a desktop and a phone width. Also the
individual picture route over REST. Only the test server may be reached."""

from __future__ import annotations

import contextlib
import os
import shutil
from collections.abc import Iterator
from typing import Any

import httpx
import pytest

from api.app import create_app
from service.nursery import Nursery
from tests.dashboard.conftest import REPO, SCREENSHOTS, with_dashboard
from tests.service.support import FakeLauncher, ServerThread, settings_for, wait_for

os.environ.setdefault("MUJOCO_GL", "egl")
WAIT_MS = 60_000
FINISHED = {
    "name": "finished", "seed": 5, "initial": {"random": 3, "max_modules": 5}, "mu": 2,
    "lambda": 2, "generations": 3, "crossover_probability": 0.5,
    "learning": {"controller": "open_loop", "learner": "random", "trials": 3,
                 "trial_seconds": 2},
}
# Long enough (10,000 fake trials of 20 ms per experiment) to be running when cancelled.
RUNNING = {**FINISHED, "name": "running", "seed": 6, "generations": 2,
           "learning": {**FINISHED["learning"], "trials": 10_000}}
WIDTHS = {"1400": (1400, 900), "390": (390, 844)}
PLOT_BOXES = """() => [...document.querySelectorAll('[data-plot]')].map((el) => {
  const r = el.getBoundingClientRect();
  return {key: el.dataset.plot, x: r.left, y: r.top + window.scrollY, w: r.width, h: r.height};
})"""
PICTURES_DONE = """(sel) => {
  const figs = [...document.querySelectorAll(sel + ' figure.media')];
  return figs.length > 0 && figs.every((f) => {
    const img = f.querySelector('img');
    return f.classList.contains('missing') || (img && img.complete && !img.hidden);
  });
}"""


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    """A served app with one finished evolution and one still running."""
    n = Nursery(settings_for(tmp_path_factory.mktemp("evolution-page")),
                launcher=FakeLauncher(delay=0.02))
    with ServerThread(with_dashboard(create_app(nursery=n))) as srv, \
            httpx.Client(base_url=srv.url, timeout=60) as c:
        done = c.post("/api/v1/evolutions", json=FINISHED).json()["id"]
        wait_for(lambda: c.get(f"/api/v1/evolutions/{done}").json()["state"] == "completed",
                 timeout=120, every=0.2)
        running = c.post("/api/v1/evolutions", json=RUNNING).json()["id"]
        yield srv.url, c, done, running
    n.close()


@contextlib.contextmanager
def opened(browser, url: str, width: str) -> Iterator[tuple[Any, list[str]]]:
    """A page at one of WIDTHS, every off-host request aborted and counted."""
    w, h = WIDTHS[width]
    context = browser.new_context(viewport={"width": w, "height": h})
    p = context.new_page()
    problems: list[str] = []
    p.on("pageerror", lambda exc: problems.append(f"page error: {exc}"))
    p.on("console", lambda m: problems.append(m.text) if m.type == "error" else None)

    def guard(route) -> None:
        if route.request.url.startswith((url + "/", "blob:", "data:")):
            route.continue_()
        else:
            problems.append(f"off-host: {route.request.url}")
            route.abort()

    context.route("**/*", guard)
    try:
        yield p, problems
    finally:
        context.close()


@pytest.fixture(params=list(WIDTHS), ids=list(WIDTHS))
def page(request, browser, site):
    """A page at each of the two widths."""
    with opened(browser, site[0], request.param) as (p, problems):
        yield p, request.param, problems


@pytest.fixture
def wide(browser, site):
    """A page at the desktop width only."""
    with opened(browser, site[0], "1400") as (p, problems):
        yield p, problems


def overlap(a: dict[str, float], b: dict[str, float]) -> bool:
    return (a["x"] + 0.5 < b["x"] + b["w"] and b["x"] + 0.5 < a["x"] + a["w"]
            and a["y"] + 0.5 < b["y"] + b["h"] and b["y"] + 0.5 < a["y"] + a["h"])


def ancestors(c: httpx.Client, eid: int, start: int) -> set[int]:
    """The individual and every ancestor, walked here from the stored parents."""
    inds = {i["id"]: i for i in c.get(f"/api/v1/evolutions/{eid}/individuals",
                                      params={"limit": 1000}).json()["data"]}
    seen, todo = set(), [start]
    while todo:
        i = todo.pop()
        if i not in seen:
            seen.add(i)
            todo.extend(inds[i]["parents"])
    return seen


def test_list_and_a_finished_evolution(site, page):
    url, c, done, running = site
    p, width, problems = page
    p.goto(f"{url}/#/")
    p.click("nav a[data-nav=evolutions]")
    p.wait_for_selector(f"tr[data-evolution-id='{running}']", timeout=WAIT_MS)
    assert p.get_attribute(f"tr[data-evolution-id='{done}']", "data-state") == "completed"
    assert p.get_attribute("nav a[data-nav=evolutions]", "class") == "active"
    p.click(f"tr[data-evolution-id='{done}'] a >> nth=1")
    p.wait_for_selector("#evolution-fitness .js-plotly-plot", timeout=WAIT_MS)
    assert p.evaluate("() => location.hash") == f"#/evolutions/{done}"

    evo = c.get(f"/api/v1/evolutions/{done}").json()
    traces = p.evaluate("""() => document.querySelector('#evolution-fitness .js-plotly-plot')
        .data.map((t) => ({role: t.meta.role, x: [...t.x], y: [...t.y], fill: t.fill || null}))""")
    by_role = {t["role"]: t for t in traces}
    assert set(by_role) == {"fitness-q1", "fitness-band", "mean", "best"}
    gens = evo["per_generation"]
    assert by_role["best"]["x"] == [g["generation"] for g in gens] == [0, 1, 2]
    assert by_role["best"]["y"] == pytest.approx([g["fitness"]["best"] for g in gens])
    assert by_role["mean"]["y"] == pytest.approx([g["fitness"]["mean"] for g in gens])
    assert by_role["fitness-q1"]["y"] == pytest.approx([g["fitness"]["q1"] for g in gens])
    assert by_role["fitness-band"]["y"] == pytest.approx([g["fitness"]["q3"] for g in gens])
    assert by_role["fitness-band"]["fill"] == "tonexty"
    body_roles = p.evaluate("""() => document.querySelector('#evolution-bodies .js-plotly-plot')
        .data.map((t) => [t.meta.role, [...t.y]])""")
    assert dict(body_roles)["modules-mean"] == pytest.approx([g["modules"]["mean"] for g in gens])
    assert dict(body_roles)["hinges-mean"] == pytest.approx([g["hinges"]["mean"] for g in gens])

    # the population: generation 2's two bodies, rendered
    p.wait_for_function(PICTURES_DONE, arg="#evolution-population", timeout=WAIT_MS)
    last = c.get(f"/api/v1/evolutions/{done}/individuals", params={"generation": 2}).json()
    shown = p.evaluate("""() => [...document.querySelectorAll('#evolution-population .individual')]
        .map((el) => Number(el.dataset.individual))""")
    assert shown == [i["id"] for i in last["data"]]
    widths = p.evaluate("""() => [...document.querySelectorAll('#evolution-population img')]
        .map((i) => i.naturalWidth)""")
    assert len(widths) == 2 and all(w > 0 for w in widths), widths
    assert not p.query_selector(".evolution-cancel")  # a completed run has no cancel

    # the lineage of the fittest parent, each entry with its operator and fitness
    best = evo["parents"][0]
    p.wait_for_selector("ol.lineage li", timeout=WAIT_MS)
    listed = p.evaluate("""() => [...document.querySelectorAll('ol.lineage li')]
        .map((li) => [Number(li.dataset.individual), li.textContent])""")
    assert {i for i, _ in listed} == ancestors(c, done, best)
    assert listed[0][0] == best
    inds = {i["id"]: i for i in c.get(f"/api/v1/evolutions/{done}/individuals").json()["data"]}
    for i, text in listed:
        assert inds[i]["operator"] in text and f"#{i}" in text
    assert len(listed) > 1  # generation 0 is never the fittest here: a real lineage

    geo = p.evaluate(PLOT_BOXES)
    vw = p.evaluate("() => document.documentElement.clientWidth")
    assert p.evaluate("() => document.documentElement.scrollWidth") <= vw
    assert {g["key"] for g in geo} == {"evolution-fitness", "evolution-bodies"}
    for g in geo:
        assert g["w"] > 0 and g["x"] >= -0.5 and g["x"] + g["w"] <= vw + 0.5, (width, g)
    assert not overlap(geo[0], geo[1]), (width, geo)
    p.wait_for_function(PICTURES_DONE, arg="#evolution-lineage", timeout=WAIT_MS)
    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    shot = SCREENSHOTS / f"evolution_{width}.png"
    p.screenshot(path=str(shot), full_page=True)
    if os.environ.get("NURSERY_DOC_SCREENSHOTS"):
        shutil.copy(shot, REPO / "docs" / "img" / shot.name)

    # an ancestor opens its experiment
    ancestor = listed[-1][0]
    p.click(f"ol.lineage li[data-individual='{ancestor}'] a.lineage-link")
    p.wait_for_selector("#experiment-summary dl.facts", timeout=WAIT_MS)
    assert p.evaluate("() => location.hash") == f"#/experiments/{inds[ancestor]['experiment_id']}"
    assert not problems, problems


def test_cancel_and_resume_a_running_evolution(site, wide):
    url, c, _, running = site
    p, problems = wide
    p.on("dialog", lambda d: d.accept())
    p.goto(f"{url}/#/evolutions/{running}")
    p.wait_for_selector(".evolution-cancel", timeout=WAIT_MS)
    p.click(".evolution-cancel")
    p.wait_for_selector(".evolution-resume", timeout=WAIT_MS)
    assert c.get(f"/api/v1/evolutions/{running}").json()["state"] == "cancelled"
    states = {i["experiment_state"] for i in c.get(
        f"/api/v1/evolutions/{running}/individuals").json()["data"]}
    assert states == {"cancelled"}
    assert "cancelled" in p.text_content("#evolution-summary .action-status")
    p.click(".evolution-resume")
    p.wait_for_selector(".evolution-cancel", timeout=WAIT_MS)
    assert c.get(f"/api/v1/evolutions/{running}").json()["state"] == "running"
    p.click(".evolution-cancel")  # leave it cancelled: nothing runs on afterwards
    p.wait_for_selector(".evolution-resume", timeout=WAIT_MS)
    assert not problems, problems


def test_an_unknown_evolution_is_named(site, wide):
    url, *_ = site
    p, problems = wide
    p.goto(f"{url}/#/evolutions/999")
    p.wait_for_selector("#missing", timeout=WAIT_MS)
    assert "no evolution 999" in p.text_content("#missing")
    assert p.get_attribute("#missing a", "href") == "#/evolutions"
    # the router's 404 is the page's own; no other error
    assert all("404" in m for m in problems), problems


def test_individual_picture_route(site):
    _, c, done, _ = site
    first = c.get(f"/api/v1/evolutions/{done}/individuals", params={"limit": 1}).json()
    ind = first["data"][0]["id"]
    r = c.get(f"/api/v1/evolutions/{done}/individuals/{ind}/picture")
    assert r.status_code == 200 and r.headers["content-type"] == "image/png"
    assert r.content[:8] == b"\x89PNG\r\n\x1a\n"
    r = c.get(f"/api/v1/evolutions/{done}/individuals/99999/picture")
    assert r.status_code == 404 and r.json()["detail"] == f"no individual 99999 in evolution {done}"
    r = c.get("/api/v1/evolutions/999/individuals/1/picture")
    assert r.status_code == 404 and r.json()["detail"] == "no evolution 999"
    assert c.get(f"/api/v1/evolutions/{done}/individuals/0/picture").status_code == 422


def test_screenshots_in_the_docs_exist():
    for name in ("evolution_1400.png", "evolution_390.png"):
        assert (REPO / "docs" / "img" / name).stat().st_size > 10_000, name
    text = (REPO / "docs" / "evolution.md").read_text()
    assert "img/evolution_1400.png" in text and "img/evolution_390.png" in text

