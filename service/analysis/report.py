"""A Markdown (and HTML) report with the thesis' tables and the figures embedded.

It opens with the grid's settings (bodies, conditions and their options, servo, runs,
trials, seed, n_init, the retest's sigma and repeats) and the provenance its experiments
recorded (commit, package versions, MJCF hashes), handed in as plain data
(:class:`ReportSettings`), so that a report read on its own says what it is of. Every
number goes through :func:`service.analysis.numbers.format_number`.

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

import base64
import html
import json
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from itertools import combinations
from typing import Any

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
from .labels import Naming, condition_label, controller_label, naming, noise_text
from .numbers import DASH, format_number, format_p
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


def fmt_summary(s: Summary) -> str:
    """ "mean ± SD" (the SD as "–" below two values)."""
    if s.mean is None:
        return DASH
    return f"{format_number(s.mean)} ± {format_number(s.std)}"


def fmt_p(p: float | None) -> str:
    """p with its stars; below 0.001 written "< 0.001"."""
    if p is None:
        return NA
    return format_p(p) + stars(p)


def fmt_t(test: TTest | NotEnoughData) -> str:
    if isinstance(test, NotEnoughData):
        return NA
    return f"{format_number(test.t)} ({format_number(test.df)})"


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
    return NA if isinstance(test, NotEnoughData) else format_number(test.u)


def fmt_d(effect: EffectSize | NotEnoughData) -> str:
    return NA if isinstance(effect, NotEnoughData) else format_number(effect.d)


def fmt_f(test: FTest | NotEnoughData) -> str:
    if isinstance(test, NotEnoughData):
        return NA
    dfs = f"{format_number(test.df1)}, {format_number(test.df2)}"
    return f"{format_number(test.f)} ({dfs}), p {fmt_p(test.p)}"


def _cell(text: object) -> str:
    if isinstance(text, int | float) and not isinstance(text, bool):
        text = format_number(text)
    return str(text).replace("|", "\\|").replace("\n", " ")


#: One number as format_number writes it ("< 0.001" and "–" too).
_NUMBER = re.compile(r"< 0\.001|[-+]?(?:\d+(?:\.\d+)?(?:e[-+]\d+)?|∞)|–")
#: What may stand between the numbers of a numeric cell: "0.5 ± 0.1 (n=5)", "2.1 (8)",
#: "0.3 (4, 4), p 0.02*", "0.1 to 0.9", stars.
_BETWEEN = re.compile(r"^(?:[\s±(),*=]|\bn\b|\bp\b|\bto\b)*$")
#: Cells that neither make nor break a numeric column.
_NEUTRAL = {"", NA, "n/a"}


def _numeric_cell(cell: str) -> bool:
    """A cell made of numbers and their separators only (not a hash, version or name)."""
    return _NUMBER.match(cell) is not None and bool(_BETWEEN.match(_NUMBER.sub(" ", cell)))


def _numeric_column(cells: Sequence[str]) -> bool:
    shown = [c for c in cells if c not in _NEUTRAL]
    return bool(shown) and all(_numeric_cell(c) for c in shown)


def table(header: Sequence[object], rows: Sequence[Sequence[object]]) -> list[str]:
    """A Markdown pipe table; a column whose every cell is a number (the first column,
    the row's label, never) is right-aligned (``---:``)."""
    cells = [[_cell(c) for c in row] for row in rows]
    align = ["---"] + [
        "---:" if _numeric_column([r[i] for r in cells if i < len(r)]) else "---"
        for i in range(1, len(header))
    ]
    lines = ["| " + " | ".join(_cell(h) for h in header) + " |"]
    lines.append("|" + "|".join(align[: len(header)]) + "|")
    lines += ["| " + " | ".join(row) + " |" for row in cells]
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
        band = (NA if c.lower[-1] is None
                else f"{format_number(c.lower[-1])} to {format_number(c.upper[-1])}")
        rows.append(
            [
                c.body,
                condition_label(condition_of(c), named),
                c.trials[-1],
                c.runs[-1],
                format_number(c.mean[-1]),
                band,
            ]
        )
    kind = "best-so-far fitness" if curves.kind == "best" else "fitness"
    lines += [f"Mean {kind} at the last trial reached, with its {pct} t-band over runs.", ""]
    lines += table(["Body", "Condition", "Last trial", "Runs", "Mean", f"{pct} band"], rows)
    lines += _unstable_lines(curves)
    return lines


def _unstable_lines(curves: CurvesResult) -> list[str]:
    """Where MuJoCo warned about a trial's physics: how many trials, in which curves."""
    if not curves.unstable_trials:
        return []
    named = naming(condition_of(c) for c in curves.curves)
    where = [
        f"{c.body}, {condition_label(condition_of(c), named)}: {sum(c.unstable)}"
        for c in curves.curves if c.unstable and sum(c.unstable)
    ]
    n = curves.unstable_trials
    return [
        f"> Unstable physics: {n} trial{'' if n == 1 else 's'} had MuJoCo warnings "
        "(NaN, Inf or huge accelerations; the simulation reset mid-trial). Their fitness "
        "is kept in the curves and the end values and flagged in the trials export "
        f"(`unstable` > 0). Per curve: {'; '.join(where)}.",
        "",
    ]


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


# ------------------------------------------------------------------ settings, provenance

Recorded = Mapping[str | None, int]
"""The distinct values one record took over a grid's experiments, each with how many
experiments recorded it; the key None counts the experiments that recorded none."""


@dataclass(frozen=True)
class VariantSettings:
    """One variant: its overrides as the grid gave them, and the settings its
    experiments ran with (the overrides applied over the grid's)."""

    name: str
    overrides: Mapping[str, Any]
    controller_options: Mapping[str, Any]
    learner_options: Mapping[str, Any]
    servo: str
    servo_options: Mapping[str, Any]
    target_direction: float


@dataclass(frozen=True)
class MjcfRecord:
    """The MJCF sha256 of one body (``variant`` None: the same in each variant; else of
    that variant, when the variants' servos make different models)."""

    body: str
    variant: str | None
    sha256: Recorded
    experiments: int


@dataclass(frozen=True)
class ProvenanceSummary:
    """What a grid's experiments recorded: the service at their creation (commit,
    versions, Python, MJCF hash) and the workers that ran them (versions, Python, the
    MJCF hash they built). ``versions`` maps a package to (service, workers)."""

    experiments: int
    commit: Recorded
    versions: Mapping[str, tuple[Recorded, Recorded]]
    python: tuple[Recorded, Recorded]
    mjcf: Sequence[MjcfRecord]


@dataclass(frozen=True)
class ReportSettings:
    """A grid's settings as the report opens with them: plain data (built from the
    database by ``service.report_settings``), so this module never reads one.

    ``n_init``: ``(learner, variant, n_init)`` for each learner that draws an initial
    Latin hypercube (variant "" where the grid has none); ``retest_sigma`` None: no
    retest yet."""

    name: str
    seed: int
    bodies: Sequence[str]
    controllers: Sequence[str]
    learners: Sequence[str]
    runs: int
    trials: int
    trial_seconds: float
    target_direction: float
    servo: str
    servo_options: Mapping[str, Any] = field(default_factory=dict)
    controller_options: Mapping[str, Any] = field(default_factory=dict)
    learner_options: Mapping[str, Any] = field(default_factory=dict)
    variants: Sequence[VariantSettings] = ()
    n_init: Sequence[tuple[str, str, int]] = ()
    warnings: Sequence[str] = ()
    retest_sigma: float | None = None
    retest_repeats: int = 0
    retest_sigmas: Sequence[float] = ()
    provenance: ProvenanceSummary | None = None


def _setting(value: Any) -> str:
    """A setting as given (exact: settings are inputs, not measurements)."""
    if isinstance(value, str):
        return value
    if isinstance(value, float) and value.is_integer():
        return str(int(value))
    return json.dumps(value, sort_keys=True)


def _options(options: Mapping[str, Any]) -> str:
    if not options:
        return "none (the defaults)"
    return ", ".join(f"{k}={_setting(v)}" for k, v in sorted(options.items()))


def _many(n: int, word: str) -> str:
    return f"{n} {word}" if n == 1 else f"{n} {word}s"


def _n_init_text(entries: Sequence[tuple[str, str, int]], variant: str | None = None) -> str:
    shown = [(lrn, n) for lrn, v, n in entries if variant is None or v == variant]
    if not shown:
        return "none (no learner draws an initial Latin hypercube)"
    distinct = dict.fromkeys(shown)
    return ", ".join(f"{lrn} {n}" for lrn, n in distinct)


def _n_init_varies(s: ReportSettings) -> bool:
    per_learner: dict[str, set[int]] = {}
    for lrn, _, n in s.n_init:
        per_learner.setdefault(lrn, set()).add(n)
    return any(len(v) > 1 for v in per_learner.values())


def _retest_text(s: ReportSettings) -> str:
    if s.retest_sigma is None:
        return "no retest yet"
    text = noise_text(s.retest_sigma, s.retest_repeats)
    others = [f"{v:g}" for v in s.retest_sigmas]
    if len(others) > 1:
        text += f" (stored sigmas: {', '.join(others)}; this report shows {s.retest_sigma:g})"
    return text


def _settings_section(s: ReportSettings) -> list[str]:
    variants = [v.name for v in s.variants]
    axes = [_many(len(s.controllers), "controller"), _many(len(s.learners), "learner")]
    if variants:
        axes.append(_many(len(variants), "variant"))
    n_conditions = len(s.controllers) * len(s.learners) * max(len(variants), 1)
    controllers = ", ".join(
        c if controller_label(c) == c else f"{controller_label(c)} ({c})" for c in s.controllers
    )
    n_init = (
        "per variant, below" if s.variants and _n_init_varies(s) else _n_init_text(s.n_init)
    )
    rows = [
        ["Bodies", ", ".join(s.bodies)],
        ["Controllers", controllers],
        ["Learners", ", ".join(s.learners)],
        ["Variants", ", ".join(variants) if variants else "none"],
        ["Conditions", f"{' × '.join(axes)} = {n_conditions} (controller, learner, variant)"],
        ["Controller options", _options(s.controller_options)],
        ["Learner options", _options(s.learner_options)],
        ["n_init (initial Latin-hypercube samples)", n_init],
        ["Servo", s.servo],
        ["Servo options", _options(s.servo_options)],
        ["Runs", f"{s.runs} per body and condition"],
        ["Trials", f"{s.trials} per experiment"],
        ["Trial length", f"{_setting(s.trial_seconds)} s"],
        ["Seed", f"{s.seed} (an experiment's seed derives from it, its body and its run)"],
        ["Target direction", f"{_setting(s.target_direction)} rad from the initial heading"],
        ["Noise retest", _retest_text(s)],
    ]
    lines = ["## Settings", ""]
    lines += table(["Setting", "Value"], rows)
    for warning in s.warnings:
        lines += [f"> Budget warning: {warning}", ""]
    if s.variants:
        lines += _variants_table(s)
    return lines


def _variants_table(s: ReportSettings) -> list[str]:
    lines = [
        "### Variants",
        "",
        "Each variant's overrides, and the settings its experiments ran with: controller, "
        "learner and servo options merged key by key over the grid's; servo and target "
        "direction replace the grid's.",
        "",
    ]
    rows = [
        [
            v.name,
            _options(v.overrides) if v.overrides else "none (the grid's settings)",
            _options(v.controller_options),
            _options(v.learner_options),
            v.servo,
            _options(v.servo_options),
            f"{_setting(v.target_direction)} rad",
            _n_init_text(s.n_init, v.name),
        ]
        for v in s.variants
    ]
    header = ["Variant", "Overrides", "Controller options", "Learner options", "Servo",
              "Servo options", "Target direction", "n_init"]
    return lines + table(header, rows)


def _recorded(values: Recorded, total: int) -> str:
    """One record's distinct values; their counts when they differ between experiments,
    and how many experiments recorded none."""
    missing = values.get(None, 0)
    shown = sorted(((v, n) for v, n in values.items() if v is not None),
                   key=lambda kv: (-kv[1], kv[0]))
    if not shown:
        return "not recorded"
    if len(shown) == 1:
        text = shown[0][0]
    else:
        text = "differs between experiments: " + ", ".join(
            f"{v} ({n} of {total})" for v, n in shown
        )
    if missing:
        text += f" ({missing} of {total} experiments recorded none)"
    return text


def _provenance_section(p: ProvenanceSummary) -> list[str]:
    lines = [
        "## Provenance",
        "",
        f"As recorded by the grid's {_many(p.experiments, 'experiment')}: by the service "
        "when it created them, and by the workers that ran them (an experiment not run yet "
        "has no worker record). A value that differs between experiments is listed with "
        "its count.",
        "",
    ]
    service_py, worker_py = p.python
    rows = [
        ["Code commit", _recorded(p.commit, p.experiments)],
        ["Python (service)", _recorded(service_py, p.experiments)],
        ["Python (workers)", _recorded(worker_py, p.experiments)],
    ]
    lines += table(["Record", "Value"], rows)
    lines += ["### Package versions", ""]
    rows = [
        [pkg, _recorded(service, p.experiments), _recorded(worker, p.experiments)]
        for pkg, (service, worker) in p.versions.items()
    ]
    lines += table(["Package", "Service", "Workers"], rows)
    lines += [
        "### MJCF sha256 per body",
        "",
        "The hash of the simulated model (the body with its servo), as the service computed "
        "it and as the workers built it; per variant where the variants' servos differ.",
        "",
    ]
    if all(m.variant is None for m in p.mjcf):
        rows = [[m.body, _recorded(m.sha256, m.experiments)] for m in p.mjcf]
        return lines + table(["Body", "MJCF sha256"], rows)
    rows = [
        [m.body, "every variant" if m.variant is None else (m.variant or "no variant"),
         _recorded(m.sha256, m.experiments)]
        for m in p.mjcf
    ]
    return lines + table(["Body", "Variant", "MJCF sha256"], rows)


def png_data_uri(png: bytes) -> str:
    """A PNG as a ``data:`` URI, for a report that carries its figures."""
    return "data:image/png;base64," + base64.b64encode(png).decode("ascii")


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
    "- Numbers: 3 significant digits, in fixed notation from 0.001 to below 10000 (0.00413, "
    "4.13, 4130), else as 4.13e-05 or 1.23e+05; whole numbers in full; halves round away "
    'from zero; "–": no value (an SD of one value); p below 0.001 as "< 0.001". Settings '
    "are shown exactly as given.",
    "",
]


