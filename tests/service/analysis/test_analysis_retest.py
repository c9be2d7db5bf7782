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
    assert g.result.cohens_d.d == pytest.approx((a - b).mean() / (a - b).std(ddof=1))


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
