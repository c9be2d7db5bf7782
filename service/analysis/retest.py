"""The noise retest (thesis Fig. 11, Table 5): original vs noisy replay of each best trial.

delta = noisy - original for fitness, D_dir and D_dev, so a negative delta fitness
means the fitness fell under noise (the sign of the thesis' Table 5; its section
3.4.2 writes the difference the other way round, the table and its text use this one).
Each delta is also given relative to the original (delta / original; None where the
original is 0), which compares bodies whose fitness differs in scale.
Delta fitness (Table 5) and delta D_dir are each compared between conditions per body
(independent t-test, d) and over bodies (paired t-test of the per-body mean deltas).

One analysis covers one noise sigma: the repeats of an experiment at that sigma are
averaged first, so ``repeats`` says how many noise streams stand behind each value.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import pandas as pd

from .comparisons import (
    AssumptionFailure,
    BodyComparison,
    ConditionAnalysis,
    GroupedComparison,
    GroupValues,
    analyse_conditions,
)
from .jsonsafe import fields_dict, finite_or_none, json_safe
from .rows import (
    GROUP_COLUMNS,
    RETEST_METRICS,
    RetestRows,
    group_sort_key,
    retest_frame,
)
from .stattests import Summary, summary


@dataclass(frozen=True)
class RetestExperiment:
    """One retested experiment: the three metrics without noise, with noise, the delta
    (noisy - original) and the relative delta (delta / original)."""

    experiment_id: Any
    body: str
    controller: str
    learner: str
    variant: str | None
    run: int | None
    replays: int
    original: dict[str, float | None]
    noisy: dict[str, float | None]
    delta: dict[str, float | None]
    relative_delta: dict[str, float | None]

    def to_dict(self) -> dict[str, Any]:
        return fields_dict(self)


@dataclass(frozen=True)
class MetricSummary:
    """One group's summary of one metric, without noise, with noise, of the delta and of
    the relative delta (over the experiments, each its own delta / original)."""

    body: str
    controller: str
    learner: str
    variant: str | None
    metric: str
    original: Summary
    noisy: Summary
    delta: Summary
    relative_delta: Summary

    def to_dict(self) -> dict[str, Any]:
        return fields_dict(self)


@dataclass(frozen=True)
class RetestAnalysis:
    """Per-experiment deltas, per-group summaries, the delta-fitness comparisons
    (``groups``, ``per_body``, ``grouped``: thesis Table 5) and the same analysis of
    delta D_dir (``delta_d_dir``), for one noise ``sigma`` (None when unknown) with up
    to ``repeats`` replays averaged per experiment."""

    sigma: float | None
    repeats: int
    experiments: list[RetestExperiment]
    metrics: list[MetricSummary]
    groups: list[GroupValues]
    per_body: list[BodyComparison]
    grouped: list[GroupedComparison]
    assumption_failures: list[AssumptionFailure]
    delta_d_dir: ConditionAnalysis

    def to_dict(self) -> dict[str, Any]:
        return json_safe(fields_dict(self))


def _relative(delta: pd.Series, original: pd.Series) -> pd.Series:
    """delta / original, NaN where the original is 0 or missing."""
    return delta / original.where(original != 0)


def retest_analysis(rows: RetestRows) -> RetestAnalysis:
    """Deltas per experiment, the thesis' Table 5 comparisons of delta fitness and the
    same comparisons of delta D_dir. Raises ValueError on rows of several sigmas."""
    frame = retest_frame(rows)
    for m in RETEST_METRICS:
        frame[f"delta_{m}"] = frame[f"noisy_{m}"] - frame[f"original_{m}"]
        frame[f"relative_delta_{m}"] = _relative(frame[f"delta_{m}"], frame[f"original_{m}"])
    frame = frame.assign(
        _order=[group_sort_key(k) for k in frame[GROUP_COLUMNS].itertuples(index=False)]
    )
    frame = frame.sort_values("_order", kind="stable").drop(columns="_order")
    sigmas = frame["noise_sigma"].dropna()
    experiments = [
        RetestExperiment(
            experiment_id=r["experiment_id"],
            body=r["body"],
            controller=r["controller"],
            learner=r["learner"],
            variant=r["variant"] or None,
            run=int(r["run"]) if pd.notna(r["run"]) else None,
            replays=int(r["replays"]),
            original={m: finite_or_none(r[f"original_{m}"]) for m in RETEST_METRICS},
            noisy={m: finite_or_none(r[f"noisy_{m}"]) for m in RETEST_METRICS},
            delta={m: finite_or_none(r[f"delta_{m}"]) for m in RETEST_METRICS},
            relative_delta={m: finite_or_none(r[f"relative_delta_{m}"]) for m in RETEST_METRICS},
        )
        for r in frame.to_dict("records")
    ]
    metrics = [
        MetricSummary(
            body=key[0],
            controller=key[1],
            learner=key[2],
            variant=key[3] or None,
            metric=m,
            original=summary(part[f"original_{m}"]),
            noisy=summary(part[f"noisy_{m}"]),
            delta=summary(part[f"delta_{m}"]),
            relative_delta=summary(part[f"relative_delta_{m}"]),
        )
        for key, part in frame.groupby(GROUP_COLUMNS, sort=False)
        for m in RETEST_METRICS
    ]
    fitness = analyse_conditions(frame, "delta_fitness")
    return RetestAnalysis(
        sigma=float(sigmas.iloc[0]) if len(sigmas) else None,
        repeats=int(frame["replays"].max()) if len(frame) else 0,
        experiments=experiments,
        metrics=metrics,
        groups=fitness.groups,
        per_body=fitness.per_body,
        grouped=fitness.grouped,
        assumption_failures=fitness.assumption_failures,
        delta_d_dir=analyse_conditions(frame, "delta_d_dir"),
    )
