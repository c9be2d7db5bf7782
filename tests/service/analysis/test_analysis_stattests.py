"""The statistical primitives against scipy and hand-computed values."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy import stats as sps

from service.analysis.stattests import (
    NOT_ENOUGH_DATA,
    EffectSize,
    FTest,
    MannWhitney,
    NotEnoughData,
    ShapiroWilk,
    TTest,
    Wilcoxon,
    cohens_d,
    compare_independent,
    compare_paired,
    f_test,
    holm,
    independent_t,
    mann_whitney,
    paired_d,
    paired_t,
    shapiro,
    stars,
    summary,
    wilcoxon_signed_rank,
    with_holm,
)

A = np.array([0.81, 1.20, 0.35, 1.72, 0.64, 0.98, 1.41, 0.22, 0.77, 1.05])
B = np.array([1.65, 2.10, 0.90, 3.05, 1.12, 2.44, 0.60, 1.98, 2.71, 1.33, 1.80])
P1 = np.array([0.77, 0.50, 1.10, 0.31, 0.95, 0.62])
P2 = np.array([0.98, 0.36, 1.45, 0.52, 1.30, 0.70])


def test_independent_t_matches_scipy_student():
    res = independent_t(A, B)
    ref = sps.ttest_ind(A, B, equal_var=True)
    assert isinstance(res, TTest)
    assert res.t == pytest.approx(ref.statistic, rel=1e-12)
    assert res.p == pytest.approx(ref.pvalue, rel=1e-12)
    assert res.df == len(A) + len(B) - 2 == 19
    # Welch's p differs on these data: the test must be Student's.
    assert res.p != pytest.approx(sps.ttest_ind(A, B, equal_var=False).pvalue, rel=1e-6)
    assert res.stars == stars(ref.pvalue)


def test_cohens_d_pooled_by_hand():
    na, nb = len(A), len(B)
    va = sum((x - A.mean()) ** 2 for x in A) / (na - 1)
    vb = sum((x - B.mean()) ** 2 for x in B) / (nb - 1)
    pooled = ((((na - 1) * va) + ((nb - 1) * vb)) / (na + nb - 2)) ** 0.5
    res = cohens_d(A, B)
    assert isinstance(res, EffectSize)
    assert res.d == pytest.approx((A.mean() - B.mean()) / pooled, rel=1e-12)
    assert res.d < 0
    assert cohens_d(B, A).d == pytest.approx(-res.d)


def test_paired_t_matches_scipy():
    res = paired_t(P1, P2)
    ref = sps.ttest_rel(P1, P2)
    assert res.t == pytest.approx(ref.statistic, rel=1e-12)
    assert res.p == pytest.approx(ref.pvalue, rel=1e-12)
    assert res.df == len(P1) - 1 == 5


def test_paired_d_is_mean_diff_over_sd_diff():
    diff = P1 - P2
    mean = sum(diff) / len(diff)
    sd = (sum((x - mean) ** 2 for x in diff) / (len(diff) - 1)) ** 0.5
    assert paired_d(P1, P2).d == pytest.approx(mean / sd, rel=1e-12)


def test_shapiro_matches_scipy():
    res = shapiro(A)
    ref = sps.shapiro(A)
    assert isinstance(res, ShapiroWilk)
    assert res.w == pytest.approx(ref.statistic, rel=1e-12)
    assert res.p == pytest.approx(ref.pvalue, rel=1e-12)


def test_f_test_two_sided_from_f_distribution():
    res = f_test(A, B)
    va, vb = np.var(A, ddof=1), np.var(B, ddof=1)
    f = va / vb
    expected = 2 * min(sps.f.cdf(f, 9, 10), sps.f.sf(f, 9, 10))
    assert isinstance(res, FTest)
    assert res.f == pytest.approx(f, rel=1e-12)
    assert (res.df1, res.df2) == (9, 10)
    assert res.p == pytest.approx(expected, rel=1e-12)
    # two-sided: swapping the groups inverts F and keeps p
    swapped = f_test(B, A)
    assert swapped.f == pytest.approx(1 / f)
    assert swapped.p == pytest.approx(res.p, rel=1e-9)
    assert f_test(A, A * 1.0000001).p == pytest.approx(1.0, abs=1e-6)


@pytest.mark.parametrize(
    ("p", "expected"),
    [
        (0.2, ""),
        (0.05, ""),
        (0.0499, "*"),
        (0.01, "*"),
        (0.0099, "**"),
        (None, ""),
        (float("nan"), ""),
    ],
)
def test_stars(p, expected):
    assert stars(p) == expected


def test_not_enough_data_for_n1():
    one = [1.3]
    for res in (independent_t(one, A), cohens_d(A, one), f_test(one, A), shapiro([1.0, 2.0])):
        assert isinstance(res, NotEnoughData)
        assert res.to_dict()["status"] == NOT_ENOUGH_DATA
        assert res.to_dict()["reason"]
    assert isinstance(paired_t([1.0], [2.0]), NotEnoughData)
    assert isinstance(independent_t([], A), NotEnoughData)


def test_not_enough_data_for_zero_variance():
    flat = [0.4, 0.4, 0.4, 0.4]
    for res in (independent_t(flat, A), cohens_d(flat, A), f_test(A, flat), shapiro(flat)):
        assert isinstance(res, NotEnoughData)
        assert "zero variance" in res.reason
    # paired: the differences are what must vary
    assert isinstance(paired_t(P1, P1 + 0.25), NotEnoughData)
    assert isinstance(paired_d(P1, P1 + 0.25), NotEnoughData)


def test_paired_length_mismatch_is_an_error():
    with pytest.raises(ValueError):
        paired_t(P1, P2[:-1])


def test_comparisons_are_json_safe():
    both = [
        compare_independent(A, B),
        compare_independent([1.0], [2.0, 2.0]),
        compare_paired(P1, P2),
        compare_paired([1.0], [2.0]),
    ]
    for comp in both:
        text = json.dumps(comp.to_dict(), allow_nan=False)
        assert "NaN" not in text
    bad = compare_independent([1.0], [2.0, 2.0]).to_dict()
    assert bad["t_test"]["status"] == NOT_ENOUGH_DATA
    assert bad["a"] == {"n": 1, "mean": 1.0, "std": None}


def test_summary():
    s = summary(A)
    assert (s.n, s.mean, s.std) == (10, pytest.approx(A.mean()), pytest.approx(A.std(ddof=1)))
    assert summary([]).to_dict() == {"n": 0, "mean": None, "std": None}


def test_mann_whitney_matches_scipy_two_sided():
    res = mann_whitney(A, B)
    ref = sps.mannwhitneyu(A, B, alternative="two-sided")
    assert isinstance(res, MannWhitney)
    assert res.u == pytest.approx(ref.statistic, rel=1e-12)
    assert res.p == pytest.approx(ref.pvalue, rel=1e-12)
    assert res.p != pytest.approx(sps.mannwhitneyu(A, B, alternative="less").pvalue)
    assert res.stars == stars(ref.pvalue)
    assert res.p_holm is None  # no family yet


def test_mann_whitney_accepts_one_constant_group():
    # ranks need no spread within a group, unlike the t-test
    res = mann_whitney([1.25, 1.25, 1.25], [1.0, 2.0, 3.0])
    assert res.p == pytest.approx(sps.mannwhitneyu([1.25] * 3, [1.0, 2.0, 3.0]).pvalue)
    assert isinstance(independent_t([1.25, 1.25, 1.25], [1.0, 2.0, 3.0]), NotEnoughData)


def test_wilcoxon_matches_scipy_two_sided():
    res = wilcoxon_signed_rank(P1, P2)
    ref = sps.wilcoxon(P1, P2, alternative="two-sided")
    assert isinstance(res, Wilcoxon)
    assert res.w == pytest.approx(ref.statistic)
    assert res.p == pytest.approx(ref.pvalue, rel=1e-12)
    assert res.n == 6
    # with a zero difference scipy drops it; so do we
    q = P2.copy()
    q[0] = P1[0]
    dropped = wilcoxon_signed_rank(P1, q)
    assert dropped.n == 5
    assert dropped.p == pytest.approx(sps.wilcoxon(P1, q).pvalue)


def test_rank_tests_not_enough_data():
    for res in (
        mann_whitney([1.0], A),
        mann_whitney(A, []),
        mann_whitney([2.0, 2.0], [2.0, 2.0, 2.0]),
        wilcoxon_signed_rank([1.0], [2.0]),
        wilcoxon_signed_rank(P1, P1),
        wilcoxon_signed_rank([1.0, 2.0, 3.0], [0.0, 2.0, 3.0]),
    ):
        assert isinstance(res, NotEnoughData)
        assert res.reason
    with pytest.raises(ValueError):
        wilcoxon_signed_rank(P1, P2[:-1])


def test_holm_hand_computed():
    assert holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    # sorted 0.01, 0.04, 0.2, 0.6 times 4, 3, 2, 1 -> 0.04, 0.12, 0.4, 0.6
    assert holm([0.2, 0.6, 0.01, 0.04]) == pytest.approx([0.4, 0.6, 0.04, 0.12])
    # monotone: a larger raw p never gets a smaller adjusted one; capped at 1
    assert holm([0.3, 0.02, 0.5]) == pytest.approx([0.6, 0.06, 0.6])
    assert holm([0.6, 0.7]) == pytest.approx([1.0, 1.0])
    assert holm([0.03]) == pytest.approx([0.03])
    assert holm([]) == []


def test_holm_properties():
    rng = np.random.default_rng(3)
    for m in (2, 5, 18):
        p = rng.uniform(0, 0.2, m)
        adj = np.array(holm(p))
        assert (adj >= p - 1e-15).all() and (adj <= 1).all()
        order = np.argsort(p)
        assert (np.diff(adj[order]) >= -1e-15).all()
        assert adj[order[0]] == pytest.approx(min(1.0, m * p[order[0]]))
        perm = rng.permutation(m)
        assert np.array(holm(p[perm])) == pytest.approx(adj[perm])
    with pytest.raises(ValueError):
        holm([0.1, float("nan")])
    with pytest.raises(ValueError):
        holm([1.5])


def test_holm_step_down_by_hand_with_ties():
    # Sorted: 0.001*6, 0.013*5, 0.04*4, 0.04*3 -> kept monotone at 0.16, 0.2*2, 0.7*1.
    p = [0.001, 0.2, 0.013, 0.04, 0.04, 0.7]
    assert holm(p) == pytest.approx([0.006, 0.4, 0.065, 0.16, 0.16, 0.7])


def test_with_holm_leaves_not_enough_data_out_of_the_family():
    t1, t2 = independent_t(A, B), independent_t(A, A + 0.1 * np.arange(10))
    bad = independent_t([1.0], A)
    out = with_holm([t1, bad, t2])
    assert out[1] is bad
    expected = holm([t1.p, t2.p])  # a family of two, not three
    assert (out[0].p_holm, out[2].p_holm) == (
        pytest.approx(expected[0]),
        pytest.approx(expected[1]),
    )
    assert out[0].holm_stars == stars(expected[0])
    assert out[0].p == t1.p  # the raw p stays
    assert out[0].to_dict()["p_holm"] == pytest.approx(expected[0])


def test_compare_paired_reports_both_d_forms():
    res = compare_paired(P1, P2)
    pooled = np.sqrt((P1.var(ddof=0) + P2.var(ddof=0)) / 2)  # the thesis' grouped d
    assert res.cohens_d_pooled.d == pytest.approx((P1.mean() - P2.mean()) / pooled, rel=1e-12)
    assert res.cohens_d_pooled.d == pytest.approx(cohens_d(P1, P2, ddof=0).d)
    n = P1.size
    assert cohens_d(P1, P2, ddof=0).d == pytest.approx(cohens_d(P1, P2).d * np.sqrt(n / (n - 1)))
    assert res.cohens_d_z.d == pytest.approx(paired_d(P1, P2).d)
    assert abs(res.cohens_d_pooled.d - res.cohens_d_z.d) > 0.1
    assert res.wilcoxon.p == pytest.approx(sps.wilcoxon(P1, P2).pvalue)
    assert res.shapiro_differences.p == pytest.approx(sps.shapiro(P1 - P2).pvalue)
    assert set(res.to_dict()) == {
        "a",
        "b",
        "t_test",
        "cohens_d_pooled",
        "cohens_d_z",
        "wilcoxon",
        "shapiro_differences",
    }


def test_compare_independent_carries_mann_whitney():
    d = compare_independent(A, B).to_dict()
    assert d["mann_whitney"]["p"] == pytest.approx(sps.mannwhitneyu(A, B).pvalue)
    assert set(d["t_test"]) == {"t", "df", "p", "stars", "p_holm", "holm_stars", "status"}
