"""Compare one value per experiment between conditions: per body, then paired over bodies.

Shared by the end-value statistics and the retest (delta fitness): the thesis runs the
same two-level analysis on both. Within a body every pair of conditions
(controller, learner, variant) is compared with independent tests on the per-experiment values;
across bodies every pair is compared with a paired t-test on the per-body means,
using the bodies that have both conditions. The per-body tests of one analysis form one
Holm family, the grouped tests another (each test kind on its own), and the failed
assumption checks are listed so a reader knows where the rank tests are the safer read.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from itertools import combinations
from typing import Any

import numpy as np
import pandas as pd

from .jsonsafe import fields_dict, json_safe
from .rows import (
    GROUP_COLUMNS,
    Condition,
    GroupKey,
    body_sort_key,
    condition_dict,
    condition_of,
    condition_sort_key,
    group_sort_key,
)
from .stattests import (
    Comparison,
    NotEnoughData,
    PairedComparison,
    Summary,
    compare_independent,
    compare_paired,
    summary,
    with_holm,
)

ASSUMPTION_ALPHA = 0.05


@dataclass(frozen=True)
class GroupValues:
    """The per-experiment values of one (body, controller, learner, variant) group."""

    body: str
    controller: str
    learner: str
    variant: str | None
    summary: Summary
    experiment_ids: list[Any]
    values: list[float]

    def to_dict(self) -> dict[str, Any]:
        out = {"body": self.body, **condition_dict(condition_of(self))}
        return {
            **out,
            **self.summary.to_dict(),
            **json_safe({"experiment_ids": self.experiment_ids, "values": self.values}),
        }


@dataclass(frozen=True)
class BodyComparison:
    """Conditions a and b compared within one body (independent samples)."""

    body: str
    a: Condition
    b: Condition
    result: Comparison

    def to_dict(self) -> dict[str, Any]:
        res = self.result.to_dict()
        return {
            "body": self.body,
            "a": {**condition_dict(self.a), **res.pop("a")},
            "b": {**condition_dict(self.b), **res.pop("b")},
            **res,
        }


@dataclass(frozen=True)
class GroupedComparison:
    """Conditions a and b compared over bodies (paired on the per-body means)."""

    a: Condition
    b: Condition
    bodies: list[str]
    result: PairedComparison

    def to_dict(self) -> dict[str, Any]:
        res = self.result.to_dict()
        return {
            "a": {**condition_dict(self.a), **res.pop("a")},
            "b": {**condition_dict(self.b), **res.pop("b")},
            "bodies": list(self.bodies),
            **res,
        }


@dataclass(frozen=True)
class AssumptionFailure:
    """An assumption check with p < 0.05: where the t-test's premise is doubtful.

    ``scope`` is "group" (Shapiro-Wilk of one group; ``b`` is None), "pair" (F-test of
    a pair within a body) or "grouped" (Shapiro-Wilk of the paired differences over
    bodies; ``body`` is None). ``prefer`` names the rank test to read instead.
    """

    check: str
    scope: str
    body: str | None
    a: Condition
    b: Condition | None
    p: float
    prefer: str

    def to_dict(self) -> dict[str, Any]:
        def cond(c: Condition | None) -> dict[str, Any] | None:
            return None if c is None else condition_dict(c)

        return {
            "check": self.check,
            "scope": self.scope,
            "body": self.body,
            "a": cond(self.a),
            "b": cond(self.b),
            **json_safe({"p": self.p, "alpha": ASSUMPTION_ALPHA}),
            "prefer": self.prefer,
        }


@dataclass(frozen=True)
class ConditionAnalysis:
    """Groups, per-body comparisons and grouped (over bodies) comparisons of one value."""

    groups: list[GroupValues]
    per_body: list[BodyComparison]
    grouped: list[GroupedComparison]
    assumption_failures: list[AssumptionFailure]

    def to_dict(self) -> dict[str, Any]:
        return fields_dict(self)


def group_values(frame: pd.DataFrame, column: str) -> dict[GroupKey, GroupValues]:
    """Collect ``column`` per (body, controller, learner, variant), keyed in the thesis' order;
    experiments without a finite value (a retest without D_dir, say) are left out."""
    out: dict[GroupKey, GroupValues] = {}
    values = pd.to_numeric(frame[column], errors="coerce").to_numpy(dtype=float)
    frame = frame[np.isfinite(values)]
    for key, part in frame.groupby(GROUP_COLUMNS, sort=False):
        values = part[column].to_numpy(dtype=float)
        out[key] = GroupValues(
            body=key[0],
            controller=key[1],
            learner=key[2],
            variant=key[3] or None,
            summary=summary(values),
            experiment_ids=part["experiment_id"].tolist(),
            values=values.tolist(),
        )
    return dict(sorted(out.items(), key=lambda kv: group_sort_key(kv[0])))


def per_body_comparisons(groups: Mapping[GroupKey, GroupValues]) -> list[BodyComparison]:
    """Every pair of conditions within each body (in the thesis' order)."""
    by_body: dict[str, list[GroupKey]] = {}
    for key in groups:
        by_body.setdefault(key[0], []).append(key)
    out = []
    for body in sorted(by_body, key=body_sort_key):
        keys = sorted(by_body[body], key=group_sort_key)
        for ka, kb in combinations(keys, 2):
            result = compare_independent(groups[ka].values, groups[kb].values)
            out.append(BodyComparison(body=body, a=ka[1:], b=kb[1:], result=result))
    return _holm(_holm(out, "t_test"), "mann_whitney")


def _holm(comparisons: list[Any], field: str) -> list[Any]:
    """Holm-correct the ``field`` test of every comparison as one family."""
    tests = with_holm([getattr(c.result, field) for c in comparisons])
    return [
        replace(c, result=replace(c.result, **{field: t}))
        for c, t in zip(comparisons, tests, strict=True)
    ]


def body_means(groups: Mapping[GroupKey, GroupValues]) -> dict[Condition, dict[str, float]]:
    """condition -> {body: mean of that group's values} (groups with n >= 1)."""
    out: dict[Condition, dict[str, float]] = {}
    for key, group in groups.items():
        if group.summary.mean is not None:
            out.setdefault(key[1:], {})[key[0]] = group.summary.mean
    return out


def grouped_comparisons(groups: Mapping[GroupKey, GroupValues]) -> list[GroupedComparison]:
    """Every pair of conditions, paired t-test over the bodies that have both."""
    means = body_means(groups)
    out = []
    for ca, cb in combinations(sorted(means, key=condition_sort_key), 2):
        bodies = sorted(set(means[ca]) & set(means[cb]), key=body_sort_key)
        a = np.array([means[ca][b] for b in bodies], dtype=float)
        b = np.array([means[cb][b] for b in bodies], dtype=float)
        out.append(GroupedComparison(a=ca, b=cb, bodies=bodies, result=compare_paired(a, b)))
    return _holm(_holm(out, "t_test"), "wilcoxon")


def _failed(test: Any) -> bool:
    return not isinstance(test, NotEnoughData) and test.p < ASSUMPTION_ALPHA


def assumption_failures(
    per_body: list[BodyComparison], grouped: list[GroupedComparison]
) -> list[AssumptionFailure]:
    """The failed Shapiro-Wilk (once per group) and F-tests, in the comparisons' order."""
    out: list[AssumptionFailure] = []
    seen: set[GroupKey] = set()
    for c in per_body:
        for cond, test in ((c.a, c.result.shapiro_a), (c.b, c.result.shapiro_b)):
            key = (c.body, *cond)
            if key not in seen and _failed(test):
                out.append(
                    AssumptionFailure(
                        "shapiro_wilk", "group", c.body, cond, None, test.p, "mann_whitney"
                    )
                )
            seen.add(key)
        if _failed(c.result.f_test):
            out.append(
                AssumptionFailure(
                    "f_test", "pair", c.body, c.a, c.b, c.result.f_test.p, "mann_whitney"
                )
            )
    for g in grouped:
        test = g.result.shapiro_differences
        if _failed(test):
            out.append(
                AssumptionFailure("shapiro_wilk", "grouped", None, g.a, g.b, test.p, "wilcoxon")
            )
    return out


def analyse_conditions(frame: pd.DataFrame, column: str) -> ConditionAnalysis:
    """The thesis' two-level analysis of one value per experiment (``column`` of frame)."""
    groups = group_values(frame, column)
    per_body = per_body_comparisons(groups)
    grouped = grouped_comparisons(groups)
    return ConditionAnalysis(
        groups=list(groups.values()),
        per_body=per_body,
        grouped=grouped,
        assumption_failures=assumption_failures(per_body, grouped),
    )
