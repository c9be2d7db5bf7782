"""A Markdown (and HTML) report with the thesis' tables and the figures embedded.

Table 4 (grouped comparison of end values, paired over bodies) keeps the thesis'
shape: one column per pair of conditions, rows for each side's mean +- SD, t, p and
Cohen's d (the pooled-SD d the thesis reports, and d_z beside it). Table 5 (delta
fitness under noise) has one row per body, a column per condition with its mean delta
+- SD, p and d per pair, and a "Grouped" row from the paired test over bodies; delta
D_dir gets the same table. Every p comes with its Holm-Bonferroni correction, every
t-test with its rank test, and the failed assumption checks are listed so a reader
knows which of the two to read. The HTML is converted from the Markdown by the small
converter below (only the constructs this report writes), so no dependency is added.
"""

from __future__ import annotations

import html
import re
from collections.abc import Mapping, Sequence
from itertools import combinations

from .comparisons import (
    AssumptionFailure,
    BodyComparison,
    ConditionAnalysis,
    GroupedComparison,
    GroupValues,
    body_means,
)
from .curves import CurvesResult
from .endvalues import EndValueStats
from .labels import Naming, condition_label, naming, noise_text
from .retest import RetestAnalysis
from .rows import Completeness, Condition, body_sort_key, condition_of, condition_sort_key
from .stattests import (
    EffectSize,
    FTest,
    MannWhitney,
    NotEnoughData,
    ShapiroWilk,
    Summary,
    TTest,
    Wilcoxon,
    stars,
    summary,
)
from .tracking import TrackingErrorStats

NA = "not enough data"


def fmt_num(x: float | None) -> str:
    """Two decimals, or two significant digits in e-notation for small magnitudes."""
    if x is None:
        return "n/a"
    if x == 0 or abs(x) >= 0.01:
        return f"{x:.2f}"
    return f"{x:.2e}"


def fmt_summary(s: Summary) -> str:
    """ "mean ± SD" (the SD as n/a below two values)."""
    if s.mean is None:
        return "n/a"
    return f"{fmt_num(s.mean)} ± {fmt_num(s.std)}"


def fmt_p(p: float | None) -> str:
    """p with its stars; below 0.001 written "<0.001"."""
    if p is None:
        return NA
    text = "<0.001" if p < 0.001 else f"{p:.3f}"
    return text + stars(p)


def fmt_t(test: TTest | NotEnoughData) -> str:
    return NA if isinstance(test, NotEnoughData) else f"{test.t:.2f} ({test.df})"


def fmt_test_p(
    test: TTest | FTest | ShapiroWilk | MannWhitney | Wilcoxon | NotEnoughData,
) -> str:
    return NA if isinstance(test, NotEnoughData) else fmt_p(test.p)


def fmt_holm(test: TTest | MannWhitney | Wilcoxon | NotEnoughData) -> str:
    """The Holm-adjusted p with its stars ("n/a" where no family was formed)."""
    if isinstance(test, NotEnoughData):
        return NA
    return "n/a" if test.p_holm is None else fmt_p(test.p_holm)


def fmt_u(test: MannWhitney | NotEnoughData) -> str:
    return NA if isinstance(test, NotEnoughData) else f"{test.u:g}"


def fmt_d(effect: EffectSize | NotEnoughData) -> str:
    return NA if isinstance(effect, NotEnoughData) else f"{effect.d:.2f}"


def fmt_f(test: FTest | NotEnoughData) -> str:
    if isinstance(test, NotEnoughData):
        return NA
    return f"{test.f:.2f} ({test.df1}, {test.df2}), p {fmt_p(test.p)}"


def _cell(text: object) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def table(header: Sequence[object], rows: Sequence[Sequence[object]]) -> list[str]:
    """A Markdown pipe table."""
    lines = ["| " + " | ".join(_cell(h) for h in header) + " |"]
    lines.append("|" + "|".join("---" for _ in header) + "|")
    lines += ["| " + " | ".join(_cell(c) for c in row) + " |" for row in rows]
    return lines + [""]


def _figure(lines: list[str], figures: Mapping[str, str], name: str, alt: str) -> None:
    if name in figures:
        lines += [f"![{alt}]({figures[name]})", ""]


