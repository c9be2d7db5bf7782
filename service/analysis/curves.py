"""Learning curves (thesis Fig. 9): fitness against trial number, a centre line and a band
over runs.

Each (body, controller, learner, variant) group gives one curve. At every trial number the
runs that reached it are pooled (so a still-running grid gives curves over what exists)
and summarised by one of four bands (``band``):

* ``"ci95"`` (the default): the mean and a two-sided t confidence band,
  mean +- t_{(1+c)/2, n-1} * sd / sqrt(n), c = ``confidence`` (0.95 unless told);
* ``"se"``: the mean +- one standard error, sd / sqrt(n);
* ``"iqr"``: the **median** and the band from the 25th to the 75th percentile (linear
  interpolation, numpy's default ``percentile``);
* ``"none"``: the mean alone.

sd is the sample standard deviation (ddof 1) and n the number of runs at that trial.
Where fewer than two runs reached a trial there is no band: ``lower``/``upper`` are None
there and ``notes`` says "not enough data". With ``runs=True`` each curve also carries
the lines of its runs, so that a reader sees how the runs spread (with two runs a t band
is +-12.7 standard errors wide and says little).

The JSON shape (``CurvesResult.to_dict()``, what ``GET /api/v1/grids/{id}/curves``
answers)::

    {
      "kind": "best" | "raw",
      "band": "ci95" | "se" | "iqr" | "none",
      "center": "mean" | "median",      # what center_values holds ("median": band "iqr")
      "band_label": "mean ± 95 % t-CI over runs" | "mean ± SE" | "median, IQR" | "mean",
      "confidence": 0.95,               # the level of the t band (band "ci95" only)
      "run_lines": false,               # whether the curves carry their runs' lines
      "partial": false,                 # some experiment lacks trials
      "completeness": {...},
      "curves": [
        {
          "body": "spider", "controller": "open_loop", "learner": "bo",
          "variant": null,              # null: the grid has no variants
          "trials": [1, 2, 3],          # every list below is aligned with trials
          "center_values": [...],       # the centre line: the mean, or the median
          "mean": [...],                # always the mean (as before)
          "std": [... | null],          # sample SD over runs, null below two runs
          "lower": [... | null],        # the band, null where there is none
          "upper": [... | null],
          "runs": [3, 3, 2],            # how many runs reached each trial
          "notes": [null | "not enough data" | "1 run with unstable physics", ...],
          "unstable": null | [0, 1, 0], # runs whose trial there had unstable physics
                                        # (null: the rows carry no "unstable" column)
          "band_complete": true,        # a band at every trial (always true for "none")
          "run_lines": null | [         # null unless runs=True; ordered by run
            {"experiment_id": 7, "run": 0, "values": [... | null]}   # null: no such trial
          ]
        }
      ]
    }

For ``kind="best"`` a run line is that run's best-so-far fitness, for ``kind="raw"`` the
fitness of each of its trials.
"""

from __future__ import annotations

from collections.abc import Hashable
from dataclasses import dataclass
from typing import Any, Literal, get_args

import numpy as np
import pandas as pd
from scipy import stats as sps

from .jsonsafe import fields_dict
from .rows import (
    GROUP_COLUMNS,
    UNSTABLE,
    Completeness,
    TrialRows,
    TrialsTotal,
    completeness,
    group_key_of,
    group_sort_key,
    trial_frame,
)
from .stattests import NOT_ENOUGH_DATA

CurveKind = Literal["best", "raw"]
CurveBand = Literal["ci95", "se", "iqr", "none"]
CurveCenter = Literal["mean", "median"]
KINDS: tuple[str, ...] = get_args(CurveKind)
BANDS: tuple[str, ...] = get_args(CurveBand)


def band_center(band: str) -> CurveCenter:
    """The centre line a band goes with: the median for "iqr", the mean otherwise."""
    return "median" if band == "iqr" else "mean"


def band_label(band: str, confidence: float = 0.95) -> str:
    """What a band is, for a legend: "mean ± 95 % t-CI over runs", "mean ± SE",
    "median, IQR" or "mean"."""
    if band == "ci95":
        return f"mean ± {100 * confidence:g} % t-CI over runs"
    labels = {"se": "mean ± SE", "iqr": "median, IQR", "none": "mean"}
    if band not in labels:
        raise ValueError(f"band must be one of {', '.join(BANDS)}, not {band!r}")
    return labels[band]


