"""Tracking error per (body, controller, learner, variant): how closely a controller follows
its reference, summarised over experiments.

Each experiment gives two values: the mean tracking error over all its trials and over
its last ``last`` trials (where learning has settled); a group reports n, mean and SD
over its experiments of each. Trials without a tracking error are skipped, and an
experiment without any is not counted.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import pandas as pd

from .jsonsafe import fields_dict
from .rows import GROUP_COLUMNS, TRACKING_ERROR, group_key_of, group_sort_key
from .stattests import Summary, summary

LAST_TRIALS = 10


@dataclass(frozen=True)
class TrackingErrorGroup:
    """One group's tracking error: over all trials and over the last trials."""

    body: str
    controller: str
    learner: str
    variant: str | None
    experiments: int
    all_trials: Summary
    last_trials: Summary

    def to_dict(self) -> dict[str, Any]:
        return fields_dict(self)


@dataclass(frozen=True)
class TrackingErrorStats:
    """Tracking error per group; ``last_trials`` is how many final trials are averaged."""

    last_trials: int
    groups: list[TrackingErrorGroup]

    def to_dict(self) -> dict[str, Any]:
        return fields_dict(self)


def experiment_tracking(frame: pd.DataFrame, last: int = LAST_TRIALS) -> pd.DataFrame:
    """One row per experiment with a tracking error: its group, ``all`` and ``last``
    (means over all and over its last ``last`` trials that have one)."""
    columns = ["experiment_id", *GROUP_COLUMNS, "all", "last"]
    if TRACKING_ERROR not in frame.columns:
        return pd.DataFrame(columns=columns)
    have = frame[frame[TRACKING_ERROR].notna()].sort_values(
        ["experiment_id", "number"], kind="stable"
    )
    if have.empty:
        return pd.DataFrame(columns=columns)
    by_exp = have.groupby("experiment_id", sort=False)
    tail = by_exp.tail(last).groupby("experiment_id", sort=False)[TRACKING_ERROR].mean()
    out = by_exp.agg(
        body=("body", "first"),
        controller=("controller", "first"),
        learner=("learner", "first"),
        variant=("variant", "first"),
        all=(TRACKING_ERROR, "mean"),
    )
    out["last"] = tail
    return out.reset_index()[columns]


def tracking_error_stats(frame: pd.DataFrame, last: int = LAST_TRIALS) -> TrackingErrorStats:
    """Tracking error per (body, controller, learner, variant) from a trial frame."""
    if last < 1:
        raise ValueError("last must be at least 1")
    per_exp = experiment_tracking(frame, last)
    groups = [
        TrackingErrorGroup(
            body=key[0],
            controller=key[1],
            learner=key[2],
            variant=key[3] or None,
            experiments=len(part),
            all_trials=summary(part["all"]),
            last_trials=summary(part["last"]),
        )
        for key, part in per_exp.groupby(GROUP_COLUMNS, sort=False)
    ]
    groups.sort(key=lambda g: group_sort_key(group_key_of(g)))
    return TrackingErrorStats(last_trials=last, groups=groups)
