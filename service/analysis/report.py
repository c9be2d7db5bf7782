"""A Markdown (and HTML) report with the thesis' tables and the figures embedded.

Table 4 (grouped comparison of end values, paired over bodies) keeps the thesis'
shape: one column per pair of conditions, rows for each side's mean +- SD, t, p and
Cohen's d. Table 5 (delta fitness under noise) has one row per body, a column per
condition with its mean delta +- SD, p and d per pair, and a "Grouped" row from the
paired test over bodies. The HTML is converted from the Markdown by the small
converter below (only the constructs this report writes), so no dependency is added.
"""

from __future__ import annotations

import html
import re
from collections.abc import Mapping, Sequence
from itertools import combinations

from .comparisons import BodyComparison, GroupedComparison, GroupValues, body_means
from .curves import CurvesResult
from .endvalues import EndValueStats
from .labels import condition_label, several_learners
from .retest import RetestAnalysis
from .rows import Completeness, Condition, body_sort_key, condition_sort_key
from .stattests import (
    EffectSize,
    FTest,
    NotEnoughData,
    ShapiroWilk,
    Summary,
    TTest,
    stars,
    summary,
)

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


def fmt_test_p(test: TTest | FTest | ShapiroWilk | NotEnoughData) -> str:
    return NA if isinstance(test, NotEnoughData) else fmt_p(test.p)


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
    named = several_learners((c.controller, c.learner) for c in curves.curves)
    pct = f"{100 * curves.confidence:g}%"
    rows = []
    for c in curves.curves:
        if not c.trials:
            continue
        band = NA if c.lower[-1] is None else f"{fmt_num(c.lower[-1])} to {fmt_num(c.upper[-1])}"
        rows.append(
            [
                c.body,
                condition_label((c.controller, c.learner), named),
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
    return sorted({(g.controller, g.learner) for g in groups}, key=condition_sort_key)


def _group_table(groups: Sequence[GroupValues], named: bool) -> list[str]:
    conditions = _conditions(groups)
    bodies = sorted({g.body for g in groups}, key=body_sort_key)
    index = {(g.body, g.controller, g.learner): g for g in groups}
    rows = []
    for body in bodies:
        row: list[object] = [body]
        for cond in conditions:
            g = index.get((body, *cond))
            row.append("" if g is None else f"{fmt_summary(g.summary)} (n={g.summary.n})")
        rows.append(row)
    return table(["Body", *(condition_label(c, named) for c in conditions)], rows)


def _grouped_table(grouped: Sequence[GroupedComparison], named: bool) -> list[str]:
    if not grouped:
        return ["No pair of conditions to compare.", ""]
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
        ["Cohen's d"] + [fmt_d(g.result.cohens_d) for g in grouped],
    ]
    return table(header, rows)


def _per_body_table(per_body: Sequence[BodyComparison], named: bool) -> list[str]:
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
                fmt_d(r.cohens_d),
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
        "Cohen's d",
        "Shapiro-Wilk p (a)",
        "Shapiro-Wilk p (b)",
        "F (df), p",
    ]
    return table(header, rows)


def _end_values_section(stats: EndValueStats, figures: Mapping[str, str]) -> list[str]:
    lines = ["## End values", ""]
    lines += _partial_note(stats.completeness, "end values")
    if stats.complete_only:
        lines += ["Only the experiments with all their trials are counted.", ""]
    _figure(lines, figures, "end_values", "End values")
    named = several_learners(_conditions(stats.groups))
    lines += ["### End value per body and condition (mean ± SD)", ""]
    lines += _group_table(stats.groups, named)
    lines += ["### Grouped comparison over bodies (thesis Table 4)", ""]
    lines += ["Paired t-test on the per-body means; mean ± SD over those bodies.", ""]
    lines += _grouped_table(stats.grouped, named)
    lines += ["### Per-body comparisons", ""]
    lines += ["Student's independent t-test (equal variances); Cohen's d with the pooled SD.", ""]
    lines += _per_body_table(stats.per_body, named)
    return lines


def _delta_table(retest: RetestAnalysis, named: bool) -> list[str]:
    conditions = _conditions(retest.groups)
    pairs = list(combinations(conditions, 2))
    bodies = sorted({g.body for g in retest.groups}, key=body_sort_key)
    index = {(g.body, g.controller, g.learner): g for g in retest.groups}
    by_pair = {(c.body, c.a, c.b): c for c in retest.per_body}
    one_pair = len(pairs) == 1

    def pair_name(a: Condition, b: Condition) -> str:
        return "" if one_pair else f" ({condition_label(a, named)} vs {condition_label(b, named)})"

    header: list[object] = ["Body"] + [f"Δ {condition_label(c, named)}" for c in conditions]
    for a, b in pairs:
        header += [f"p-value{pair_name(a, b)}", f"d{pair_name(a, b)}"]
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
                cells += ["", ""]
                continue
            cells += [fmt_test_p(comp.result.t_test), fmt_d(comp.result.cohens_d)]
            significant |= bool(getattr(comp.result.t_test, "stars", ""))
        rows.append([body + ("*" if significant else ""), *cells])
    grouped = {(g.a, g.b): g for g in retest.grouped}
    row: list[object] = ["Grouped"]
    means = body_means({(g.body, g.controller, g.learner): g for g in retest.groups})
    for cond in conditions:
        side = summary(list(means.get(cond, {}).values()))
        row.append(fmt_summary(side))
    for a, b in pairs:
        g = grouped.get((a, b))
        row += ["", ""] if g is None else [fmt_test_p(g.result.t_test), fmt_d(g.result.cohens_d)]
    rows.append(row)
    return table(header, rows)


def _retest_section(retest: RetestAnalysis, figures: Mapping[str, str]) -> list[str]:
    lines = ["## Noise retest", ""]
    _figure(lines, figures, "retest", "Noise retest")
    if not retest.experiments:
        return lines + ["No retest data.", ""]
    named = several_learners(_conditions(retest.groups))
    lines += ["### Delta fitness per body (thesis Table 5)", ""]
    lines += [
        "Δ = noisy − original: a negative Δ means the fitness fell under noise. Per body: "
        "Student's independent t-test and pooled-SD Cohen's d; Grouped: paired t-test on "
        "the per-body mean Δ (mean ± SD over the bodies of a pair) and paired d.",
        "",
    ]
    lines += _delta_table(retest, named)
    lines += ["### Metrics without and with noise (mean ± SD)", ""]
    rows = [
        [
            m.body,
            condition_label((m.controller, m.learner), named),
            m.metric,
            m.original.n,
            fmt_summary(m.original),
            fmt_summary(m.noisy),
            fmt_summary(m.delta),
        ]
        for m in retest.metrics
    ]
    lines += table(["Body", "Condition", "Metric", "n", "Original", "Noisy", "Δ"], rows)
    return lines


NOTES = [
    "## Definitions",
    "",
    "- End value: the best fitness of an experiment over all its trials.",
    "- Independent t-test: Student's, equal variances, df = n_a + n_b − 2; "
    "Cohen's d = (mean_a − mean_b) / pooled SD.",
    "- Paired t-test over bodies: df = bodies − 1; paired d = mean of the differences / "
    "SD of the differences.",
    "- F-test: F = var_a / var_b, two-sided p. Shapiro-Wilk needs n ≥ 3.",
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