def report_markdown(
    stats: EndValueStats | None = None,
    retest: RetestAnalysis | None = None,
    figures: Mapping[str, str] | None = None,
    *,
    curves: CurvesResult | None = None,
    title: str = "Grid analysis",
    settings: ReportSettings | None = None,
) -> str:
    """The report as Markdown: the grid's settings and provenance first (when given),
    then the curves, the end values and the retest. ``figures`` maps a figure name
    ("curves", "end_values", "retest", or any other, listed at the end) to the image to
    show: a path relative to the report, or a ``data:`` URI (:func:`png_data_uri`)."""
    figures = dict(figures or {})
    lines = [f"# {title}", ""]
    if settings is not None:
        lines += _settings_section(settings)
        if settings.provenance is not None:
            lines += _provenance_section(settings.provenance)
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


STYLESHEET = """\
body{font:15px/1.45 system-ui,-apple-system,"Segoe UI",Roboto,"Helvetica Neue",Arial,
sans-serif;color:#1d1d1f;background:#fff;max-width:72rem;margin:2rem auto;padding:0 1.25rem}
h1,h2,h3,h4{line-height:1.25;margin:1.6em 0 .5em}
h1{font-size:1.7em;margin-top:0}
h2{font-size:1.35em;border-bottom:1px solid #d0d0d5;padding-bottom:.2em}
h3{font-size:1.12em}
h4{font-size:1em}
table{border-collapse:collapse;margin:.4em 0 1.2em;font-size:.88em;display:block;
max-width:100%;overflow-x:auto}
th,td{border:1px solid #c4c4cc;padding:.25em .6em;vertical-align:top;text-align:left}
th{background:#ececf1;font-weight:600}
tbody tr:nth-child(even){background:#f6f6f9}
td.num,th.num{text-align:right;font-variant-numeric:tabular-nums;white-space:nowrap}
img{display:block;max-width:100%;height:auto;margin:.5em 0}
blockquote{margin:.8em 0;padding:.4em .9em;border-left:4px solid #e0a800;background:#fff8e1}
blockquote p{margin:0}
li{margin:.2em 0}
"""
"""The report's one stylesheet, inlined in its <style>: system fonts only, nothing to
fetch. Tables: borders, zebra rows, numeric columns right-aligned; images scaled to
the page."""


