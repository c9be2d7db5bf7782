"""End-value statistics: per body against scipy, grouped paired over bodies, degenerate groups."""

from __future__ import annotations

import json
from itertools import combinations

import numpy as np
import pandas as pd
import pytest
from scipy import stats as sps

from service.analysis.endvalues import end_value_stats
from service.analysis.rows import TrialRow
from service.analysis.stattests import NOT_ENOUGH_DATA, NotEnoughData


def expected_ends(frame):
    return frame.groupby("experiment_id")["fitness"].max()


def test_end_values_are_best_fitness_per_experiment(grid):
    frame = grid()
    res = end_value_stats(frame, trials_total=8)
    ends = expected_ends(frame)
    assert res.partial is False
    assert len(res.groups) == 9
    for g in res.groups:
        assert g.values == pytest.approx([ends[e] for e in g.experiment_ids])
        assert g.summary.n == 5
        assert g.summary.mean == pytest.approx(np.mean(g.values))
        assert g.summary.std == pytest.approx(np.std(g.values, ddof=1))


def test_per_body_comparisons_match_scipy(grid):
    frame = grid()
    res = end_value_stats(frame)
    groups = {(g.body, g.controller): np.array(g.values) for g in res.groups}
    assert len(res.per_body) == 3 * 3  # three pairs in each of three bodies
    pairs = [(c.body, c.a[0], c.b[0]) for c in res.per_body]
    assert pairs[:3] == [
        ("spider", "open_loop", "imc_vanilla"),
        ("spider", "open_loop", "imc_reservoir"),
        ("spider", "imc_vanilla", "imc_reservoir"),
    ]
    for comp in res.per_body:
        a, b = groups[(comp.body, comp.a[0])], groups[(comp.body, comp.b[0])]
        r = comp.result
        ref = sps.ttest_ind(a, b, equal_var=True)
        assert r.t_test.t == pytest.approx(ref.statistic)
        assert r.t_test.p == pytest.approx(ref.pvalue)
        assert r.t_test.df == 8
        pooled = np.sqrt((4 * a.var(ddof=1) + 4 * b.var(ddof=1)) / 8)
        assert r.cohens_d.d == pytest.approx((a.mean() - b.mean()) / pooled)
        assert r.shapiro_a.p == pytest.approx(sps.shapiro(a).pvalue)
        assert r.shapiro_b.p == pytest.approx(sps.shapiro(b).pvalue)
        f = a.var(ddof=1) / b.var(ddof=1)
        assert r.f_test.f == pytest.approx(f)
        assert r.f_test.p == pytest.approx(2 * min(sps.f.cdf(f, 4, 4), sps.f.sf(f, 4, 4)))


def test_grouped_comparison_is_paired_over_body_means(grid):
    frame = grid(bodies=("spider", "gecko", "snake", "babya"))
    res = end_value_stats(frame)
    means = {(g.body, g.controller): g.summary.mean for g in res.groups}
    bodies = ["spider", "gecko", "snake", "babya"]
    controllers = ["open_loop", "imc_vanilla", "imc_reservoir"]
    assert [(g.a[0], g.b[0]) for g in res.grouped] == list(combinations(controllers, 2))
    for g in res.grouped:
        assert g.bodies == bodies
        a = np.array([means[(b, g.a[0])] for b in bodies])
        b = np.array([means[(b, g.b[0])] for b in bodies])
        ref = sps.ttest_rel(a, b)
        assert g.result.t_test.t == pytest.approx(ref.statistic)
        assert g.result.t_test.p == pytest.approx(ref.pvalue)
        assert g.result.t_test.df == 3
        diff = a - b
        assert g.result.cohens_d.d == pytest.approx(diff.mean() / diff.std(ddof=1))
        assert g.result.a.mean == pytest.approx(a.mean())
        assert g.result.a.std == pytest.approx(a.std(ddof=1))


def test_grouped_uses_only_bodies_with_both_conditions(grid):
    frame = grid()
    frame = frame[~((frame["body"] == "snake") & (frame["controller"] == "imc_vanilla"))]
    res = end_value_stats(frame)
    by_pair = {(g.a[0], g.b[0]): g for g in res.grouped}
    assert by_pair[("open_loop", "imc_vanilla")].bodies == ["spider", "gecko"]
    assert by_pair[("open_loop", "imc_reservoir")].bodies == ["spider", "gecko", "snake"]


def test_group_with_one_run_reports_not_enough_data():
    rows = [TrialRow(f"a{r}", "spider", "open_loop", "bo", r, 1, 0.5 + 0.1 * r) for r in range(4)]
    rows.append(TrialRow("b0", "spider", "imc_reservoir", "bo", 0, 1, 0.9))
    res = end_value_stats(rows)
    (comp,) = res.per_body
    for entry in ("t_test", "cohens_d", "f_test", "shapiro_b"):
        assert isinstance(getattr(comp.result, entry), NotEnoughData)
    assert comp.result.shapiro_a.status == "ok"
    d = comp.to_dict()
    assert d["t_test"] == {"status": NOT_ENOUGH_DATA, "reason": "group b has n=1 (needs n >= 2)"}
    assert d["b"]["std"] is None
    # one body only: the grouped paired test has one pair
    assert res.grouped[0].to_dict()["t_test"]["status"] == NOT_ENOUGH_DATA
    json.dumps(res.to_dict(), allow_nan=False)


def test_zero_variance_group_reports_not_enough_data():
    rows = [TrialRow(f"a{r}", "gecko", "open_loop", "bo", r, 1, 1.25) for r in range(3)]
    rows += [TrialRow(f"b{r}", "gecko", "imc_vanilla", "bo", r, 1, 1.0 + r) for r in range(3)]
    (comp,) = end_value_stats(rows).per_body
    assert comp.to_dict()["t_test"]["status"] == NOT_ENOUGH_DATA
    assert "zero variance" in comp.result.f_test.reason
    assert "zero variance" in comp.result.shapiro_a.reason
    assert comp.result.shapiro_b.status == "ok"


def test_partial_grid_and_complete_only(grid):
    frame = grid()
    short = frame[~((frame["experiment_id"] == "e1") & (frame["number"] > 3))]
    res = end_value_stats(short, trials_total=8)
    assert res.partial is True
    assert res.groups[0].summary.n == 5
    only = end_value_stats(short, trials_total=8, complete_only=True)
    assert only.partial is True and only.complete_only is True
    assert only.groups[0].summary.n == 4
    assert "e1" not in only.groups[0].experiment_ids


def test_two_learners_are_separate_conditions(grid):
    frame = grid(bodies=("spider",), controllers=("open_loop",))
    other = frame.assign(
        learner="random", experiment_id="r" + frame["experiment_id"], fitness=frame["fitness"] / 2
    )
    res = end_value_stats(pd.concat([frame, other]))
    assert [(g.controller, g.learner) for g in res.groups] == [
        ("open_loop", "bo"),
        ("open_loop", "random"),
    ]
    assert res.per_body[0].a == ("open_loop", "bo") and res.per_body[0].b == ("open_loop", "random")


def test_empty_input_is_json_safe():
    res = end_value_stats([])
    assert res.groups == [] and res.per_body == [] and res.grouped == []
    assert json.loads(json.dumps(res.to_dict(), allow_nan=False))["partial"] is False
