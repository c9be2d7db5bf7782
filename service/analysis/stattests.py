"""The statistical tests of thesis section 3.4, guarded for small or degenerate samples.

Every test returns either its result or :class:`NotEnoughData` with a reason, never
NaN and never an exception, so an endpoint can show a half-finished grid.

Conventions (the thesis names the tests, not every formula):

* independent t-test: Student's, equal variances (as the thesis), df = n_a + n_b - 2;
* Cohen's d (independent): (mean_a - mean_b) / pooled SD, pooled SD =
  sqrt(((n_a - 1) var_a + (n_b - 1) var_b) / (n_a + n_b - 2)), variances with ddof=1;
* paired t-test: over pairs (a_i, b_i), df = n - 1;
* Cohen's d (paired, often written d_z): mean(a - b) / sd(a - b, ddof=1);
* Cohen's d over bodies (the thesis' grouped d): the pooled form on the two samples of
  per-body means with population variances (ddof=0), as the thesis computed it,
  reported beside d_z so either can be quoted;
* F-test of variances: F = var_a / var_b, df = (n_a - 1, n_b - 1), two-sided
  p = 2 * min(P(F' <= F), P(F' >= F)), capped at 1;
* Shapiro-Wilk: needs n >= 3;
* Mann-Whitney U (beside the independent t-test) and Wilcoxon signed-rank (beside the
  paired one): two-sided, as scipy computes them, for when normality is doubtful;
* Holm-Bonferroni: step-down adjusted p over a family of tests (``holm``); a test
  carries ``p_holm`` once its family is known, None before.

d keeps its sign (positive: a larger than b). A group with n < 2 or zero variance
(range within 1e-10 of the magnitude of its values)
makes the tests that involve it "not enough data" (a t or an F of a constant sample
is not a measurement of a spread); for the paired tests it is the differences that
need n >= 2 and a non-zero spread.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any, TypeVar

import numpy as np
from scipy import stats as sps

from .jsonsafe import fields_dict

NOT_ENOUGH_DATA = "not enough data"


@dataclass(frozen=True)
class NotEnoughData:
    """A statistic that cannot be computed from the data at hand, and why."""

    reason: str
    status: str = NOT_ENOUGH_DATA

    def to_dict(self) -> dict[str, Any]:
        return {"status": self.status, "reason": self.reason}


@dataclass(frozen=True)
class Summary:
    """n, mean and sample SD (ddof=1; None below two values) of one group."""

    n: int
    mean: float | None
    std: float | None

    def to_dict(self) -> dict[str, Any]:
        return fields_dict(self)


@dataclass(frozen=True)
class TTest:
    """A t-test result; ``stars`` is "", "*" (p < 0.05) or "**" (p < 0.01)."""

    t: float
    df: int
    p: float
    stars: str
    p_holm: float | None = None
    holm_stars: str = ""
    status: str = "ok"

    def to_dict(self) -> dict[str, Any]:
        return fields_dict(self)


@dataclass(frozen=True)
class EffectSize:
    """Cohen's d (see the module docstring for the independent and paired forms)."""

    d: float
    status: str = "ok"

    def to_dict(self) -> dict[str, Any]:
        return fields_dict(self)


@dataclass(frozen=True)
class FTest:
    """F-test of equal variances, F = var_a / var_b, two-sided p."""

    f: float
    df1: int
    df2: int
    p: float
    status: str = "ok"

    def to_dict(self) -> dict[str, Any]:
        return fields_dict(self)


@dataclass(frozen=True)
class ShapiroWilk:
    """Shapiro-Wilk test of normality of one group."""

    w: float
    p: float
    status: str = "ok"

    def to_dict(self) -> dict[str, Any]:
        return fields_dict(self)


@dataclass(frozen=True)
class MannWhitney:
    """Two-sided Mann-Whitney U test; ``u`` is the U statistic of sample a."""

    u: float
    p: float
    stars: str
    p_holm: float | None = None
    holm_stars: str = ""
    status: str = "ok"

    def to_dict(self) -> dict[str, Any]:
        return fields_dict(self)


@dataclass(frozen=True)
class Wilcoxon:
    """Two-sided Wilcoxon signed-rank test of the paired differences a - b."""

    w: float
    n: int
    p: float
    stars: str
    p_holm: float | None = None
    holm_stars: str = ""
    status: str = "ok"

    def to_dict(self) -> dict[str, Any]:
        return fields_dict(self)


def stars(p: float | None) -> str:
    """Significance stars as in the thesis' figures: ** p < 0.01, * p < 0.05."""
    if p is None or not np.isfinite(p):
        return ""
    if p < 0.01:
        return "**"
    if p < 0.05:
        return "*"
    return ""


def _array(values: Any) -> np.ndarray:
    return np.asarray(values, dtype=float).ravel()


ZERO_SPREAD_RTOL = 1e-10


def _constant(x: np.ndarray) -> bool:
    """No spread, up to rounding: the range is within 1e-10 of the values' magnitude
    (x - y of two constants is rarely exactly constant in floating point)."""
    if not x.size:
        return False
    return bool(np.ptp(x) <= ZERO_SPREAD_RTOL * np.max(np.abs(x)))