def report_html(
    stats: EndValueStats | None = None,
    retest: RetestAnalysis | None = None,
    figures: Mapping[str, str] | None = None,
    *,
    curves: CurvesResult | None = None,
    title: str = "Grid analysis",
    settings: ReportSettings | None = None,
) -> str:
    """The same report as a standalone HTML page with its stylesheet inlined; with the
    figures as ``data:`` URIs it is one self-contained file."""
    markdown = report_markdown(stats, retest, figures, curves=curves, title=title,
                               settings=settings)
    return (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        '<meta name="viewport" content="width=device-width, initial-scale=1">\n'
        f"<title>{html.escape(title)}</title>\n"
        f"<style>\n{STYLESHEET}</style>\n"
        f"</head>\n<body>\n{markdown_to_html(markdown)}</body>\n</html>\n"
    )


_IMAGE = re.compile(r"^!\[(?P<alt>[^\]]*)\]\((?P<src>[^)]*)\)$")
_HEADING = re.compile(r"^(?P<hashes>#{1,6}) (?P<text>.*)$")


def _split_row(line: str) -> list[str]:
    inner = line.strip()[1:-1]
    cells = re.split(r"(?<!\\)\|", inner)
    return [c.strip().replace("\\|", "|") for c in cells]


def _html_row(tag: str, cells: Sequence[str], right: Sequence[bool]) -> str:
    """One table row; the cells of a right-aligned (``---:``) column get class "num"."""
    out = []
    for k, text in enumerate(cells):
        css = ' class="num"' if k < len(right) and right[k] else ""
        out.append(f"<{tag}{css}>{html.escape(text)}</{tag}>")
    return "<tr>" + "".join(out) + "</tr>"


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
            head = _split_row(block[0])
            right = [c.endswith(":") for c in _split_row(block[1])] if len(block) > 1 else []
            out.append("<table>")
            out.append("<thead>" + _html_row("th", head, right) + "</thead>")
            out.append("<tbody>")
            for row in block[2:]:
                out.append(_html_row("td", _split_row(row), right))
            out.append("</tbody>")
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