def _partial_note(comp: Completeness, what: str) -> list[str]:
    if not comp.partial:
        return []
    return [
        f"> Partial grid: {len(comp.incomplete)} of {comp.experiments} experiments do not "
        f"have all their trials yet; the {what} use the trials that exist.",
        "",
    ]


def _curves_section(curves: CurvesResult, figures: Mapping[str, str]) -> list[str]:
    lines = ["## Learning curves", ""]
    lines += _partial_note(curves.completeness, "curves")
    _figure(lines, figures, "curves", "Learning curves")
    named = naming(condition_of(c) for c in curves.curves)
    pct = f"{100 * curves.confidence:g}%"
    rows = []
    for c in curves.curves:
        if not c.trials:
            continue
        band = NA if c.lower[-1] is None else f"{fmt_num(c.lower[-1])} to {fmt_num(c.upper[-1])}"
        rows.append(
            [
                c.body,
                condition_label(condition_of(c), named),
                c.trials[-1],
                c.runs[-1],
                fmt_num(c.mean[-1]),
                band,
            ]
        )
    kind = "best-so-far fitness" if curves.kind == "best" else "fitness"
    lines += [f"Mean {kind} at the last trial reached, with its {pct} t-band over runs.", ""]
    lines += table(["Body", "Condition", "Last trial", "Runs", "Mean", f"{pct} band"], rows)
    return lines


def _conditions(groups: Sequence[GroupValues]) -> list[Condition]:
    return sorted({condition_of(g) for g in groups}, key=condition_sort_key)


def _group_table(groups: Sequence[GroupValues], named: Naming) -> list[str]:
    conditions = _conditions(groups)
    bodies = sorted({g.body for g in groups}, key=body_sort_key)
    index = {(g.body, *condition_of(g)): g for g in groups}
    rows = []
    for body in bodies:
        row: list[object] = [body]
        for cond in conditions:
            g = index.get((body, *cond))
            row.append("" if g is None else f"{fmt_summary(g.summary)} (n={g.summary.n})")
        rows.append(row)
    return table(["Body", *(condition_label(c, named) for c in conditions)], rows)


WIDE_GROUPED_PAIRS = 3
"""Up to this many pairs the grouped table has one column per pair, as the thesis'
Table 4; beyond it one row per pair (15 columns of pairs would not be read)."""


def _grouped_table(grouped: Sequence[GroupedComparison], named: Naming) -> list[str]:
    if not grouped:
        return ["No pair of conditions to compare.", ""]
    if len(grouped) > WIDE_GROUPED_PAIRS:
        return _grouped_rows(grouped, named)
    header = [""] + [
        f"{condition_label(g.a, named)} vs {condition_label(g.b, named)}" for g in grouped
    ]
    rows = [
        ["Mean ± SD (a)"]
        + [f"{condition_label(g.a, named)} {fmt_summary(g.result.a)}" for g in grouped],
        ["Mean ± SD (b)"]
        + [f"{condition_label(g.b, named)} {fmt_summary(g.result.b)}" for g in grouped],
        ["Bodies"] + [str(len(g.bodies)) for g in grouped],
        ["t (df)"] + [fmt_t(g.result.t_test) for g in grouped],
        ["p-value"] + [fmt_test_p(g.result.t_test) for g in grouped],
        ["p (Holm)"] + [fmt_holm(g.result.t_test) for g in grouped],
        ["Cohen's d (pooled SD)"] + [fmt_d(g.result.cohens_d_pooled) for g in grouped],
        ["Cohen's d_z"] + [fmt_d(g.result.cohens_d_z) for g in grouped],
        ["Wilcoxon p"] + [fmt_test_p(g.result.wilcoxon) for g in grouped],
        ["Wilcoxon p (Holm)"] + [fmt_holm(g.result.wilcoxon) for g in grouped],
        ["Shapiro-Wilk p (differences)"]
        + [fmt_test_p(g.result.shapiro_differences) for g in grouped],
    ]
    return table(header, rows)