@dataclass(frozen=True)
class RunLine:
    """One run's values along its curve's ``trials`` (None where it has no trial)."""

    experiment_id: Hashable
    run: int
    values: list[float | None]

    def to_dict(self) -> dict[str, Any]:
        return fields_dict(self)


@dataclass(frozen=True)
class Curve:
    """One group's curve; all lists are aligned with ``trials``. ``center_values`` is
    the line to draw (the mean, or the median for the IQR band), ``mean`` always the
    mean; ``lower``/``upper`` bound the result's band."""

    body: str
    controller: str
    learner: str
    variant: str | None
    trials: list[int]
    center_values: list[float]
    mean: list[float]
    std: list[float | None]
    lower: list[float | None]
    upper: list[float | None]
    runs: list[int]
    notes: list[str | None]
    band_complete: bool
    run_lines: list[RunLine] | None = None
    unstable: list[int] | None = None

    def to_dict(self) -> dict[str, Any]:
        return fields_dict(self)


@dataclass(frozen=True)
class CurvesResult:
    """All curves of a grid; ``partial`` when some experiment lacks trials."""

    kind: CurveKind
    band: CurveBand
    center: CurveCenter
    band_label: str
    confidence: float
    run_lines: bool
    partial: bool
    completeness: Completeness
    curves: list[Curve]
    #: Trials with unstable physics over all curves (None: not known from the rows).
    unstable_trials: int | None = None

    def to_dict(self) -> dict[str, Any]:
        return fields_dict(self)


def _unstable_note(count: int) -> str:
    return f"{count} run{'' if count == 1 else 's'} with unstable physics"


def _notes(ok: np.ndarray, band: str, unstable: list[int] | None) -> list[str | None]:
    """Per trial: "not enough data" where a band is missing, and how many runs had
    unstable physics there (their fitness is in the curve, flagged, not dropped)."""
    out: list[str | None] = []
    for i, good in enumerate(ok):
        parts = [] if good or band == "none" else [NOT_ENOUGH_DATA]
        if unstable is not None and unstable[i]:
            parts.append(_unstable_note(unstable[i]))
        out.append("; ".join(parts) or None)
    return out


def add_best_so_far(frame: pd.DataFrame) -> pd.Series:
    """Best fitness up to and including each trial, per experiment (frame from trial_frame)."""
    return frame.groupby("experiment_id", sort=False)["fitness"].cummax()


def _check(kind: object, band: object, runs: object, confidence: object) -> None:
    if kind not in KINDS:
        raise ValueError(f"kind must be 'best' or 'raw', not {kind!r}")
    if band not in BANDS:
        raise ValueError(f"band must be one of {', '.join(BANDS)}, not {band!r}")
    if not isinstance(runs, (bool, np.bool_)):
        raise ValueError(f"runs must be True or False, not {runs!r}")
    if isinstance(confidence, bool) or not isinstance(confidence, (int, float, np.floating)):
        raise ValueError(f"confidence must be a number, not {confidence!r}")
    if not 0.0 < confidence < 1.0:
        raise ValueError("confidence must lie strictly between 0 and 1")


