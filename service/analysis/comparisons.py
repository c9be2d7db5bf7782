"""Compare one value per experiment between conditions: per body, then paired over bodies.

Shared by the end-value statistics and the retest (delta fitness): the thesis runs the
same two-level analysis on both. Within a body every pair of conditions
(controller, learner) is compared with independent tests on the per-experiment values;
across bodies every pair is compared with a paired t-test on the per-body means,
using the bodies that have both conditions.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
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
    condition_sort_key,
    group_sort_key,
)
from .stattests import (
    Comparison,
    PairedComparison,
    Summary,
    compare_independent,
    compare_paired,
    summary,
)


@dataclass(frozen=True)
class GroupValues:
    """The per-experiment values of one (body, controller, learner) group."""

    body: str
    controller: str
    learner: str
    summary: Summary
    experiment_ids: list[Any]
    values: list[float]

    def to_dict(self) -> dict[str, Any]:
        out = {"body": self.body, "controller": self.controller, "learner": self.learner}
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
            "a": {"controller": self.a[0], "learner": self.a[1], **res.pop("a")},
            "b": {"controller": self.b[0], "learner": self.b[1], **res.pop("b")},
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
            "a": {"controller": self.a[0], "learner": self.a[1], **res.pop("a")},
            "b": {"controller": self.b[0], "learner": self.b[1], **res.pop("b")},
            "bodies": list(self.bodies),
            **res,
        }


@dataclass(frozen=True)
class ConditionAnalysis:
    """Groups, per-body comparisons and grouped (over bodies) comparisons of one value."""

    groups: list[GroupValues]
    per_body: list[BodyComparison]
    grouped: list[GroupedComparison]

    def to_dict(self) -> dict[str, Any]:
        return fields_dict(self)


def group_values(frame: pd.DataFrame, column: str) -> dict[GroupKey, GroupValues]:
    """Collect ``column`` per (body, controller, learner), keyed in the thesis' order."""
    out: dict[GroupKey, GroupValues] = {}
    for key, part in frame.groupby(GROUP_COLUMNS, sort=False):
        values = part[column].to_numpy(dtype=float)
        out[key] = GroupValues(
            body=key[0],
            controller=key[1],
            learner=key[2],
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
    return out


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
    return out


def analyse_conditions(frame: pd.DataFrame, column: str) -> ConditionAnalysis:
    """The thesis' two-level analysis of one value per experiment (``column`` of frame)."""
    groups = group_values(frame, column)
    return ConditionAnalysis(
        groups=list(groups.values()),
        per_body=per_body_comparisons(groups),
        grouped=grouped_comparisons(groups),
    )