def _check_groups(**groups: np.ndarray) -> NotEnoughData | None:
    for name, x in groups.items():
        if x.size < 2:
            return NotEnoughData(f"group {name} has n={x.size} (needs n >= 2)")
        if _constant(x):
            return NotEnoughData(f"group {name} has zero variance")
    return None


def summary(values: Any) -> Summary:
    """n, mean and SD of the finite values of a sample (mean None when there are none,
    SD None below two)."""
    x = _array(values)
    x = x[np.isfinite(x)]
    mean = float(np.mean(x)) if x.size else None
    std = float(np.std(x, ddof=1)) if x.size >= 2 else None
    return Summary(n=int(x.size), mean=mean, std=std)


def independent_t(a: Any, b: Any) -> TTest | NotEnoughData:
    """Student's independent-samples t-test (equal variances), a minus b."""
    xa, xb = _array(a), _array(b)
    if (bad := _check_groups(a=xa, b=xb)) is not None:
        return bad
    res = sps.ttest_ind(xa, xb, equal_var=True)
    p = float(res.pvalue)
    return TTest(t=float(res.statistic), df=int(xa.size + xb.size - 2), p=p, stars=stars(p))


def cohens_d(a: Any, b: Any, ddof: int = 1) -> EffectSize | NotEnoughData:
    """Cohen's d with the pooled SD, (mean_a - mean_b) / s_pooled.

    ``ddof=1`` (the default) pools the sample variances; ``ddof=0`` pools the
    population variances, ``sqrt((n_a var_a + n_b var_b) / (n_a + n_b))``, which is how
    the thesis computed its grouped d (it reproduces Table 5's 1.24 from its per-body
    rows; the sample form gives 1.14).
    """
    xa, xb = _array(a), _array(b)
    if (bad := _check_groups(a=xa, b=xb)) is not None:
        return bad
    na, nb = xa.size, xb.size
    pooled = np.sqrt(
        ((na - ddof) * np.var(xa, ddof=ddof) + (nb - ddof) * np.var(xb, ddof=ddof))
        / (na + nb - 2 * ddof)
    )
    return EffectSize(d=float((np.mean(xa) - np.mean(xb)) / pooled))


def _diffs(a: Any, b: Any) -> np.ndarray | NotEnoughData:
    xa, xb = _array(a), _array(b)
    if xa.size != xb.size:
        raise ValueError("paired samples must have the same length")
    diff = xa - xb
    if diff.size < 2:
        return NotEnoughData(f"{diff.size} pair(s) (needs >= 2)")
    if _constant(diff):
        return NotEnoughData("the paired differences have zero variance")
    return diff


def paired_t(a: Any, b: Any) -> TTest | NotEnoughData:
    """Paired-samples t-test over (a_i, b_i), a minus b, df = n - 1."""
    diff = _diffs(a, b)
    if isinstance(diff, NotEnoughData):
        return diff
    res = sps.ttest_rel(_array(a), _array(b))
    p = float(res.pvalue)
    return TTest(t=float(res.statistic), df=int(diff.size - 1), p=p, stars=stars(p))


def paired_d(a: Any, b: Any) -> EffectSize | NotEnoughData:
    """Cohen's d for paired samples: mean of the differences / their SD (ddof=1)."""
    diff = _diffs(a, b)
    if isinstance(diff, NotEnoughData):
        return diff
    return EffectSize(d=float(np.mean(diff) / np.std(diff, ddof=1)))


def mann_whitney(a: Any, b: Any) -> MannWhitney | NotEnoughData:
    """Two-sided Mann-Whitney U test; needs n >= 2 per group and not all values equal."""
    xa, xb = _array(a), _array(b)
    for name, x in (("a", xa), ("b", xb)):
        if x.size < 2:
            return NotEnoughData(f"group {name} has n={x.size} (needs n >= 2)")
    if _constant(np.concatenate([xa, xb])):
        return NotEnoughData("all values of both groups are equal")
    res = sps.mannwhitneyu(xa, xb, alternative="two-sided")
    p = float(res.pvalue)
    if not np.isfinite(p):
        return NotEnoughData("the Mann-Whitney U test is undefined for these samples")
    return MannWhitney(u=float(res.statistic), p=p, stars=stars(p))


def wilcoxon_signed_rank(a: Any, b: Any) -> Wilcoxon | NotEnoughData:
    """Two-sided Wilcoxon signed-rank test over (a_i, b_i); zero differences are dropped
    (scipy's default), so it needs two non-zero differences."""
    xa, xb = _array(a), _array(b)
    if xa.size != xb.size:
        raise ValueError("paired samples must have the same length")
    nonzero = int(np.count_nonzero(xa - xb))
    if nonzero < 2:
        return NotEnoughData(f"{nonzero} non-zero paired difference(s) (needs >= 2)")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        res = sps.wilcoxon(xa, xb, alternative="two-sided")
    p = float(res.pvalue)
    if not np.isfinite(p):
        return NotEnoughData("the Wilcoxon signed-rank test is undefined for these pairs")
    return Wilcoxon(w=float(res.statistic), n=nonzero, p=p, stars=stars(p))