def _grouped_rows(grouped: Sequence[GroupedComparison], named: Naming) -> list[str]:
    header = ["Comparison (a vs b)", "a: mean ± SD", "b: mean ± SD", "Bodies", "t (df)",
              "p-value", "p (Holm)", "Cohen's d (pooled SD)", "Cohen's d_z", "Wilcoxon p",
              "Wilcoxon p (Holm)", "Shapiro-Wilk p (differences)"]
    rows = [
        [f"{condition_label(g.a, named)} vs {condition_label(g.b, named)}",
         fmt_summary(g.result.a), fmt_summary(g.result.b), str(len(g.bodies)),
         fmt_t(g.result.t_test), fmt_test_p(g.result.t_test), fmt_holm(g.result.t_test),
         fmt_d(g.result.cohens_d_pooled), fmt_d(g.result.cohens_d_z),
         fmt_test_p(g.result.wilcoxon), fmt_holm(g.result.wilcoxon),
         fmt_test_p(g.result.shapiro_differences)]
        for g in grouped
    ]
    return table(header, rows)


def _per_body_table(per_body: Sequence[BodyComparison], named: Naming) -> list[str]:
    if not per_body:
        return ["No body has two conditions to compare.", ""]
    rows = []
    for c in per_body:
        r = c.result
        rows.append(
            [
                c.body,
                f"{condition_label(c.a, named)} vs {condition_label(c.b, named)}",
                f"{fmt_summary(r.a)} (n={r.a.n})",
                f"{fmt_summary(r.b)} (n={r.b.n})",
                fmt_t(r.t_test),
                fmt_test_p(r.t_test),
                fmt_holm(r.t_test),
                fmt_d(r.cohens_d),
                fmt_u(r.mann_whitney),
                fmt_test_p(r.mann_whitney),
                fmt_holm(r.mann_whitney),
                fmt_test_p(r.shapiro_a),
                fmt_test_p(r.shapiro_b),
                fmt_f(r.f_test),
            ]
        )
    header = [
        "Body",
        "Comparison (a vs b)",
        "a: mean ± SD",
        "b: mean ± SD",
        "t (df)",
        "p-value",
        "p (Holm)",
        "Cohen's d",
        "Mann-Whitney U",
        "U p-value",
        "U p (Holm)",
        "Shapiro-Wilk p (a)",
        "Shapiro-Wilk p (b)",
        "F (df), p",
    ]
    return table(header, rows)


def _family_note(analysis: ConditionAnalysis) -> list[str]:
    """How many tests each Holm family holds (the "not enough data" ones are not in it)."""

    def count(tests: list[object]) -> int:
        return sum(not isinstance(t, NotEnoughData) for t in tests)

    per_t = count([c.result.t_test for c in analysis.per_body])
    per_u = count([c.result.mann_whitney for c in analysis.per_body])
    grp_t = count([g.result.t_test for g in analysis.grouped])
    grp_w = count([g.result.wilcoxon for g in analysis.grouped])
    return [
        f"Holm-Bonferroni families, each corrected on its own: per-body t-tests {per_t}, "
        f"per-body Mann-Whitney U {per_u}, grouped paired t-tests {grp_t}, grouped "
        f"Wilcoxon signed-rank {grp_w}.",
        "",
    ]


def _where(f: AssumptionFailure, named: Naming) -> str:
    if f.b is None:
        return f"{f.body}, {condition_label(f.a, named)}"
    pair = f"{condition_label(f.a, named)} vs {condition_label(f.b, named)}"
    return pair + ("" if f.body is None else f" in {f.body}")


ASSUMPTION_NAMES = {
    ("shapiro_wilk", "group"): "Shapiro-Wilk (normality of the group)",
    ("f_test", "pair"): "F-test (equal variances)",
    ("shapiro_wilk", "grouped"): "Shapiro-Wilk (normality of the paired differences)",
}
PREFER_NAMES = {"mann_whitney": "Mann-Whitney U", "wilcoxon": "Wilcoxon signed-rank"}


def _assumption_lines(failures: Sequence[AssumptionFailure], named: Naming) -> list[str]:
    lines = ["#### Assumption checks", ""]
    if not failures:
        return lines + [
            "No assumption check failed at p < 0.05 (checks with not enough data are not counted).",
            "",
        ]
    lines += [
        f"{len(failures)} assumption check(s) failed at p < 0.05: for these the rank "
        "test beside the t-test is the safer read.",
        "",
    ]
    rows = [
        [
            ASSUMPTION_NAMES.get((f.check, f.scope), f.check),
            _where(f, named),
            fmt_p(f.p),
            PREFER_NAMES.get(f.prefer, f.prefer),
        ]
        for f in failures
    ]
    return lines + table(["Check", "Where", "p-value", "Prefer"], rows)


