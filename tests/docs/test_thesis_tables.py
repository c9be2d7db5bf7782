"""The thesis' Tables 4 and 5 as transcribed in docs/reproduce/thesis_tables.json agree
with the thesis' own sums: the grouped rows follow from the per-body rows."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy import stats as sps

from service.analysis.stattests import cohens_d

TABLES = json.loads((Path(__file__).resolve().parents[2] / "docs" / "reproduce"
                     / "thesis_tables.json").read_text())


def _column(name: str) -> np.ndarray:
    return np.array([row[name][0] for row in TABLES["table5"]["per_body"].values()])


def test_table5_grouped_row_follows_from_the_per_body_rows() -> None:
    ol, res = _column("open_loop"), _column("imc_reservoir")
    grouped = TABLES["table5"]["grouped"]
    assert round(ol.mean(), 2) == grouped["open_loop"][0]
    assert round(res.mean(), 2) == grouped["imc_reservoir"][0]
    # The thesis' SDs are population SDs (ddof 0; its per-body values are rounded), and
    # so is its grouped d; sample SDs (ddof 1) miss by 0.02.
    for x, key in ((ol, "open_loop"), (res, "imc_reservoir")):
        assert x.std(ddof=0) == pytest.approx(grouped[key][1], abs=0.006)
        assert x.std(ddof=1) != pytest.approx(grouped[key][1], abs=0.015)
    assert round(cohens_d(res, ol, ddof=0).d, 2) == grouped["d"]
    assert round(float(sps.ttest_rel(res, ol).pvalue), 2) == grouped["p"]


def test_reading_e_minus_k_on_the_mean_alone_breaks_the_sums() -> None:
    res = _column("imc_reservoir")
    res[2], res[4], res[5] = -0.46, 0.0004, -1.60  # "x +- y e-k" read as (x) +- (y e-k)
    assert round(res.mean(), 2) != TABLES["table5"]["grouped"]["imc_reservoir"][0]


@pytest.mark.parametrize("pair", TABLES["table4"]["pairs"], ids=lambda p: f"{p['a']}-{p['b']}")
def test_table4_d_is_the_pooled_d_of_its_means(pair: dict) -> None:
    a, b = (TABLES["table4"]["means"][pair[k]] for k in ("a", "b"))
    d = abs(a[0] - b[0]) / np.sqrt((a[1] ** 2 + b[1] ** 2) / 2)
    assert d == pytest.approx(pair["d"], abs=0.03)  # inputs rounded to 2 decimals
