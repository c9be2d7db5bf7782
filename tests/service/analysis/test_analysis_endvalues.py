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
        u = sps.mannwhitneyu(a, b, alternative="two-sided")
        assert r.mann_whitney.u == pytest.approx(u.statistic)
        assert r.mann_whitney.p == pytest.approx(u.pvalue)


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
        assert g.result.cohens_d_z.d == pytest.approx(diff.mean() / diff.std(ddof=1))
        pooled = np.sqrt((a.var(ddof=0) + b.var(ddof=0)) / 2)  # the thesis' grouped d
        assert g.result.cohens_d_pooled.d == pytest.approx((a.mean() - b.mean()) / pooled)
        assert g.result.cohens_d_pooled.d != pytest.approx(g.result.cohens_d_z.d)
        w = sps.wilcoxon(a, b, alternative="two-sided")
        assert g.result.wilcoxon.w == pytest.approx(w.statistic)
        assert g.result.wilcoxon.p == pytest.approx(w.pvalue)
        assert g.result.shapiro_differences.p == pytest.approx(sps.shapiro(diff).pvalue)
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
    assert [(g.controller, g.learner, g.variant) for g in res.groups] == [
        ("open_loop", "bo", None),
        ("open_loop", "random", None),
    ]
    assert res.per_body[0].a == ("open_loop", "bo", "")
    assert res.per_body[0].b == ("open_loop", "random", "")


def test_empty_input_is_json_safe():
    res = end_value_stats([])
    assert res.groups == [] and res.per_body == [] and res.grouped == []
    assert json.loads(json.dumps(res.to_dict(), allow_nan=False))["partial"] is False


def _holm_by_hand(p):
    """Holm written out once more, independently of the module: step-down, monotone."""
    m = len(p)
    order = sorted(range(m), key=lambda i: p[i])
    out, running = [0.0] * m, 0.0
    for k, i in enumerate(order):
        running = max(running, min(1.0, (m - k) * p[i]))
        out[i] = running
    return out


def test_holm_family_is_all_per_body_tests_of_the_analysis(grid):
    frame = grid()  # 3 bodies x 3 pairs = 9 per-body tests in one family
    res = end_value_stats(frame)
    groups = {(g.body, g.controller): np.array(g.values) for g in res.groups}
    raw_t, raw_u = [], []
    for c in res.per_body:
        a, b = groups[(c.body, c.a[0])], groups[(c.body, c.b[0])]
        raw_t.append(sps.ttest_ind(a, b).pvalue)
        raw_u.append(sps.mannwhitneyu(a, b, alternative="two-sided").pvalue)
    assert len(raw_t) == 9
    assert [c.result.t_test.p_holm for c in res.per_body] == pytest.approx(_holm_by_hand(raw_t))
    assert [c.result.mann_whitney.p_holm for c in res.per_body] == pytest.approx(
        _holm_by_hand(raw_u)
    )
    # the family really is all nine: one body alone gives smaller corrections
    spider = end_value_stats(frame[frame["body"] == "spider"])
    assert spider.per_body[0].result.t_test.p_holm < res.per_body[0].result.t_test.p_holm
    d = res.per_body[0].to_dict()
    assert d["t_test"]["p_holm"] == pytest.approx(res.per_body[0].result.t_test.p_holm)
    assert d["t_test"]["holm_stars"] == res.per_body[0].result.t_test.holm_stars
    assert d["mann_whitney"]["p_holm"] == pytest.approx(res.per_body[0].result.mann_whitney.p_holm)


def test_holm_family_of_the_grouped_tests(grid):
    res = end_value_stats(grid(bodies=("spider", "gecko", "snake", "babya")))
    raw_t = [g.result.t_test.p for g in res.grouped]
    raw_w = [g.result.wilcoxon.p for g in res.grouped]
    assert len(raw_t) == 3
    assert [g.result.t_test.p_holm for g in res.grouped] == pytest.approx(_holm_by_hand(raw_t))
    assert [g.result.wilcoxon.p_holm for g in res.grouped] == pytest.approx(_holm_by_hand(raw_w))


def test_not_enough_data_tests_are_not_in_the_family(grid):
    frame = grid()
    lone = frame[(frame["body"] == "snake") & (frame["controller"] == "imc_vanilla")]
    keep = lone["experiment_id"].iloc[0]
    frame = frame[~frame["experiment_id"].isin(set(lone["experiment_id"]) - {keep})]
    res = end_value_stats(frame)
    ok = [c for c in res.per_body if c.result.t_test.status == "ok"]
    bad = [c for c in res.per_body if c.result.t_test.status != "ok"]
    assert len(ok) == 7 and len(bad) == 2  # snake's imc_vanilla has one run
    assert [c.result.t_test.p_holm for c in ok] == pytest.approx(
        _holm_by_hand([c.result.t_test.p for c in ok])
    )
    assert "p_holm" not in bad[0].to_dict()["t_test"]
    assert bad[0].to_dict()["mann_whitney"]["status"] == NOT_ENOUGH_DATA