def learning_curves(
    rows: TrialRows,
    trials_total: TrialsTotal = None,
    *,
    kind: CurveKind = "best",
    band: CurveBand = "ci95",
    runs: bool = False,
    confidence: float = 0.95,
) -> CurvesResult:
    """A centre line and a band per (body, controller, learner, variant).

    kind="best" summarises the best-so-far fitness (cumulative max per experiment),
    kind="raw" the fitness of each trial itself. ``band`` is "ci95" (mean, t band at
    ``confidence``), "se" (mean +- 1 SE), "iqr" (median, 25th-75th percentile) or
    "none" (the mean alone); ``runs=True`` adds each run's own line. A bad value raises
    ValueError naming the argument.
    """
    _check(kind, band, runs, confidence)
    confidence = float(confidence)
    frame = trial_frame(rows)
    comp = completeness(frame, trials_total)
    values = add_best_so_far(frame) if kind == "best" else frame["fitness"]
    data = frame[[*GROUP_COLUMNS, "experiment_id", "run", "number"]].assign(
        value=values.to_numpy()
    )
    grouped = data.groupby([*GROUP_COLUMNS, "number"], sort=True)["value"]
    agg = grouped.agg(["mean", "median", "std", "count"])
    flagged = UNSTABLE in frame.columns
    if flagged:
        agg["unstable"] = (frame[UNSTABLE] > 0).groupby(
            [frame[c] for c in [*GROUP_COLUMNS, "number"]], sort=True).sum()
    n = agg["count"].to_numpy()
    sd = agg["std"].to_numpy()
    mean = agg["mean"].to_numpy()
    se = sd / np.sqrt(np.maximum(n, 1))
    enough = n >= 2
    if band == "ci95":
        tq = np.full(n.shape, np.nan)
        tq[enough] = sps.t.ppf(0.5 + confidence / 2.0, n[enough] - 1)
        lower, upper = mean - tq * se, mean + tq * se
    elif band == "se":
        lower, upper = mean - se, mean + se
    elif band == "iqr":
        lower = grouped.quantile(0.25).to_numpy()
        upper = grouped.quantile(0.75).to_numpy()
    else:
        lower = upper = np.full(n.shape, np.nan)
    center = band_center(band)
    agg = agg.assign(lower=lower, upper=upper, enough=enough)
    by_group = dict(iter(data.groupby(GROUP_COLUMNS, sort=False))) if runs else {}

    curves = []
    for key, part in agg.groupby(level=list(range(len(GROUP_COLUMNS))), sort=False):
        ok = part["enough"].to_numpy()
        has_band = ok if band != "none" else np.zeros_like(ok)
        trials = part.index.get_level_values("number").astype(int).tolist()
        unstable = part["unstable"].astype(int).tolist() if flagged else None
        curves.append(
            Curve(
                body=key[0],
                controller=key[1],
                learner=key[2],
                variant=key[3] or None,
                trials=trials,
                center_values=part[center].astype(float).tolist(),
                mean=part["mean"].astype(float).tolist(),
                std=_masked(part["std"].to_numpy(), ok),
                lower=_masked(part["lower"].to_numpy(), has_band),
                upper=_masked(part["upper"].to_numpy(), has_band),
                runs=part["count"].astype(int).tolist(),
                notes=_notes(ok, band, unstable),
                band_complete=bool(ok.all()) or band == "none",
                run_lines=_run_lines(by_group[tuple(key)], trials) if runs else None,
                unstable=unstable,
            )
        )
    curves.sort(key=lambda c: group_sort_key(group_key_of(c)))
    return CurvesResult(
        kind=kind,
        band=band,
        center=center,
        band_label=band_label(band, confidence),
        confidence=confidence,
        run_lines=bool(runs),
        partial=comp.partial,
        completeness=comp,
        curves=curves,
        unstable_trials=int((frame[UNSTABLE] > 0).sum()) if flagged else None,
    )


def _run_lines(part: pd.DataFrame, trials: list[int]) -> list[RunLine]:
    """Each experiment of one group as a line along ``trials``, ordered by run (then by
    experiment id, the frame's order)."""
    wide = part.pivot(index="experiment_id", columns="number", values="value")
    wide = wide.reindex(columns=trials)
    run_of = part.groupby("experiment_id", sort=False)["run"].first()
    order = sorted(range(len(wide.index)), key=lambda i: int(run_of[wide.index[i]]))
    lines = []
    for i in order:
        eid = wide.index[i]
        row = wide.iloc[i].to_numpy(dtype=float)
        lines.append(
            RunLine(
                experiment_id=eid.item() if isinstance(eid, np.generic) else eid,
                run=int(run_of[eid]),
                values=[float(v) if np.isfinite(v) else None for v in row],
            )
        )
    return lines


def _masked(values: np.ndarray, ok: np.ndarray) -> list[float | None]:
    return [
        float(v) if good and np.isfinite(v) else None for v, good in zip(values, ok, strict=True)
    ]