def _tracking_section(tracking: TrackingErrorStats, named: Naming) -> list[str]:
    lines = ["## Tracking error", ""]
    if not tracking.groups:
        return lines + ["No tracking error recorded.", ""]
    lines += [
        "Per experiment: the mean tracking error over all its trials and over its last "
        f"{tracking.last_trials}; mean ± SD over the experiments of each group.",
        "",
    ]
    rows = [
        [
            g.body,
            condition_label(condition_of(g), named),
            g.experiments,
            fmt_summary(g.all_trials),
            fmt_summary(g.last_trials),
        ]
        for g in tracking.groups
    ]
    header = [
        "Body",
        "Condition",
        "Experiments",
        "All trials: mean ± SD",
        f"Last {tracking.last_trials} trials: mean ± SD",
    ]
    return lines + table(header, rows)


def _end_values_section(stats: EndValueStats, figures: Mapping[str, str]) -> list[str]:
    lines = ["## End values", ""]
    lines += _partial_note(stats.completeness, "end values")
    if stats.complete_only:
        lines += ["Only the experiments with all their trials are counted.", ""]
    _figure(lines, figures, "end_values", "End values")
    named = naming(_conditions(stats.groups))
    lines += ["### End value per body and condition (mean ± SD)", ""]
    lines += _group_table(stats.groups, named)
    lines += ["### Grouped comparison over bodies (thesis Table 4)", ""]
    lines += ["Paired t-test on the per-body means; mean ± SD over those bodies.", ""]
    lines += _grouped_table(stats.grouped, named)
    lines += ["### Per-body comparisons", ""]
    lines += [
        "Student's independent t-test (equal variances); Cohen's d with the pooled SD; "
        "the two-sided Mann-Whitney U test beside it.",
        "",
    ]
    lines += _per_body_table(stats.per_body, named)
    analysis = ConditionAnalysis(
        stats.groups, stats.per_body, stats.grouped, stats.assumption_failures
    )
    lines += _family_note(analysis)
    lines += _assumption_lines(stats.assumption_failures, named)
    if stats.tracking_error.groups:
        lines += _tracking_section(stats.tracking_error, named)
    return lines


def _delta_table(analysis: ConditionAnalysis, named: Naming) -> list[str]:
    conditions = _conditions(analysis.groups)
    pairs = list(combinations(conditions, 2))
    bodies = sorted({g.body for g in analysis.groups}, key=body_sort_key)
    index = {(g.body, *condition_of(g)): g for g in analysis.groups}
    by_pair = {(c.body, c.a, c.b): c for c in analysis.per_body}
    one_pair = len(pairs) == 1

    def pair_name(a: Condition, b: Condition) -> str:
        return "" if one_pair else f" ({condition_label(a, named)} vs {condition_label(b, named)})"

    header: list[object] = ["Body"] + [f"Δ {condition_label(c, named)}" for c in conditions]
    for a, b in pairs:
        name = pair_name(a, b)
        header += [f"p-value{name}", f"p (Holm){name}", f"d{name}"]
    rows = []
    for body in bodies:
        cells: list[object] = []
        for cond in conditions:
            g = index.get((body, *cond))
            cells.append("" if g is None else fmt_summary(g.summary))
        significant = False
        for a, b in pairs:
            comp = by_pair.get((body, a, b))
            if comp is None:
                cells += ["", "", ""]
                continue
            t = comp.result.t_test
            cells += [fmt_test_p(t), fmt_holm(t), fmt_d(comp.result.cohens_d)]
            significant |= bool(getattr(t, "stars", ""))
        rows.append([body + ("*" if significant else ""), *cells])
    grouped = {(g.a, g.b): g for g in analysis.grouped}
    row: list[object] = ["Grouped"]
    means = body_means({(g.body, *condition_of(g)): g for g in analysis.groups})
    for cond in conditions:
        side = summary(list(means.get(cond, {}).values()))
        row.append(fmt_summary(side))
    for a, b in pairs:
        g = grouped.get((a, b))
        if g is None:
            row += ["", "", ""]
        else:
            t = g.result.t_test
            row += [fmt_test_p(t), fmt_holm(t), fmt_d(g.result.cohens_d_pooled)]
    rows.append(row)
    return table(header, rows)