def _one_trial_rows(values_by_group):
    rows = []
    for (body, controller), values in values_by_group.items():
        for run, v in enumerate(values):
            rows.append(TrialRow(f"{body}-{controller}-{run}", body, controller, "bo", run, 1, v))
    return rows


def test_assumption_failures_name_the_failed_checks():
    normal = [1.0, 1.1, 0.9, 1.05, 0.95, 1.02, 0.98]
    skewed = [2.0, 2.01, 2.02, 1.99, 2.0, 2.01, 6.0]  # one outlier: not normal, wide
    rows = _one_trial_rows({("spider", "open_loop"): normal, ("spider", "imc_vanilla"): skewed})
    res = end_value_stats(rows)
    (comp,) = res.per_body
    assert comp.result.shapiro_a.p >= 0.05 and comp.result.shapiro_b.p < 0.05
    assert comp.result.f_test.p < 0.05
    failures = res.to_dict()["assumption_failures"]
    assert failures == [
        {
            "check": "shapiro_wilk",
            "scope": "group",
            "body": "spider",
            "a": {"controller": "imc_vanilla", "learner": "bo", "variant": None},
            "b": None,
            "p": pytest.approx(sps.shapiro(skewed).pvalue),
            "alpha": 0.05,
            "prefer": "mann_whitney",
        },
        {
            "check": "f_test",
            "scope": "pair",
            "body": "spider",
            "a": {"controller": "open_loop", "learner": "bo", "variant": None},
            "b": {"controller": "imc_vanilla", "learner": "bo", "variant": None},
            "p": pytest.approx(comp.result.f_test.p),
            "alpha": 0.05,
            "prefer": "mann_whitney",
        },
    ]


def test_a_group_failing_shapiro_is_listed_once():
    skewed = [2.0, 2.01, 2.02, 1.99, 2.0, 2.01, 6.0]
    spread = [1.0, 3.0, 2.0, 4.0, 5.0, 2.5, 3.5]
    rows = _one_trial_rows(
        {
            ("gecko", "open_loop"): skewed,
            ("gecko", "imc_vanilla"): spread,
            ("gecko", "imc_reservoir"): [x + 1 for x in spread],
        }
    )
    res = end_value_stats(rows)
    shapiro = [f for f in res.assumption_failures if f.check == "shapiro_wilk"]
    assert [(f.body, f.a) for f in shapiro] == [("gecko", ("open_loop", "bo", ""))]


def test_no_failures_for_well_behaved_groups():
    rows = _one_trial_rows(
        {
            ("spider", "open_loop"): [1.0, 1.1, 0.9, 1.05, 0.95, 1.02, 0.98],
            ("spider", "imc_vanilla"): [2.0, 2.1, 1.9, 2.05, 1.95, 2.02, 1.98],
        }
    )
    assert end_value_stats(rows).assumption_failures == []


def test_grouped_normality_of_differences_is_checked(grid):
    frame = grid(bodies=("spider", "gecko", "snake", "babya", "babyb", "6677"), runs=2, seed=2)
    res = end_value_stats(frame)
    grouped = [f for f in res.assumption_failures if f.scope == "grouped"]
    # on this seed the OL - IMC reservoir differences are far from normal (p ~ 0.005)
    assert [(f.a, f.b) for f in grouped] == [(("open_loop", "bo", ""), ("imc_reservoir", "bo", ""))]
    by_pair = {(g.a, g.b): g for g in res.grouped}
    assert grouped[0].p == by_pair[grouped[0].a, grouped[0].b].result.shapiro_differences.p
    assert all(f.prefer == "wilcoxon" and f.body is None for f in grouped)
    for g in res.grouped:
        a = np.array(
            [
                next(x.summary.mean for x in res.groups if (x.body, x.controller) == (b, g.a[0]))
                for b in g.bodies
            ]
        )
        b = np.array(
            [
                next(x.summary.mean for x in res.groups if (x.body, x.controller) == (b, g.b[0]))
                for b in g.bodies
            ]
        )
        assert g.result.shapiro_differences.p == pytest.approx(sps.shapiro(a - b).pvalue)


def test_stats_json_keys(grid):
    d = end_value_stats(grid()).to_dict()
    assert set(d) == {
        "partial",
        "complete_only",
        "completeness",
        "groups",
        "per_body",
        "grouped",
        "assumption_failures",
        "tracking_error",
    }
    assert set(d["per_body"][0]) == {
        "body",
        "a",
        "b",
        "t_test",
        "cohens_d",
        "mann_whitney",
        "shapiro_a",
        "shapiro_b",
        "f_test",
    }
    assert set(d["grouped"][0]) == {
        "a",
        "b",
        "bodies",
        "t_test",
        "cohens_d_pooled",
        "cohens_d_z",
        "wilcoxon",
        "shapiro_differences",
    }
    assert d["tracking_error"] == {"last_trials": 10, "groups": []}  # no such column given
