"""Retest analysis: delta sign, per-body and grouped delta-fitness tests against scipy."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy import stats as sps

from service.analysis.retest import retest_analysis
from service.analysis.rows import RetestRow


def test_delta_is_noisy_minus_original(retest_rows):
    rows = retest_rows()
    res = retest_analysis(rows)
    by_id = {r["experiment_id"]: r for r in rows}
    assert len(res.experiments) == len(rows)
    for e in res.experiments:
        r = by_id[e.experiment_id]
        for m in ("fitness", "d_dir", "d_dev"):
            assert e.delta[m] == pytest.approx(r[f"noisy_{m}"] - r[f"original_{m}"])
        assert e.delta["fitness"] < 0  # the fixture's noise always costs fitness
    assert res.experiments[0].run == 0


def test_per_body_delta_comparison_matches_scipy(retest_rows):
    rows = retest_rows()
    res = retest_analysis(rows)
    assert [c.body for c in res.per_body] == ["spider", "gecko", "snake"]
    for comp in res.per_body:
        assert (comp.a[0], comp.b[0]) == ("open_loop", "imc_reservoir")

        def deltas(controller, body=comp.body):
            return np.array(
                [
                    r["noisy_fitness"] - r["original_fitness"]
                    for r in rows
                    if r["body"] == body and r["controller"] == controller
                ]
            )

        a, b = deltas("open_loop"), deltas("imc_reservoir")
        ref = sps.ttest_ind(a, b, equal_var=True)
        assert comp.result.t_test.t == pytest.approx(ref.statistic)
        assert comp.result.t_test.p == pytest.approx(ref.pvalue)
        assert comp.result.t_test.df == 10
        pooled = np.sqrt((a.var(ddof=1) + b.var(ddof=1)) / 2)  # equal n
        assert comp.result.cohens_d.d == pytest.approx((a.mean() - b.mean()) / pooled)
        assert comp.result.a.mean == pytest.approx(a.mean())


def test_grouped_delta_is_paired_over_body_means(retest_rows):
    rows = retest_rows()
    res = retest_analysis(rows)
    (g,) = res.grouped
    bodies = ["spider", "gecko", "snake"]
    assert g.bodies == bodies

    def body_mean(body, controller):
        return np.mean(
            [
                r["noisy_fitness"] - r["original_fitness"]
                for r in rows
                if r["body"] == body and r["controller"] == controller
            ]
        )

    a = np.array([body_mean(b, "open_loop") for b in bodies])
    b = np.array([body_mean(b, "imc_reservoir") for b in bodies])
    ref = sps.ttest_rel(a, b)
    assert g.result.t_test.p == pytest.approx(ref.pvalue)
    assert g.result.t_test.df == 2
    assert g.result.cohens_d_z.d == pytest.approx((a - b).mean() / (a - b).std(ddof=1))
    pooled = np.sqrt((a.var(ddof=0) + b.var(ddof=0)) / 2)
    assert g.result.cohens_d_pooled.d == pytest.approx((a.mean() - b.mean()) / pooled)


def test_metric_summaries(retest_rows):
    res = retest_analysis(retest_rows())
    assert len(res.metrics) == 3 * 2 * 3
    m = res.metrics[0]
    assert (m.body, m.controller, m.metric) == ("spider", "open_loop", "fitness")
    assert m.delta.mean == pytest.approx(m.noisy.mean - m.original.mean)


def test_retest_rows_and_not_enough_data():
    rows = [
        RetestRow("x1", "babyb", "open_loop", "bo", 1.0, 1.0, 0.1, 0.5, 0.8, 0.3),
        RetestRow("x2", "babyb", "imc_reservoir", "bo", 1.0, 1.0, 0.1, 0.9, 0.9, 0.2),
    ]
    res = retest_analysis(rows)
    assert res.experiments[0].run is None
    d = res.to_dict()
    assert d["per_body"][0]["t_test"]["status"] == "not enough data"
    assert d["grouped"][0]["t_test"]["status"] == "not enough data"
    json.dumps(d, allow_nan=False)


def test_empty_and_inconsistent_rows():
    assert retest_analysis([]).experiments == []
    assert retest_analysis([]).to_dict()["per_body"] == []
    a = RetestRow("x1", "babyb", "open_loop", "bo", 1.0, 1.0, 0.1, 0.5, 0.8, 0.3)
    b = RetestRow("x1", "babyb", "imc_reservoir", "bo", 1.0, 1.0, 0.1, 0.7, 0.9, 0.2)
    with pytest.raises(ValueError):
        retest_analysis([a, b])


def test_replays_of_one_experiment_are_averaged():
    rows = [
        RetestRow("x1", "babyb", "open_loop", "bo", 1.0, 1.0, 0.1, 0.5, 0.8, 0.3, run=2),
        RetestRow("x1", "babyb", "open_loop", "bo", 1.0, 1.0, 0.1, 0.7, 0.6, 0.1, run=2),
        RetestRow("x2", "babyb", "open_loop", "bo", 2.0, 1.5, 0.2, 1.5, 1.2, 0.4, run=3),
    ]
    res = retest_analysis(rows)
    assert [e.replays for e in res.experiments] == [2, 1]
    x1 = res.experiments[0]
    assert x1.noisy["fitness"] == pytest.approx(0.6)
    assert x1.delta["fitness"] == pytest.approx(-0.4)
    assert x1.delta["d_dev"] == pytest.approx(0.1)
    fitness = next(m for m in res.metrics if m.metric == "fitness")
    assert fitness.delta.n == 2  # experiments, not replays
    assert fitness.delta.mean == pytest.approx((-0.4 - 0.5) / 2)


def test_missing_distances_keep_the_fitness():
    rows = [
        RetestRow("x1", "gecko", "open_loop", "bo", 1.0, None, None, 0.5, None, None),
        RetestRow("x2", "gecko", "open_loop", "bo", 2.0, 1.5, 0.2, 1.5, 1.2, 0.4),
        RetestRow("x3", "gecko", "open_loop", "bo", float("nan"), 1.5, 0.2, 1.5, 1.2, 0.4),
    ]
    res = retest_analysis(rows)
    assert [e.experiment_id for e in res.experiments] == ["x1", "x2"]
    assert res.experiments[0].delta == {"fitness": -0.5, "d_dir": None, "d_dev": None}
    d_dir = next(m for m in res.metrics if m.metric == "d_dir")
    assert d_dir.original.n == 1 and d_dir.original.std is None
    json.dumps(res.to_dict(), allow_nan=False)


def _repeated(sigma=0.05, repeats=3):
    """x1 replayed ``repeats`` times, x2 once, all at ``sigma``."""
    rows = [
        RetestRow(
            "x1",
            "babyb",
            "open_loop",
            "bo",
            2.0,
            1.0,
            0.1,
            1.0 + 0.5 * j,
            0.8,
            0.3,
            run=1,
            noise_sigma=sigma,
            repeat=j,
        )
        for j in range(repeats)
    ]
    rows.append(
        RetestRow(
            "x2",
            "babyb",
            "open_loop",
            "bo",
            0.0,
            1.5,
            0.0,
            -0.5,
            1.2,
            0.4,
            run=2,
            noise_sigma=sigma,
            repeat=0,
        )
    )
    return rows


def test_sigma_and_repeats_are_reported():
    res = retest_analysis(_repeated(sigma=0.05, repeats=3))
    assert res.sigma == 0.05
    assert res.repeats == 3
    assert [e.replays for e in res.experiments] == [3, 1]
    x1 = res.experiments[0]
    assert x1.noisy["fitness"] == pytest.approx(1.5)  # mean of 1.0, 1.5, 2.0
    d = res.to_dict()
    assert (d["sigma"], d["repeats"]) == (0.05, 3)
    json.dumps(d, allow_nan=False)


def test_sigma_is_none_without_rows_or_without_a_sigma_column(retest_rows):
    empty = retest_analysis([])
    assert (empty.sigma, empty.repeats) == (None, 0)
    plain = retest_analysis(retest_rows())
    assert (plain.sigma, plain.repeats) == (None, 1)


def test_rows_of_several_sigmas_are_refused():
    rows = _repeated(sigma=0.05) + [
        RetestRow("x3", "babyb", "open_loop", "bo", 1.0, 1.0, 0.1, 0.5, 0.8, 0.3, noise_sigma=0.1)
    ]
    with pytest.raises(ValueError, match=r"0\.05, 0\.1"):
        retest_analysis(rows)
    mixed = _repeated(sigma=0.05) + [
        RetestRow("x3", "babyb", "open_loop", "bo", 1.0, 1.0, 0.1, 0.5, 0.8, 0.3)
    ]
    with pytest.raises(ValueError, match="without one"):
        retest_analysis(mixed)


def test_relative_deltas_per_experiment_and_group():
    res = retest_analysis(_repeated())
    x1, x2 = res.experiments
    # x1: original 2.0, mean noisy 1.5 -> delta -0.5, relative -0.25
    assert x1.delta["fitness"] == pytest.approx(-0.5)
    assert x1.relative_delta["fitness"] == pytest.approx(-0.25)
    assert x1.relative_delta["d_dir"] == pytest.approx((0.8 - 1.0) / 1.0)
    assert x1.relative_delta["d_dev"] == pytest.approx((0.3 - 0.1) / 0.1)
    # x2: an original of 0 has no relative delta (the absolute one stays)
    assert x2.delta["fitness"] == pytest.approx(-0.5)
    assert x2.relative_delta["fitness"] is None
    assert x2.relative_delta["d_dev"] is None
    assert x2.relative_delta["d_dir"] == pytest.approx((1.2 - 1.5) / 1.5)
    fitness = next(m for m in res.metrics if m.metric == "fitness")
    assert fitness.delta.n == 2 and fitness.relative_delta.n == 1
    assert fitness.relative_delta.mean == pytest.approx(-0.25)
    d_dir = next(m for m in res.metrics if m.metric == "d_dir")
    assert d_dir.relative_delta.mean == pytest.approx((-0.2 + -0.2) / 2)
    assert set(res.to_dict()["metrics"][0]) == {
        "body",
        "controller",
        "learner",
        "variant",
        "metric",
        "original",
        "noisy",
        "delta",
        "relative_delta",
    }


def test_delta_d_dir_is_compared_like_delta_fitness(retest_rows):
    rows = retest_rows()
    rows[0] = {**rows[0], "original_d_dir": None}  # one experiment without D_dir
    res = retest_analysis(rows)
    assert [c.body for c in res.delta_d_dir.per_body] == ["spider", "gecko", "snake"]

    def deltas(controller, body):
        return np.array(
            [
                r["noisy_d_dir"] - r["original_d_dir"]
                for r in rows
                if r["body"] == body
                and r["controller"] == controller
                and r["original_d_dir"] is not None
            ]
        )

    for comp in res.delta_d_dir.per_body:
        a, b = deltas("open_loop", comp.body), deltas("imc_reservoir", comp.body)
        ref = sps.ttest_ind(a, b, equal_var=True)
        assert comp.result.t_test.p == pytest.approx(ref.pvalue)
        assert comp.result.a.n == len(a)
        assert comp.result.mann_whitney.p == pytest.approx(sps.mannwhitneyu(a, b).pvalue)
    assert res.delta_d_dir.per_body[0].result.a.n == 5  # the one without D_dir is out
    (g,) = res.delta_d_dir.grouped
    a = np.array([deltas("open_loop", b).mean() for b in g.bodies])
    b = np.array([deltas("imc_reservoir", b).mean() for b in g.bodies])
    assert g.result.t_test.p == pytest.approx(sps.ttest_rel(a, b).pvalue)
    # its own Holm family, apart from delta fitness
    ps = [c.result.t_test.p for c in res.delta_d_dir.per_body]
    assert [c.result.t_test.p_holm for c in res.delta_d_dir.per_body] == pytest.approx(_holm(ps))
    d = res.to_dict()
    assert set(d["delta_d_dir"]) == {"groups", "per_body", "grouped", "assumption_failures"}
    assert set(d) == {
        "sigma",
        "repeats",
        "experiments",
        "metrics",
        "groups",
        "per_body",
        "grouped",
        "assumption_failures",
        "delta_d_dir",
    }
    json.dumps(d, allow_nan=False)


def _holm(ps):
    order = np.argsort(ps)
    adjusted = np.maximum.accumulate(np.array(ps)[order] * np.arange(len(ps), 0, -1))
    expected = np.empty(len(ps))
    expected[order] = np.minimum(adjusted, 1)
    return list(expected)


def test_delta_fitness_holm_family(retest_rows):
    res = retest_analysis(retest_rows())
    ps = [c.result.t_test.p for c in res.per_body]
    assert len(ps) == 3
    assert [c.result.t_test.p_holm for c in res.per_body] == pytest.approx(_holm(ps))
    assert [c.result.t_test.p_holm for c in res.per_body] != pytest.approx(ps)