def _delta_lines(analysis: ConditionAnalysis, named: Naming, what: str, title: str) -> list[str]:
    lines = [f"### {title}", ""]
    if not analysis.groups:
        return lines + [f"No {what} to compare.", ""]
    lines += [
        f"Δ = noisy − original {what}. Per body: Student's independent t-test and "
        f"pooled-SD Cohen's d; Grouped: paired t-test on the per-body mean Δ (mean ± SD "
        "over the bodies of a pair) and the pooled-SD d of those means.",
        "",
    ]
    lines += _delta_table(analysis, named)
    lines += [f"#### Grouped comparison of Δ {what} over bodies", ""]
    lines += _grouped_table(analysis.grouped, named)
    lines += [f"#### Per-body comparisons of Δ {what}", ""]
    lines += _per_body_table(analysis.per_body, named)
    lines += _family_note(analysis)
    lines += _assumption_lines(analysis.assumption_failures, named)
    return lines


def _retest_section(retest: RetestAnalysis, figures: Mapping[str, str]) -> list[str]:
    lines = ["## Noise retest", ""]
    _figure(lines, figures, "retest", "Noise retest")
    if not retest.experiments:
        return lines + ["No retest data.", ""]
    noise = noise_text(retest.sigma, retest.repeats)
    lines += [
        f"{noise[0].upper()}{noise[1:]} per experiment (the repeats of an experiment, each "
        "a fresh noise stream, are averaged into one value).",
        "",
    ]
    named = naming(_conditions(retest.groups))
    fitness = ConditionAnalysis(
        retest.groups, retest.per_body, retest.grouped, retest.assumption_failures
    )
    lines += ["A negative Δ fitness means the fitness fell under noise.", ""]
    lines += _delta_lines(fitness, named, "fitness", "Delta fitness per body (thesis Table 5)")
    lines += _delta_lines(retest.delta_d_dir, named, "D_dir", "Delta D_dir per body")
    lines += ["### Metrics without and with noise (mean ± SD)", ""]
    lines += ["Relative Δ: each experiment's Δ / original (none where the original is 0).", ""]
    rows = [
        [
            m.body,
            condition_label(condition_of(m), named),
            m.metric,
            m.original.n,
            fmt_summary(m.original),
            fmt_summary(m.noisy),
            fmt_summary(m.delta),
            fmt_summary(m.relative_delta),
        ]
        for m in retest.metrics
    ]
    header = ["Body", "Condition", "Metric", "n", "Original", "Noisy", "Δ", "Relative Δ"]
    lines += table(header, rows)
    return lines


NOTES = [
    "## Definitions",
    "",
    "- End value: the best fitness of an experiment over all its trials.",
    "- Independent t-test: Student's, equal variances, df = n_a + n_b − 2; "
    "Cohen's d = (mean_a − mean_b) / pooled SD.",
    "- Paired t-test over bodies: df = bodies − 1. Cohen's d (pooled SD), the thesis' "
    "grouped d: (mean_a − mean_b) / pooled population SD (ddof 0, as the thesis) of "
    "the two samples of per-body means; "
    "Cohen's d_z: mean of the differences / SD of the differences.",
    "- Rank tests (two-sided): Mann-Whitney U beside each per-body t-test, Wilcoxon "
    "signed-rank beside each grouped paired t-test.",
    "- p (Holm): Holm-Bonferroni step-down adjustment within a family (all per-body tests "
    "of one kind in one table, or all grouped tests of one kind); stars as for p.",
    "- F-test: F = var_a / var_b, two-sided p. Shapiro-Wilk needs n ≥ 3. An assumption "
    "check fails at p < 0.05.",
    "- d keeps its sign: positive where a (the first of a pair) is the larger.",
    '- Stars: * p < 0.05, ** p < 0.01. "not enough data": a group with n < 2 or zero variance.',
    "",
]