def holm(pvalues: Sequence[float]) -> list[float]:
    """Holm-Bonferroni adjusted p-values, in the order given: the k-th smallest p times
    (m - k + 1), made non-decreasing in that order and capped at 1."""
    p = np.asarray(pvalues, dtype=float).ravel()
    if p.size and (not np.isfinite(p).all() or (p < 0).any() or (p > 1).any()):
        raise ValueError("p-values must be finite and within [0, 1]")
    m = p.size
    order = np.argsort(p, kind="stable")
    adjusted = np.maximum.accumulate((m - np.arange(m)) * p[order])
    out = np.empty(m)
    out[order] = np.minimum(adjusted, 1.0)
    return out.tolist()


HolmTest = TypeVar("HolmTest", TTest, MannWhitney, Wilcoxon)


def with_holm(tests: Sequence[HolmTest | NotEnoughData]) -> list[HolmTest | NotEnoughData]:
    """The family's tests with ``p_holm`` and ``holm_stars`` set; the "not enough data"
    ones are not part of the family and come back as they are."""
    done = [i for i, t in enumerate(tests) if not isinstance(t, NotEnoughData)]
    adjusted = holm([tests[i].p for i in done])
    out = list(tests)
    for i, p in zip(done, adjusted, strict=True):
        out[i] = replace(tests[i], p_holm=p, holm_stars=stars(p))
    return out


def shapiro(values: Any) -> ShapiroWilk | NotEnoughData:
    """Shapiro-Wilk normality test; needs n >= 3 and a non-constant sample."""
    x = _array(values)
    if x.size < 3:
        return NotEnoughData(f"n={x.size} (Shapiro-Wilk needs n >= 3)")
    if _constant(x):
        return NotEnoughData("zero variance")
    res = sps.shapiro(x)
    return ShapiroWilk(w=float(res.statistic), p=float(res.pvalue))


def f_test(a: Any, b: Any) -> FTest | NotEnoughData:
    """Two-sided F-test of equal variances, F = var_a / var_b."""
    xa, xb = _array(a), _array(b)
    if (bad := _check_groups(a=xa, b=xb)) is not None:
        return bad
    f = float(np.var(xa, ddof=1) / np.var(xb, ddof=1))
    df1, df2 = int(xa.size - 1), int(xb.size - 1)
    p = float(min(1.0, 2.0 * min(sps.f.cdf(f, df1, df2), sps.f.sf(f, df1, df2))))
    return FTest(f=f, df1=df1, df2=df2, p=p)


@dataclass(frozen=True)
class Comparison:
    """Two independent samples compared as the thesis does within one body, with the
    Mann-Whitney U test beside the t-test for when the assumption checks fail."""

    a: Summary
    b: Summary
    t_test: TTest | NotEnoughData
    cohens_d: EffectSize | NotEnoughData
    mann_whitney: MannWhitney | NotEnoughData
    shapiro_a: ShapiroWilk | NotEnoughData
    shapiro_b: ShapiroWilk | NotEnoughData
    f_test: FTest | NotEnoughData

    def to_dict(self) -> dict[str, Any]:
        return fields_dict(self)


def compare_independent(a: Any, b: Any) -> Comparison:
    """t-test, Cohen's d, Mann-Whitney U, Shapiro-Wilk of each sample and the F-test."""
    return Comparison(
        a=summary(a),
        b=summary(b),
        t_test=independent_t(a, b),
        cohens_d=cohens_d(a, b),
        mann_whitney=mann_whitney(a, b),
        shapiro_a=shapiro(a),
        shapiro_b=shapiro(b),
        f_test=f_test(a, b),
    )


@dataclass(frozen=True)
class PairedComparison:
    """Two paired samples (one value per body) compared with a paired t-test.

    Both Cohen's d forms are kept, named: ``cohens_d_pooled`` (the thesis' grouped d,
    pooled SD of the two samples) and ``cohens_d_z`` (mean / SD of the differences).
    """

    a: Summary
    b: Summary
    t_test: TTest | NotEnoughData
    cohens_d_pooled: EffectSize | NotEnoughData
    cohens_d_z: EffectSize | NotEnoughData
    wilcoxon: Wilcoxon | NotEnoughData
    shapiro_differences: ShapiroWilk | NotEnoughData

    def to_dict(self) -> dict[str, Any]:
        return fields_dict(self)


def compare_paired(a: Any, b: Any) -> PairedComparison:
    """Paired t-test, both Cohen's d forms, Wilcoxon signed-rank and the normality of
    the differences, with the summaries of both samples."""
    t_test = paired_t(a, b)  # first: it refuses samples of different lengths
    return PairedComparison(
        a=summary(a),
        b=summary(b),
        t_test=t_test,
        cohens_d_pooled=cohens_d(a, b, ddof=0),
        cohens_d_z=paired_d(a, b),
        wilcoxon=wilcoxon_signed_rank(a, b),
        shapiro_differences=shapiro(_array(a) - _array(b)),
    )
