"""Learning curves against a hand-computed example, not-enough-data and partial grids."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

from service.analysis.curves import learning_curves
from service.analysis.rows import TRIAL_COLUMNS, TrialRow

T_975_DF2 = 4.302652729911275  # t_{0.975, 2}, from a t table
FITNESS = {"e1": [1.0, 0.0, 2.0], "e2": [0.5, 1.5, 1.0], "e3": [2.0, 1.0, 3.0]}


def tiny_rows() -> list[TrialRow]:
    rows = [
        TrialRow(eid, "spider", "open_loop", "bo", run, n + 1, f)
        for run, (eid, values) in enumerate(FITNESS.items())
        for n, f in enumerate(values)
    ]
    rows.append(TrialRow("e4", "spider", "imc_reservoir", "bo", 0, 1, 0.7))
    rows.append(TrialRow("e4", "spider", "imc_reservoir", "bo", 0, 2, 0.4))
    return rows


def band(values: list[float]) -> tuple[float, float, float]:
    n = len(values)
    mean = sum(values) / n
    sd = math.sqrt(sum((v - mean) ** 2 for v in values) / (n - 1))
    half = T_975_DF2 * sd / math.sqrt(n)
    return mean, mean - half, mean + half


def test_best_so_far_curve_and_t_band_by_hand():
    res = learning_curves(tiny_rows(), kind="best")
    ol = res.curves[0]
    assert (ol.body, ol.controller, ol.learner) == ("spider", "open_loop", "bo")
    # best-so-far: e1 1,1,2  e2 0.5,1.5,1.5  e3 2,2,3
    per_trial = [[1.0, 0.5, 2.0], [1.0, 1.5, 2.0], [2.0, 1.5, 3.0]]
    assert ol.trials == [1, 2, 3]
    assert ol.runs == [3, 3, 3]
    for i, values in enumerate(per_trial):
        mean, lo, hi = band(values)
        assert ol.mean[i] == pytest.approx(mean, rel=1e-12)
        assert ol.lower[i] == pytest.approx(lo, rel=1e-9)
        assert ol.upper[i] == pytest.approx(hi, rel=1e-9)
    assert ol.mean[0] == pytest.approx(7 / 6)
    assert ol.lower[0] == pytest.approx(-0.730625, abs=1e-6)
    assert ol.upper[0] == pytest.approx(3.063958, abs=1e-6)
    assert ol.band_complete and ol.notes == [None, None, None]


def test_raw_curve_uses_each_trials_own_fitness():
    ol = learning_curves(tiny_rows(), kind="raw").curves[0]
    assert ol.mean == pytest.approx([3.5 / 3, 2.5 / 3, 2.0])
    mean, lo, hi = band([0.0, 1.5, 1.0])
    assert (ol.lower[1], ol.upper[1]) == (pytest.approx(lo), pytest.approx(hi))


def test_confidence_level_changes_the_quantile():
    ol = learning_curves(tiny_rows(), confidence=0.9).curves[0]
    mean, lo, _ = band([1.0, 0.5, 2.0])
    assert ol.lower[0] > lo  # a 90% band is narrower than the 95% one


def test_single_run_has_no_band_and_no_nan():
    res = learning_curves(tiny_rows())
    one = res.curves[1]
    assert (one.controller, one.runs) == ("imc_reservoir", [1, 1])
    assert one.mean == [0.7, 0.7]
    assert one.lower == [None, None] and one.upper == [None, None] and one.std == [None, None]
    assert one.notes == ["not enough data", "not enough data"]
    assert not one.band_complete
    text = json.dumps(res.to_dict(), allow_nan=False)
    assert "NaN" not in text and "Infinity" not in text


def test_partial_grid_is_marked_and_counts_runs_per_trial():
    rows = [r for r in tiny_rows() if not (r.experiment_id == "e3" and r.number == 3)]
    res = learning_curves(rows, trials_total=3)
    assert res.partial is True
    incomplete = {e["experiment_id"]: e for e in res.completeness.incomplete}
    assert set(incomplete) == {"e3", "e4"}
    assert incomplete["e3"] == {"experiment_id": "e3", "trials": 2, "trials_total": 3}
    ol = res.curves[0]
    assert ol.runs == [3, 3, 2]
    assert ol.mean[2] == pytest.approx((2.0 + 1.5) / 2)
    assert res.to_dict()["partial"] is True


def test_complete_grid_and_experiment_without_rows():
    rows = [r for r in tiny_rows() if r.experiment_id != "e4"]
    assert learning_curves(rows, trials_total=3).partial is False
    assert learning_curves(rows).partial is False  # no totals known: nothing to miss
    totals = {"e1": 3, "e2": 3, "e3": 3, "e9": 3}
    res = learning_curves(rows, trials_total=totals)
    assert res.partial is True
    assert res.completeness.incomplete == [{"experiment_id": "e9", "trials": 0, "trials_total": 3}]


def test_dataframe_input_equals_row_input():
    rows = tiny_rows()
    records = [{c: getattr(r, c) for c in TRIAL_COLUMNS} for r in rows]
    frame = pd.DataFrame(records).sample(frac=1.0, random_state=3)  # order must not matter
    assert learning_curves(frame).to_dict() == learning_curves(rows).to_dict()


def test_non_finite_fitness_is_dropped():
    rows = tiny_rows() + [TrialRow("e5", "spider", "open_loop", "bo", 9, 1, float("nan"))]
    assert learning_curves(rows).curves[0].runs == [3, 3, 3]


def test_empty_input():
    res = learning_curves([])
    assert res.curves == [] and res.partial is False
    assert json.dumps(res.to_dict(), allow_nan=False)


@pytest.mark.parametrize(
    "bad",
    [
        [TrialRow("e1", "s", "open_loop", "bo", 0, 1, 1.0)] * 2,
        [TrialRow("e1", "s", "open_loop", "bo", 0, 0, 1.0)],
        [
            TrialRow("e1", "s", "open_loop", "bo", 0, 1, 1.0),
            TrialRow("e1", "s", "imc_vanilla", "bo", 0, 2, 1.0),
        ],
    ],
)
def test_invalid_rows_are_rejected(bad):
    with pytest.raises(ValueError):
        learning_curves(bad)


def test_invalid_kind_or_missing_column():
    with pytest.raises(ValueError):
        learning_curves(tiny_rows(), kind="median")
    with pytest.raises(ValueError, match="lack the columns"):
        learning_curves(pd.DataFrame({"experiment_id": [1], "fitness": [1.0]}))


def test_full_grid_shapes(grid):
    res = learning_curves(grid(runs=4, trials=6), trials_total=6)
    assert len(res.curves) == 9
    assert all(c.runs == [4] * 6 for c in res.curves)
    for c in res.curves:  # best-so-far never decreases
        assert all(b >= a for a, b in zip(c.mean, c.mean[1:], strict=False))


# ------------------------------------------------------------------ bands and runs

# best-so-far of tiny_rows' open-loop runs e1, e2, e3 at trials 1..3
BEST = [[1.0, 0.5, 2.0], [1.0, 1.5, 2.0], [2.0, 1.5, 3.0]]


def sample_sd(values: list[float]) -> float:
    mean = sum(values) / len(values)
    return math.sqrt(sum((v - mean) ** 2 for v in values) / (len(values) - 1))


def test_default_band_is_the_t_band_with_the_mean_as_centre():
    res = learning_curves(tiny_rows())
    assert (res.band, res.center, res.run_lines) == ("ci95", "mean", False)
    assert res.band_label == "mean ± 95 % t-CI over runs"
    ol = res.curves[0]
    assert ol.center_values == ol.mean
    assert ol.run_lines is None
    assert res.to_dict()["curves"][0]["run_lines"] is None


def test_se_band_is_one_standard_error_by_hand():
    res = learning_curves(tiny_rows(), band="se")
    assert (res.band, res.center, res.band_label) == ("se", "mean", "mean ± SE")
    ol = res.curves[0]
    for i, values in enumerate(BEST):
        mean = sum(values) / 3
        se = sample_sd(values) / math.sqrt(3)
        assert ol.center_values[i] == pytest.approx(mean, rel=1e-12)
        assert ol.mean[i] == pytest.approx(mean, rel=1e-12)
        assert ol.lower[i] == pytest.approx(mean - se, rel=1e-12)
        assert ol.upper[i] == pytest.approx(mean + se, rel=1e-12)
    # trial 1: mean 7/6, sd sqrt(7/12), se sqrt(7/36)
    assert ol.upper[0] - ol.lower[0] == pytest.approx(2 * math.sqrt(7 / 36))
    assert ol.band_complete


def test_iqr_band_is_the_median_and_the_quartiles():
    res = learning_curves(tiny_rows(), band="iqr")
    assert (res.band, res.center, res.band_label) == ("iqr", "median", "median, IQR")
    ol = res.curves[0]
    for i, values in enumerate(BEST):
        assert ol.center_values[i] == pytest.approx(float(np.median(values)))
        assert ol.lower[i] == pytest.approx(float(np.percentile(values, 25)))
        assert ol.upper[i] == pytest.approx(float(np.percentile(values, 75)))
        assert ol.mean[i] == pytest.approx(sum(values) / 3)  # the mean stays the mean
    # trial 1: sorted 0.5, 1, 2 -> median 1, quartiles 0.75 and 1.5
    assert (ol.center_values[0], ol.lower[0], ol.upper[0]) == (1.0, 0.75, 1.5)
    assert res.to_dict()["center"] == "median"


def test_iqr_of_an_even_number_of_runs_interpolates():
    rows = [TrialRow(f"e{k}", "spider", "open_loop", "bo", k, 1, f)
            for k, f in enumerate([4.0, 1.0, 3.0, 2.0])]
    (c,) = learning_curves(rows, kind="raw", band="iqr").curves
    assert c.center_values == [2.5]
    assert c.lower == [pytest.approx(1.75)] and c.upper == [pytest.approx(3.25)]


def test_no_band_is_the_mean_alone():
    res = learning_curves(tiny_rows(), band="none")
    assert (res.band, res.center, res.band_label) == ("none", "mean", "mean")
    for c in res.curves:
        assert c.center_values == c.mean
        assert set(c.lower) == {None} and set(c.upper) == {None}
        assert set(c.notes) == {None}  # no band asked: none is missing
        assert c.band_complete
    assert res.curves[0].std[0] == pytest.approx(sample_sd(BEST[0]))


@pytest.mark.parametrize("band", ["ci95", "se", "iqr"])
def test_a_single_run_has_no_band_of_any_kind(band):
    one = learning_curves(tiny_rows(), band=band).curves[1]
    assert one.center_values == [0.7, 0.7]
    assert one.lower == [None, None] and one.upper == [None, None]
    assert one.notes == ["not enough data"] * 2 and not one.band_complete


@pytest.mark.parametrize("kind", ["best", "raw"])
def test_run_lines_follow_the_trials(kind):
    res = learning_curves(tiny_rows(), kind=kind, runs=True)
    assert res.run_lines is True
    ol = res.curves[0]
    lines = [(r.experiment_id, r.run) for r in ol.run_lines]
    assert lines == [("e1", 0), ("e2", 1), ("e3", 2)]
    want = BEST if kind == "best" else [[FITNESS[e][i] for e in FITNESS] for i in range(3)]
    for j, line in enumerate(ol.run_lines):
        assert line.values == [want[i][j] for i in range(3)]
    (single,) = res.curves[1].run_lines
    assert (single.experiment_id, single.values) == ("e4", [0.7, 0.7 if kind == "best" else 0.4])
    d = res.to_dict()
    assert d["run_lines"] is True
    assert d["curves"][0]["run_lines"][0] == {"experiment_id": "e1", "run": 0,
                                             "values": [at_trial[0] for at_trial in want]}


def test_run_lines_are_none_where_a_run_has_no_trial():
    # e3 stops after trial 1 and has lost trial 2's fitness; e2 lacks trial 3
    rows = [r for r in tiny_rows()
            if (r.experiment_id, r.number) not in {("e3", 2), ("e3", 3), ("e2", 3)}]
    ol = learning_curves(rows, trials_total=3, band="iqr", runs=True).curves[0]
    assert ol.trials == [1, 2, 3] and ol.runs == [3, 2, 1]
    by_id = {r.experiment_id: r.values for r in ol.run_lines}
    assert by_id == {"e1": [1.0, 1.0, 2.0], "e2": [0.5, 1.5, None], "e3": [2.0, None, None]}
    assert all(len(r.values) == len(ol.trials) for r in ol.run_lines)
    assert ol.lower[2] is None and ol.notes[2] == "not enough data"
    assert json.dumps(learning_curves(rows, runs=True).to_dict(), allow_nan=False)


def test_run_lines_with_integer_experiment_ids_are_plain_json(grid):
    frame = grid(bodies=("spider",), runs=3, trials=4)
    frame = frame.assign(experiment_id=frame["experiment_id"].str[1:].astype(int))
    res = learning_curves(frame, runs=True)
    line = res.to_dict()["curves"][0]["run_lines"][0]
    assert type(line["experiment_id"]) is int and type(line["run"]) is int
    assert [r.run for r in res.curves[0].run_lines] == [0, 1, 2]
    json.dumps(res.to_dict(), allow_nan=False)


def test_confidence_changes_the_label_only_of_the_t_band():
    assert learning_curves(tiny_rows(), confidence=0.9).band_label == (
        "mean ± 90 % t-CI over runs")
    se = learning_curves(tiny_rows(), band="se", confidence=0.9)
    assert se.curves[0].lower == learning_curves(tiny_rows(), band="se").curves[0].lower


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"band": "sd"}, "band"),
        ({"band": None}, "band"),
        ({"runs": "yes"}, "runs"),
        ({"runs": 1}, "runs"),
        ({"kind": "median"}, "kind"),
        ({"confidence": 1.5}, "confidence"),
        ({"confidence": "0.9"}, "confidence"),
    ],
)
def test_bad_options_name_their_argument(kwargs, name):
    with pytest.raises(ValueError, match=f"^{name} "):
        learning_curves(tiny_rows(), **kwargs)


def test_band_label_and_bands():
    from service.analysis.curves import BANDS, band_label

    assert BANDS == ("ci95", "se", "iqr", "none")
    assert [band_label(b) for b in BANDS] == [
        "mean ± 95 % t-CI over runs", "mean ± SE", "median, IQR", "mean"]
    with pytest.raises(ValueError, match="band"):
        band_label("sd")