def report_markdown(
    stats: EndValueStats | None = None,
    retest: RetestAnalysis | None = None,
    figures: Mapping[str, str] | None = None,
    *,
    curves: CurvesResult | None = None,
    title: str = "Grid analysis",
) -> str:
    """The report as Markdown; ``figures`` maps a figure name ("curves", "end_values",
    "retest", or any other, listed at the end) to the relative path or URL to embed."""
    figures = dict(figures or {})
    lines = [f"# {title}", ""]
    sections = (
        ("curves", "Learning curves", curves, _curves_section),
        ("end_values", "End values", stats, _end_values_section),
        ("retest", "Noise retest", retest, _retest_section),
    )
    for name, heading, result, section in sections:
        if result is not None:
            lines += section(result, figures)
        elif name in figures:
            lines += [f"## {heading}", ""]
            _figure(lines, figures, name, heading)
    others = [k for k in figures if k not in {name for name, *_ in sections}]
    if others:
        lines += ["## Other figures", ""]
        for name in others:
            _figure(lines, figures, name, name)
    lines += NOTES
    return "\n".join(lines)


def report_html(
    stats: EndValueStats | None = None,
    retest: RetestAnalysis | None = None,
    figures: Mapping[str, str] | None = None,
    *,
    curves: CurvesResult | None = None,
    title: str = "Grid analysis",
) -> str:
    """The same report as a standalone HTML page."""
    body = markdown_to_html(report_markdown(stats, retest, figures, curves=curves, title=title))
    return (
        '<!DOCTYPE html>\n<html>\n<head>\n<meta charset="utf-8">\n'
        f"<title>{html.escape(title)}</title>\n"
        "<style>table{border-collapse:collapse}td,th{border:1px solid #999;"
        "padding:2px 6px}img{max-width:100%}</style>\n"
        f"</head>\n<body>\n{body}</body>\n</html>\n"
    )


_IMAGE = re.compile(r"^!\[(?P<alt>[^\]]*)\]\((?P<src>[^)]*)\)$")
_HEADING = re.compile(r"^(?P<hashes>#{1,6}) (?P<text>.*)$")


def _split_row(line: str) -> list[str]:
    inner = line.strip()[1:-1]
    cells = re.split(r"(?<!\\)\|", inner)
    return [c.strip().replace("\\|", "|") for c in cells]


def markdown_to_html(markdown: str) -> str:
    """Convert the Markdown subset this report writes: headings, paragraphs, block
    quotes, "- " lists, pipe tables and images on a line of their own. Text is escaped."""
    out: list[str] = []
    lines = markdown.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        if not line.strip():
            i += 1
        elif m := _HEADING.match(line):
            level = len(m["hashes"])
            out.append(f"<h{level}>{html.escape(m['text'])}</h{level}>")
            i += 1
        elif m := _IMAGE.match(line.strip()):
            src, alt = html.escape(m["src"], quote=True), html.escape(m["alt"], quote=True)
            out.append(f'<p><img src="{src}" alt="{alt}"></p>')
            i += 1
        elif line.startswith("|"):
            block = []
            while i < len(lines) and lines[i].startswith("|"):
                block.append(lines[i])
                i += 1
            out.append("<table>")
            head = _split_row(block[0])
            out.append("<tr>" + "".join(f"<th>{html.escape(c)}</th>" for c in head) + "</tr>")
            for row in block[2:]:
                cells = _split_row(row)
                out.append("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in cells) + "</tr>")
            out.append("</table>")
        elif line.startswith("- "):
            out.append("<ul>")
            while i < len(lines) and lines[i].startswith("- "):
                out.append(f"<li>{html.escape(lines[i][2:])}</li>")
                i += 1
            out.append("</ul>")
        elif line.startswith("> "):
            quote = []
            while i < len(lines) and lines[i].startswith("> "):
                quote.append(lines[i][2:])
                i += 1
            out.append(f"<blockquote><p>{html.escape(' '.join(quote))}</p></blockquote>")
        else:
            para = [line]
            i += 1
            special = ("|", "#", "- ", "> ", "![")
            while i < len(lines) and lines[i].strip() and not lines[i].startswith(special):
                para.append(lines[i])
                i += 1
            out.append(f"<p>{html.escape(' '.join(para))}</p>")
    return "\n".join(out) + "\n"
