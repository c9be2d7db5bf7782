"""Tracking error per group: by hand, last trials, missing values and the trial rows."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from service.analysis.endvalues import end_value_stats
from service.analysis.rows import TRIAL_COLUMNS, TrialRow, trial_frame
from service.analysis.tracking import tracking_error_stats


def rows_with_tracking(trials: int = 14) -> pd.DataFrame:
    """Two OL experiments with tracking error n / 10 and 2 n / 10, one IMC experiment
    whose trials have no tracking error, and one with some missing."""
    out = []
    for run, scale in enumerate((0.1, 0.2)):
        out += [
            ("a" + str(run), "spider", "open_loop", "bo", run, n, 1.0, scale * n)
            for n in range(1, trials + 1)
        ]
    out += [("c0", "spider", "imc_vanilla", "bo", 0, n, 1.0, None) for n in range(1, 4)]
    out += [
        ("d0", "gecko", "imc_vanilla", "bo", 0, n, 1.0, None if n == 2 else float(n))
        for n in range(1, 4)
    ]
    return pd.DataFrame(out, columns=[*TRIAL_COLUMNS, "tracking_error"])


def test_group_tracking_error_by_hand():
    stats = tracking_error_stats(trial_frame(rows_with_tracking()))
    assert stats.last_trials == 10
    groups = {(g.body, g.controller): g for g in stats.groups}
    assert list(groups) == [("spider", "open_loop"), ("gecko", "imc_vanilla")]
    ol = groups[("spider", "open_loop")]
    n = np.arange(1, 15)
    all_means = [np.mean(0.1 * n), np.mean(0.2 * n)]  # 0.75 and 1.5
    last_means = [np.mean(0.1 * n[-10:]), np.mean(0.2 * n[-10:])]  # 0.95 and 1.9
    assert ol.experiments == 2
    assert ol.all_trials.mean == pytest.approx(np.mean(all_means))
    assert ol.all_trials.std == pytest.approx(np.std(all_means, ddof=1))
    assert ol.last_trials.mean == pytest.approx(np.mean(last_means))
    assert ol.last_trials.std == pytest.approx(np.std(last_means, ddof=1))
    # the missing trial is skipped: all = mean(1, 3); last (fewer than 10) the same
    gecko = groups[("gecko", "imc_vanilla")]
    assert gecko.experiments == 1
    assert gecko.all_trials.mean == pytest.approx(2.0)
    assert gecko.last_trials.mean == pytest.approx(2.0)
    assert gecko.all_trials.std is None


def test_last_trials_are_the_highest_numbers_even_when_rows_are_shuffled():
    frame = rows_with_tracking().sample(frac=1.0, random_state=4)
    ol = tracking_error_stats(trial_frame(frame), last=3).groups[0]
    assert ol.last_trials.mean == pytest.approx(np.mean([0.1 * 13, 0.2 * 13]))


def test_tracking_error_in_the_stats_json():
    d = json.loads(json.dumps(end_value_stats(rows_with_tracking()).to_dict(), allow_nan=False))
    section = d["tracking_error"]
    assert section["last_trials"] == 10
    first = section["groups"][0]
    assert set(first) == {
        "body",
        "controller",
        "learner",
        "variant",
        "experiments",
        "all_trials",
        "last_trials",
    }
    assert first["all_trials"] == {
        "n": 2,
        "mean": pytest.approx(1.125),
        "std": pytest.approx(np.std([0.75, 1.5], ddof=1)),
    }


def test_complete_only_leaves_unfinished_experiments_out_of_tracking_error():
    frame = rows_with_tracking()
    res = end_value_stats(frame, {"a0": 14, "a1": 20, "c0": 3, "d0": 3}, complete_only=True)
    ol = res.tracking_error.groups[0]
    assert ol.experiments == 1
    assert ol.all_trials.mean == pytest.approx(0.75)


def test_rows_without_tracking_error_stay_valid():
    plain = rows_with_tracking().drop(columns="tracking_error")
    assert list(trial_frame(plain).columns) == [*TRIAL_COLUMNS, "variant"]
    assert end_value_stats(plain).tracking_error.groups == []
    rows = [TrialRow("e1", "spider", "open_loop", "bo", 0, 1, 0.5)]
    assert end_value_stats(rows).tracking_error.groups == []
    with_value = [TrialRow("e1", "spider", "open_loop", "bo", 0, 1, 0.5, tracking_error=0.2)]
    (g,) = end_value_stats(with_value).tracking_error.groups
    assert g.all_trials.mean == pytest.approx(0.2)


def test_bad_tracking_values_are_missing_not_errors():
    frame = rows_with_tracking(trials=2)
    frame["tracking_error"] = frame["tracking_error"].astype(object)
    frame.loc[0, "tracking_error"] = float("inf")
    frame.loc[1, "tracking_error"] = "x"
    tf = trial_frame(frame)
    assert tf["tracking_error"].isna().sum() == 2 + 3 + 1
    ol = tracking_error_stats(tf).groups[0]
    assert ol.experiments == 1  # a0 lost both its values


def test_last_must_be_positive():
    with pytest.raises(ValueError):
        tracking_error_stats(trial_frame(rows_with_tracking()), last=0)
