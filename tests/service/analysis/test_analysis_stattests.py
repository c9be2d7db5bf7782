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
    NotEnoughData,
    ShapiroWilk,
    TTest,
    cohens_d,
    compare_independent,
    compare_paired,
    f_test,
    independent_t,
    paired_d,
    paired_t,
    shapiro,
    stars,
    summary,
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
