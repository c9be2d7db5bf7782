"""The report carries the thesis' Table 4 and Table 5 rows, the figures and valid HTML."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats as sps

from service.analysis.curves import learning_curves
from service.analysis.endvalues import end_value_stats
from service.analysis.numbers import format_number as fmt_num
from service.analysis.report import (
    fmt_p,
    markdown_to_html,
    report_html,
    report_markdown,
)
from service.analysis.retest import retest_analysis
from service.analysis.rows import TrialRow

FIGURES = {"curves": "fig/curves.png", "end_values": "fig/end.svg", "retest": "fig/retest.png"}


def test_number_formats():
    assert fmt_num(0.7712) == "0.771"
    assert fmt_num(-0.0362) == "-0.0362"
    assert fmt_num(0.000362) == "3.62e-04"
    assert fmt_num(None) == "–"
    assert fmt_p(0.0004) == "< 0.001**"
    assert fmt_p(0.03) == "0.03*"
    assert fmt_p(0.2) == "0.2"
    assert fmt_p(None) == "not enough data"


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
    d_z = (ol - van).mean() / (ol - van).std(ddof=1)
    d_pooled = (ol.mean() - van.mean()) / np.sqrt((ol.var(ddof=0) + van.var(ddof=0)) / 2)
    assert "### Grouped comparison over bodies (thesis Table 4)" in md
    assert "|  | OL vs IMC vanilla | OL vs IMC reservoir | IMC vanilla vs IMC reservoir |" in md
    ol_cell = f"OL {fmt_num(ol.mean())} ± {fmt_num(ol.std(ddof=1))}"
    assert f"| Mean ± SD (a) | {ol_cell} | {ol_cell} |" in md
    p_row = next(line for line in md.splitlines() if line.startswith("| p-value |"))
    assert p_row.split(" | ")[1] == fmt_p(res.pvalue)
    holm_row = next(line for line in md.splitlines() if line.startswith("| p (Holm) |"))
    assert holm_row.split(" | ")[1] == fmt_p(stats.grouped[0].result.t_test.p_holm)
    pooled_row = next(
        line for line in md.splitlines() if line.startswith("| Cohen's d (pooled SD) |")
    )
    assert pooled_row.split(" | ")[1] == fmt_num(d_pooled)
    z_row = next(line for line in md.splitlines() if line.startswith("| Cohen's d_z |"))
    assert z_row.split(" | ")[1] == fmt_num(d_z)
    assert "![End values](fig/end.svg)" in md


def test_per_body_rows(grid):
    frame = grid()
    stats = end_value_stats(frame)
    md = report_markdown(stats)
    comp = stats.per_body[0]
    row = next(line for line in md.splitlines() if line.startswith("| spider | OL vs IMC vanilla"))
    assert f"| {fmt_num(comp.result.t_test.t)} (8) | {fmt_p(comp.result.t_test.p)} |" in row
    assert f"| {fmt_num(comp.result.cohens_d.d)} |" in row


def test_table5_rows(retest_rows):
    rows = retest_rows()
    retest = retest_analysis(rows)
    md = report_markdown(retest=retest, figures=FIGURES)
    assert "| Body | Δ OL | Δ IMC reservoir | p-value | p (Holm) | d |" in md
    spider = [r["noisy_fitness"] - r["original_fitness"] for r in rows if r["body"] == "spider"]
    ol, res = np.array(spider[:6]), np.array(spider[6:])
    t = sps.ttest_ind(ol, res)
    pooled = np.sqrt((ol.var(ddof=1) + res.var(ddof=1)) / 2)
    star = "*" if t.pvalue < 0.05 else ""
    holm = fmt_p(retest.per_body[0].result.t_test.p_holm)
    expected = (
        f"| spider{star} | {fmt_num(ol.mean())} ± {fmt_num(ol.std(ddof=1))} | "
        f"{fmt_num(res.mean())} ± {fmt_num(res.std(ddof=1))} | {fmt_p(t.pvalue)} | "
        f"{holm} | {fmt_num((ol.mean() - res.mean()) / pooled)} |"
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
    assert (
        '<th>Body</th><th class="num">Δ OL</th><th class="num">Δ IMC reservoir</th>'
        '<th class="num">p-value</th><th class="num">p (Holm)</th><th class="num">d</th>' in page
    )
    assert page.count("<table>") == page.count("</table>") >= 5
    assert page.count("<tbody>") == page.count("<table>")
    assert "<td>Grouped</td>" in page


def test_markdown_to_html_escapes_and_splits_cells():
    out = markdown_to_html("# A <b>\n\n| x | y |\n|---|---|\n| a\\|b | <i> |\n\ntext & more\n")
    assert "<h1>A &lt;b&gt;</h1>" in out
    assert "<td>a|b</td><td>&lt;i&gt;</td>" in out
    assert "<p>text &amp; more</p>" in out
    assert markdown_to_html("![x](a.png)\n![broken\n").count("<img") == 1


def _one_trial_rows(values_by_group):
    return [
        TrialRow(f"{body}-{controller}-{run}", body, controller, "bo", run, 1, v)
        for (body, controller), values in values_by_group.items()
        for run, v in enumerate(values)
    ]


def test_report_lists_failed_assumption_checks():
    normal = [1.0, 1.1, 0.9, 1.05, 0.95, 1.02, 0.98]
    skewed = [2.0, 2.01, 2.02, 1.99, 2.0, 2.01, 6.0]
    stats = end_value_stats(
        _one_trial_rows({("spider", "open_loop"): normal, ("spider", "imc_vanilla"): skewed})
    )
    md = report_markdown(stats)
    assert "2 assumption check(s) failed at p < 0.05" in md
    shapiro_p = fmt_p(sps.shapiro(skewed).pvalue)
    assert (
        f"| Shapiro-Wilk (normality of the group) | spider, IMC vanilla | {shapiro_p} | "
        "Mann-Whitney U |"
    ) in md
    f_p = fmt_p(stats.per_body[0].result.f_test.p)
    assert (
        f"| F-test (equal variances) | OL vs IMC vanilla in spider | {f_p} | Mann-Whitney U |" in md
    )
    page = report_html(stats)
    assert "<td>F-test (equal variances)</td>" in page


def test_report_says_when_no_assumption_check_failed():
    stats = end_value_stats(
        _one_trial_rows(
            {
                ("spider", "open_loop"): [1.0, 1.1, 0.9, 1.05, 0.95, 1.02, 0.98],
                ("spider", "imc_vanilla"): [2.0, 2.1, 1.9, 2.05, 1.95, 2.02, 1.98],
            }
        )
    )
    md = report_markdown(stats)
    assert "No assumption check failed at p < 0.05" in md
    assert "| Check | Where |" not in md


def test_per_body_rows_carry_holm_and_mann_whitney(grid):
    stats = end_value_stats(grid())
    md = report_markdown(stats)
    comp = stats.per_body[0]
    r = comp.result
    row = next(line for line in md.splitlines() if line.startswith("| spider | OL vs IMC vanilla"))
    assert (
        f"| {fmt_p(r.t_test.p)} | {fmt_p(r.t_test.p_holm)} | {fmt_num(r.cohens_d.d)} | "
        f"{fmt_num(r.mann_whitney.u)} | {fmt_p(r.mann_whitney.p)} | "
        f"{fmt_p(r.mann_whitney.p_holm)} |"
    ) in row
    assert "per-body t-tests 9, per-body Mann-Whitney U 9, grouped paired t-tests 3" in md
    wilcoxon = next(line for line in md.splitlines() if line.startswith("| Wilcoxon p |"))
    assert wilcoxon.split(" | ")[1] == fmt_p(stats.grouped[0].result.wilcoxon.p)


def test_tracking_error_table(grid):
    frame = grid(runs=2, trials=12)
    frame["tracking_error"] = 0.01 * frame["number"] + (frame["run"] == 1) * 0.1
    stats = end_value_stats(frame)
    md = report_markdown(stats)
    assert "## Tracking error" in md
    assert (
        "| Body | Condition | Experiments | All trials: mean ± SD | Last 10 trials: mean ± SD |"
        in md
    )
    g = stats.tracking_error.groups[0]
    # all 12 trials: mean 0.065 (run 0), 0.165 (run 1); last 10: 0.075, 0.175
    assert g.all_trials.mean == pytest.approx(0.115)
    assert g.last_trials.mean == pytest.approx(0.125)
    expected = (
        f"| spider | OL | 2 | {fmt_num(0.115)} ± {fmt_num(g.all_trials.std)} | "
        f"{fmt_num(0.125)} ± {fmt_num(g.last_trials.std)} |"
    )
    assert expected in md
    assert "## Tracking error" not in report_markdown(end_value_stats(grid()))


def test_retest_section_names_sigma_repeats_and_d_dir(retest_rows):
    rows = [{**r, "noise_sigma": 0.05} for r in retest_rows()]
    rows += [{**r, "noise_sigma": 0.05, "noisy_fitness": r["noisy_fitness"] + 0.01} for r in rows]
    retest = retest_analysis(rows)
    md = report_markdown(retest=retest)
    assert "Noise sigma 0.05, 2 repeats per experiment" in md
    assert "### Delta D_dir per body" in md
    d_dir = retest.delta_d_dir.per_body[0].result
    row = next(
        line
        for line in md.split("### Delta D_dir per body")[1].splitlines()
        if line.startswith("| spider")
    )
    assert (
        f"| {fmt_p(d_dir.t_test.p)} | {fmt_p(d_dir.t_test.p_holm)} | {fmt_num(d_dir.cohens_d.d)} |"
        in row
    )
    grouped = next(line for line in md.splitlines() if line.startswith("| Grouped |"))
    assert grouped.endswith(f"| {fmt_num(retest.grouped[0].result.cohens_d_pooled.d)} |")
    assert "| Body | Condition | Metric | n | Original | Noisy | Δ | Relative Δ |" in md


def test_grouped_table_has_a_row_per_pair_beyond_three_pairs(grid):
    controllers = ("open_loop", "p_feedback", "imc_vanilla", "imc_vanilla_residual")
    stats = end_value_stats(grid(controllers=controllers))
    md = report_markdown(stats, figures=FIGURES)
    section = md.split("### Grouped comparison over bodies")[1].split("###")[0]
    rows = [line for line in section.splitlines() if line.startswith("| OL vs ")]
    assert len(rows) == 3  # OL against each of the three others, one row each
    first = next(g for g in stats.grouped if g.b[0] == "p_feedback")
    assert rows[0].startswith("| OL vs P feedback |")
    assert rows[0].split(" | ")[5] == fmt_p(first.result.t_test.p)
    assert "| Comparison (a vs b) |" in section


def _settings(**kw):
    from service.analysis.report import (
        MjcfRecord,
        ProvenanceSummary,
        ReportSettings,
        VariantSettings,
    )

    prov = ProvenanceSummary(
        experiments=4,
        commit={"abc123def": 3, "0fedcba98-dirty": 1},
        versions={"mujoco": ({"3.2.0": 4}, {"3.2.0": 3, None: 1}),
                  "scipy": ({None: 4}, {"1.14.0": 3, None: 1})},
        python=({"3.11.7": 4}, {"3.11.7": 3, None: 1}),
        mjcf=[MjcfRecord("spider", "soft", {"a" * 64: 2}, 2),
              MjcfRecord("spider", "stiff", {"b" * 64: 2}, 2)],
    )
    base = dict(
        name="g", seed=7, bodies=["spider"], controllers=["open_loop", "imc_vanilla"],
        learners=["bo"], runs=2, trials=30, trial_seconds=60.0, target_direction=0.0,
        servo="position", controller_options={"reservoir_size": 100},
        learner_options={"n_init": 10},
        variants=[
            VariantSettings("soft", {}, {"reservoir_size": 100}, {"n_init": 10}, "position",
                            {}, 0.0),
            VariantSettings("stiff", {"servo_options": {"kp": 2.5}}, {"reservoir_size": 100},
                            {"n_init": 10}, "position", {"kp": 2.5}, 0.0),
        ],
        n_init=[("bo", "soft", 10), ("bo", "stiff", 10)],
        warnings=["learner 'bo': trials 30 <= n_init 50"],
        retest_sigma=0.05, retest_repeats=5, retest_sigmas=[0.05, 0.1],
        provenance=prov,
    )
    base.update(kw)
    return ReportSettings(**base)


def test_report_opens_with_settings_and_provenance(grid):
    md = report_markdown(end_value_stats(grid()), settings=_settings(), title="Grid 3: g")
    head = md.split("## End values")[0]
    assert head.index("## Settings") < head.index("## Provenance")
    assert "| Controllers | OL (open_loop), IMC vanilla (imc_vanilla) |" in head
    assert "| Controller options | reservoir_size=100 |" in head
    assert "| n_init (initial Latin-hypercube samples) | bo 10 |" in head  # same in each
    assert ("| Noise retest | noise sigma 0.05, 5 repeats (stored sigmas: 0.05, 0.1; this "
            "report shows 0.05) |") in head
    assert "> Budget warning: learner 'bo': trials 30 <= n_init 50" in head
    assert '| stiff | servo_options={"kp": 2.5} | reservoir_size=100 | n_init=10 | position |' \
        " kp=2.5 | 0 rad | bo 10 |" in head
    assert ("| Code commit | differs between experiments: abc123def (3 of 4), "
            "0fedcba98-dirty (1 of 4) |") in head
    assert "| mujoco | 3.2.0 | 3.2.0 (1 of 4 experiments recorded none) |" in head
    assert "| scipy | not recorded | 1.14.0 (1 of 4 experiments recorded none) |" in head
    assert f"| spider | soft | {'a' * 64} |" in head
    assert f"| spider | stiff | {'b' * 64} |" in head
    assert "| Noise retest | no retest yet |" in report_markdown(
        settings=_settings(retest_sigma=None, retest_repeats=0, retest_sigmas=[]))


def test_html_is_one_styled_page_with_its_figures_inside(grid, retest_rows):
    from service.analysis.report import STYLESHEET, png_data_uri

    png = b"\x89PNG\r\n\x1a\n" + b"\0" * 8
    figures = {n: png_data_uri(png) for n in ("curves", "end_values", "retest")}
    frame = grid()
    page = report_html(end_value_stats(frame), retest_analysis(retest_rows()), figures,
                       curves=learning_curves(frame), settings=_settings())
    assert page.count('<img src="data:image/png;base64,iVBORw0KGgo') == 3
    assert "http://" not in page and "https://" not in page
    assert f"<style>\n{STYLESHEET}</style>" in page
    for rule in ("border-collapse", "tbody tr:nth-child(even)", "td.num", "max-width",
                 "img{"):
        assert rule in STYLESHEET
    assert "@import" not in STYLESHEET and "url(" not in STYLESHEET
    # numbers right-aligned, names and hashes not
    assert '<td class="num">' in page
    assert f"<td>{'a' * 64}</td>" in page and "<td>3.11.7</td>" in page


def test_report_numbers_go_through_format_number(grid, retest_rows):
    stats = end_value_stats(grid())
    md = report_markdown(stats)
    g = stats.groups[0]
    assert f"| {fmt_num(g.summary.mean)} ± {fmt_num(g.summary.std)} (n=5) |" in md
    retest = retest_analysis(retest_rows())
    snake = next(c for c in retest.per_body if c.body == "snake").result.t_test
    assert snake.p < 0.001
    row = next(line for line in report_markdown(retest=retest).splitlines()
               if line.startswith("| snake*"))
    assert row.split(" | ")[3] == "< 0.001**"  # Table 5's p-value column


def test_report_flags_unstable_trials_and_keeps_their_fitness():
    rows = [
        {"experiment_id": e, "body": "spider", "controller": "open_loop", "learner": "bo",
         "run": e, "number": n, "fitness": 0.1 * n, "unstable": 2 if (e, n) == (1, 2) else 0}
        for e in (0, 1) for n in (1, 2, 3)
    ]
    curves = learning_curves(rows)
    text = report_markdown(end_value_stats(rows), curves=curves)
    assert "> Unstable physics: 1 trial had MuJoCo warnings" in text
    assert "spider, OL: 1." in text
    stable = [dict(r, unstable=0) for r in rows]
    assert "Unstable physics" not in report_markdown(
        end_value_stats(stable), curves=learning_curves(stable))
