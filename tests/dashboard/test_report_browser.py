"""The one number format in the page and in the report: dom.js num() and pValue() write
what service/analysis/numbers.py writes; and ``nursery report --out`` gives a report
that opens with its figures in Chromium from a folder copied elsewhere, or from one
self-contained HTML file, reaching for nothing off the file."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

from api.cli import main
from service.analysis.numbers import format_number, format_p
from tests.dashboard.test_dashboard_browser import open_page
from tests.service.analysis.test_analysis_numbers import TABLE

#: The values of the brief and of the table, exact halves (where Python's own format
#: rounds to even and toExponential away from zero) and a seeded spread of magnitudes.
TIES = [k / 8 for k in range(1, 400, 2)] + [k / 2 for k in range(1, 400, 2)] + [0.03125]
_rng = np.random.default_rng(5)
SPREAD = [float(x) for x in _rng.standard_normal(500) * 10.0 ** _rng.integers(-12, 12, 500)]
VALUES = [v for v, _ in TABLE] + TIES + SPREAD + [round(x, 3) for x in SPREAD[:100]]


def test_dom_num_writes_what_format_number_writes(tab, service):
    open_page(tab, service, "#/")
    js = tab.page.evaluate(
        """async (values) => {
            const m = await import('/dashboard/static/js/dom.js');
            return {num: values.map((v) => m.num(v)), p: values.map((v) => m.pValue(v))};
        }""",
        VALUES,
    )
    python = [format_number(v) for v in VALUES]
    mismatched = [(v, j, p) for v, j, p in zip(VALUES, js["num"], python, strict=True) if j != p]
    assert not mismatched
    assert js["num"][: len(TABLE)] == [text for _, text in TABLE]
    assert js["p"] == [format_p(v) for v in VALUES]
    tab.assert_clean()


def _open_file(browser, path: Path) -> tuple[list[dict], list[str]]:
    """The page's images (src kind, natural width) and any request off the file."""
    context = browser.new_context(viewport={"width": 1200, "height": 900})
    elsewhere: list[str] = []

    def guard(route) -> None:
        url = route.request.url
        if url.startswith(("file://", "data:")):
            route.continue_()
        else:
            elsewhere.append(url)
            route.abort()

    context.route("**/*", guard)
    page = context.new_page()
    try:
        page.goto(path.as_uri())
        page.wait_for_load_state("load")
        images = page.evaluate(
            """() => [...document.images].map((i) => ({
                src: i.getAttribute('src').slice(0, 22), width: i.naturalWidth,
                shown: i.getBoundingClientRect().width}))"""
        )
        page.screenshot(path=str(path.with_suffix(".png")), full_page=True)
    finally:
        context.close()
    return images, elsewhere


def test_report_folder_opens_with_its_figures_when_copied(browser, service, tmp_path, capsys):
    gid = str(service.grid["id"])
    written = tmp_path / "written"
    assert main(["report", gid, "--url", service.url, "--out", str(written), "--html"]) == 0
    capsys.readouterr()
    moved = tmp_path / "elsewhere" / "copy"
    shutil.copytree(written, moved)
    shutil.rmtree(written)
    page = (moved / "report.html").read_text()
    assert "http://" not in page and "https://" not in page
    assert "## Settings" not in page and "<h2>Settings</h2>" in page
    images, elsewhere = _open_file(browser, moved / "report.html")
    assert [i["src"] for i in images] == ["curves.png", "end_values.png", "retest.png"]
    assert all(i["width"] > 0 and i["shown"] <= 1200 for i in images), images
    assert not elsewhere


def test_one_html_file_carries_its_figures(browser, service, tmp_path, capsys):
    gid = str(service.grid["id"])
    out = tmp_path / "mail" / "grid.html"
    out.parent.mkdir()
    assert main(["report", gid, "--url", service.url, "--out", str(out)]) == 0
    capsys.readouterr()
    alone = tmp_path / "inbox" / "grid.html"
    alone.parent.mkdir()
    shutil.move(out, alone)
    assert "http://" not in alone.read_text()
    images, elsewhere = _open_file(browser, alone)
    assert len(images) == 3
    assert all(i["src"].startswith("data:image/png;base64") and i["width"] > 0 for i in images)
    assert not elsewhere
