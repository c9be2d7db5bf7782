"""Learning curves (thesis Fig. 9): fitness against trial number, mean and t-band over runs.

Each (body, controller, learner, variant) group gives one curve. At every trial number the
runs that reached it are averaged (so a still-running grid gives curves over what
exists) and a two-sided t confidence band is drawn: mean +- t_{(1+c)/2, n-1} * sd / sqrt(n).
Where fewer than two runs reached a trial there is no band: ``lower``/``upper`` are
None there and ``notes`` says "not enough data".
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import pandas as pd
from scipy import stats as sps

from .jsonsafe import fields_dict
from .rows import (
    GROUP_COLUMNS,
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


@dataclass(frozen=True)
class Curve:
    """One group's curve; all lists are aligned with ``trials``."""

    body: str
    controller: str
    learner: str
    variant: str | None
    trials: list[int]
    mean: list[float]
    std: list[float | None]
    lower: list[float | None]
    upper: list[float | None]
    runs: list[int]
    notes: list[str | None]
    band_complete: bool

    def to_dict(self) -> dict[str, Any]:
        return fields_dict(self)


@dataclass(frozen=True)
class CurvesResult:
    """All curves of a grid; ``partial`` when some experiment lacks trials."""

    kind: CurveKind
    confidence: float
    partial: bool
    completeness: Completeness
    curves: list[Curve]

    def to_dict(self) -> dict[str, Any]:
        return fields_dict(self)


def add_best_so_far(frame: pd.DataFrame) -> pd.Series:
    """Best fitness up to and including each trial, per experiment (frame from trial_frame)."""
    return frame.groupby("experiment_id", sort=False)["fitness"].cummax()


def learning_curves(
    rows: TrialRows,
    trials_total: TrialsTotal = None,
    *,
    kind: CurveKind = "best",
    confidence: float = 0.95,
) -> CurvesResult:
    """Mean curve and t confidence band per (body, controller, learner, variant).

    kind="best" averages the best-so-far fitness (cumulative max per experiment),
    kind="raw" the fitness of each trial itself.
    """
    if kind not in ("best", "raw"):
        raise ValueError(f"kind must be 'best' or 'raw', not {kind!r}")
    if not 0.0 < confidence < 1.0:
        raise ValueError("confidence must lie strictly between 0 and 1")
    frame = trial_frame(rows)
    comp = completeness(frame, trials_total)
    values = add_best_so_far(frame) if kind == "best" else frame["fitness"]
    data = frame[[*GROUP_COLUMNS, "number"]].assign(value=values.to_numpy())
    agg = data.groupby([*GROUP_COLUMNS, "number"], sort=True)["value"].agg(["mean", "std", "count"])
    n = agg["count"].to_numpy()
    sd = agg["std"].to_numpy()
    enough = n >= 2
    tq = np.full(n.shape, np.nan)
    tq[enough] = sps.t.ppf(0.5 + confidence / 2.0, n[enough] - 1)
    half = tq * sd / np.sqrt(np.maximum(n, 1))
    agg = agg.assign(lower=agg["mean"] - half, upper=agg["mean"] + half, enough=enough)

    curves = []
    for key, part in agg.groupby(level=list(range(len(GROUP_COLUMNS))), sort=False):
        ok = part["enough"].to_numpy()
        curves.append(
            Curve(
                body=key[0],
                controller=key[1],
                learner=key[2],
                variant=key[3] or None,
                trials=part.index.get_level_values("number").astype(int).tolist(),
                mean=part["mean"].astype(float).tolist(),
                std=_masked(part["std"].to_numpy(), ok),
                lower=_masked(part["lower"].to_numpy(), ok),
                upper=_masked(part["upper"].to_numpy(), ok),
                runs=part["count"].astype(int).tolist(),
                notes=[None if good else NOT_ENOUGH_DATA for good in ok],
                band_complete=bool(ok.all()),
            )
        )
    curves.sort(key=lambda c: group_sort_key(group_key_of(c)))
    return CurvesResult(
        kind=kind, confidence=confidence, partial=comp.partial, completeness=comp, curves=curves
    )


def _masked(values: np.ndarray, ok: np.ndarray) -> list[float | None]:
    return [
        float(v) if good and np.isfinite(v) else None for v, good in zip(values, ok, strict=True)
    ]
