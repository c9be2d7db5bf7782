"""The report carries the thesis' Table 4 and Table 5 rows, the figures and valid HTML."""

from __future__ import annotations

import numpy as np
from scipy import stats as sps

from service.analysis.curves import learning_curves
from service.analysis.endvalues import end_value_stats
from service.analysis.report import (
    fmt_num,
    fmt_p,
    markdown_to_html,
    report_html,
    report_markdown,
)
from service.analysis.retest import retest_analysis
from service.analysis.rows import TrialRow

FIGURES = {"curves": "fig/curves.png", "end_values": "fig/end.svg", "retest": "fig/retest.png"}


def test_number_formats():
    assert fmt_num(0.7712) == "0.77"
    assert fmt_num(-0.0362) == "-0.04"
    assert fmt_num(0.00362) == "3.62e-03"
    assert fmt_num(None) == "n/a"
    assert fmt_p(0.0004) == "<0.001**"
    assert fmt_p(0.03) == "0.030*"
    assert fmt_p(0.2) == "0.200"


def test_table4_rows(grid):
    frame = grid()
    stats = end_value_stats(frame)
    md = report_markdown(stats, figures=FIGURES)
    ends = frame.groupby(["experiment_id", "body", "controller"])["fitness"].max().reset_index()
    body_means = ends.groupby(["controller", "body"])["fitness"].mean()
    bodies = ["spider", "gecko", "snake"]
    ol = np.array([body_means[("open_loop", b)] for b in bodies])
    van = np.array([body_means[("imc_vanilla", b)] for b in bodies])
    res = sps.ttest_rel(ol, van)
    d = (ol - van).mean() / (ol - van).std(ddof=1)
    assert "### Grouped comparison over bodies (thesis Table 4)" in md
    assert "|  | OL vs IMC vanilla | OL vs IMC reservoir | IMC vanilla vs IMC reservoir |" in md
    ol_cell = f"OL {fmt_num(ol.mean())} ± {fmt_num(ol.std(ddof=1))}"
    assert f"| Mean ± SD (a) | {ol_cell} | {ol_cell} |" in md
    p_row = next(line for line in md.splitlines() if line.startswith("| p-value |"))
    assert p_row.split(" | ")[1] == fmt_p(res.pvalue)
    d_row = next(line for line in md.splitlines() if line.startswith("| Cohen's d |"))
    assert d_row.split(" | ")[1] == f"{d:.2f}"
    assert "![End values](fig/end.svg)" in md


def test_per_body_rows(grid):
    frame = grid()
    stats = end_value_stats(frame)
    md = report_markdown(stats)
    comp = stats.per_body[0]
    row = next(line for line in md.splitlines() if line.startswith("| spider | OL vs IMC vanilla"))
    assert f"| {comp.result.t_test.t:.2f} (8) | {fmt_p(comp.result.t_test.p)} |" in row
    assert f"| {comp.result.cohens_d.d:.2f} |" in row


def test_table5_rows(retest_rows):
    rows = retest_rows()
    retest = retest_analysis(rows)
    md = report_markdown(retest=retest, figures=FIGURES)
    assert "| Body | Δ OL | Δ IMC reservoir | p-value | d |" in md
    spider = [r["noisy_fitness"] - r["original_fitness"] for r in rows if r["body"] == "spider"]
    ol, res = np.array(spider[:6]), np.array(spider[6:])
    t = sps.ttest_ind(ol, res)
    pooled = np.sqrt((ol.var(ddof=1) + res.var(ddof=1)) / 2)
    star = "*" if t.pvalue < 0.05 else ""
    expected = (
        f"| spider{star} | {fmt_num(ol.mean())} ± {fmt_num(ol.std(ddof=1))} | "
        f"{fmt_num(res.mean())} ± {fmt_num(res.std(ddof=1))} | {fmt_p(t.pvalue)} | "
        f"{(ol.mean() - res.mean()) / pooled:.2f} |"
    )
    assert expected in md
    grouped = next(line for line in md.splitlines() if line.startswith("| Grouped |"))
    assert fmt_p(retest.grouped[0].result.t_test.p) in grouped
    assert "![Noise retest](fig/retest.png)" in md


def test_not_enough_data_and_partial_in_report():
    rows = [TrialRow("e1", "spider", "open_loop", "bo", 0, 1, 0.4)]
    rows.append(TrialRow("e2", "spider", "imc_reservoir", "bo", 0, 1, 0.6))
    md = report_markdown(
        end_value_stats(rows, trials_total=2), curves=learning_curves(rows, trials_total=2)
    )
    assert "> Partial grid: 2 of 2 experiments" in md
    assert "not enough data" in md
    assert "nan" not in md.lower() and "inf" not in md.lower()


def test_html_report(grid, retest_rows):
    frame = grid()
    page = report_html(
        end_value_stats(frame),
        retest_analysis(retest_rows()),
        FIGURES | {"extra": "x.png"},
        curves=learning_curves(frame),
    )
    assert page.startswith("<!DOCTYPE html>")
    assert '<img src="fig/curves.png" alt="Learning curves">' in page
    assert '<img src="x.png" alt="extra">' in page
    assert "<th>Δ OL</th><th>Δ IMC reservoir</th><th>p-value</th><th>d</th>" in page
    assert page.count("<table>") == page.count("</table>") >= 5
    assert "<td>Grouped</td>" in page


def test_markdown_to_html_escapes_and_splits_cells():
    out = markdown_to_html("# A <b>\n\n| x | y |\n|---|---|\n| a\\|b | <i> |\n\ntext & more\n")
    assert "<h1>A &lt;b&gt;</h1>" in out
    assert "<td>a|b</td><td>&lt;i&gt;</td>" in out
    assert "<p>text &amp; more</p>" in out
    assert markdown_to_html("![x](a.png)\n![broken\n").count("<img") == 1
