"""End values (thesis Fig. 10, Table 4): best fitness after the last trial, compared.

The end value of an experiment is its best fitness over all its trials (= the
best-so-far curve at its last trial). For a still-running grid the end values of the
unfinished experiments are what they have reached so far; ``partial`` says so, and
``complete_only=True`` leaves those experiments out instead (of the tracking-error
table too, which comes with the end values as it is read beside them).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import pandas as pd

from .comparisons import (
    AssumptionFailure,
    BodyComparison,
    GroupedComparison,
    GroupValues,
    analyse_conditions,
)
from .jsonsafe import fields_dict
from .rows import GROUP_COLUMNS, Completeness, TrialRows, TrialsTotal, completeness, trial_frame
from .tracking import TrackingErrorStats, tracking_error_stats


@dataclass(frozen=True)
class EndValueStats:
    """Per-group end values, per-body pair comparisons, grouped paired comparisons, the
    failed assumption checks and the tracking error per group."""

    partial: bool
    complete_only: bool
    completeness: Completeness
    groups: list[GroupValues]
    per_body: list[BodyComparison]
    grouped: list[GroupedComparison]
    assumption_failures: list[AssumptionFailure]
    tracking_error: TrackingErrorStats

    def to_dict(self) -> dict[str, Any]:
        return fields_dict(self)


def end_values(frame: pd.DataFrame) -> pd.DataFrame:
    """One row per experiment: its group, run, last trial number and end value."""
    if frame.empty:
        return pd.DataFrame(columns=["experiment_id", *GROUP_COLUMNS, "run", "trials", "end"])
    out = frame.groupby("experiment_id", sort=False).agg(
        body=("body", "first"),
        controller=("controller", "first"),
        learner=("learner", "first"),
        variant=("variant", "first"),
        run=("run", "first"),
        trials=("number", "max"),
        end=("fitness", "max"),
    )
    return out.reset_index().sort_values([*GROUP_COLUMNS, "run"], kind="stable")


def end_value_stats(
    rows: TrialRows, trials_total: TrialsTotal = None, *, complete_only: bool = False
) -> EndValueStats:
    """Summaries and tests of the end values (see stattests for the exact definitions)."""
    frame = trial_frame(rows)
    comp = completeness(frame, trials_total)
    ends = end_values(frame)
    if complete_only and comp.incomplete:
        unfinished = {e["experiment_id"] for e in comp.incomplete}
        ends = ends[~ends["experiment_id"].isin(unfinished)]
        frame = frame[~frame["experiment_id"].isin(unfinished)]
    analysis = analyse_conditions(ends, "end")
    return EndValueStats(
        partial=comp.partial,
        complete_only=complete_only,
        completeness=comp,
        groups=analysis.groups,
        per_body=analysis.per_body,
        grouped=analysis.grouped,
        assumption_failures=analysis.assumption_failures,
        tracking_error=tracking_error_stats(frame),
    )
