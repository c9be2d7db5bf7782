"""Figures render to valid PNG and SVG, also for empty and not-enough-data input."""

from __future__ import annotations

import pytest

from service.analysis.curves import learning_curves
from service.analysis.endvalues import end_value_stats
from service.analysis.figures import (
    curves_figure,
    end_values_figure,
    render_figure,
    retest_figure,
)
from service.analysis.labels import condition_colour
from service.analysis.retest import retest_analysis
from service.analysis.rows import RetestRow, TrialRow
from workers.controllers import CONTROLLERS

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def assert_png(data: bytes) -> None:
    assert data[:8] == PNG_MAGIC
    assert b"IEND" in data[-12:]


def assert_svg(data: bytes) -> None:
    text = data.decode("utf-8")
    assert "<svg" in text and text.rstrip().endswith("</svg>")


@pytest.fixture
def results(grid, retest_rows):
    frame = grid(runs=3, trials=5)
    return {
        "curves": learning_curves(frame, trials_total=5),
        "end_values": end_value_stats(frame),
        "retest": retest_analysis(retest_rows(runs=3)),
    }


@pytest.mark.parametrize("name", ["curves", "end_values", "retest"])
def test_figures_png_and_svg(results, name):
    assert_png(render_figure(name, results[name], "png"))
    assert_svg(render_figure(name, results[name], "svg"))


def test_svg_has_no_creation_date(results):
    a = end_values_figure(results["end_values"], "svg")
    assert b"<dc:date>" not in a


def test_end_values_figure_draws_stars_for_significant_pairs(grid):
    frame = grid(bodies=("spider",), runs=10, trials=30, seed=1)
    stats = end_value_stats(frame)
    assert any(c.result.t_test.stars for c in stats.per_body)
    svg = end_values_figure(stats, "svg").decode()
    # matplotlib writes text glyphs as <use> under a group named after the text
    assert "<!-- * -->" in svg or "<!-- ** -->" in svg


def test_empty_input_gives_a_note_figure():
    assert_png(curves_figure(learning_curves([])))
    assert_png(end_values_figure(end_value_stats([])))
    assert_svg(retest_figure(retest_analysis([]), "svg"))


def test_not_enough_data_does_not_crash():
    rows = [TrialRow("e1", "spider", "open_loop", "bo", 0, n, 0.1 * n) for n in (1, 2, 3)]
    assert_png(curves_figure(learning_curves(rows, trials_total=5)))
    assert_svg(end_values_figure(end_value_stats(rows), "svg"))


def test_retest_figure_with_missing_distances():
    rows = [
        RetestRow("x1", "gecko", "open_loop", "bo", 1.0, None, None, 0.5, None, None),
        RetestRow("x2", "snake", "imc_reservoir", "bo", 2.0, 1.5, 0.2, 1.5, 1.2, 0.4),
    ]
    assert_png(retest_figure(retest_analysis(rows)))


def test_bad_format_or_name():
    res = learning_curves([])
    with pytest.raises(ValueError):
        curves_figure(res, "jpg")
    with pytest.raises(ValueError):
        render_figure("histogram", res)
    with pytest.raises(TypeError):
        render_figure("retest", res)


def test_retest_figure_names_sigma_and_repeats():
    rows = [
        RetestRow(
            f"x{i}{c}",
            "gecko",
            c,
            "bo",
            1.0,
            1.0,
            0.1,
            0.5 + 0.1 * i,
            0.8,
            0.3,
            noise_sigma=0.05,
            repeat=j,
        )
        for i in range(3)
        for c in ("open_loop", "imc_reservoir")
        for j in range(5)
    ]
    svg = retest_figure(retest_analysis(rows), "svg").decode()
    assert "(noise sigma 0.05, 5 repeats) -->" in svg


def test_bo_and_random_bars_have_their_own_colours(grid):
    import pandas as pd

    frame = grid(bodies=("spider",), controllers=("open_loop",), runs=3, trials=3)
    other = frame.assign(learner="random", experiment_id="r" + frame["experiment_id"])
    svg = end_values_figure(end_value_stats(pd.concat([frame, other])), "svg").decode()
    assert "fill: #1f77b4" in svg
    # the hatched bar's colour is the background of its hatch pattern
    assert f'fill="{condition_colour(("open_loop", "random"))}"' in svg
    assert condition_colour(("open_loop", "random")) != "#1f77b4"


def test_figures_with_all_new_conditions(grid):
    frame = grid(bodies=("spider", "gecko"), controllers=CONTROLLERS, runs=2, trials=3)
    assert_png(curves_figure(learning_curves(frame)))
    svg = end_values_figure(end_value_stats(frame), "svg").decode()
    for label in ("P feedback", "IMC vanilla residual", "IMC reservoir residual"):
        assert f"<!-- {label} -->" in svg


# ---------------------------------------------------------- curves: bands and runs

BAND_TEXTS = {
    "ci95": "mean ± 95 % t-CI over runs",
    "se": "mean ± SE",
    "iqr": "median, IQR",
    "none": "mean",
}


def _mixed_frame(grid):
    """Two controllers x BO and random search x two variants, three runs each."""
    import pandas as pd

    base = grid(bodies=("spider", "gecko"), controllers=("open_loop", "imc_reservoir"),
                runs=3, trials=4)
    parts = []
    for learner in ("bo", "random"):
        for variant in ("thesis", "residual"):
            parts.append(base.assign(
                learner=learner, variant=variant,
                experiment_id=f"{learner}-{variant}-" + base["experiment_id"]))
    return pd.concat(parts)


@pytest.mark.parametrize("band", ["ci95", "se", "iqr", "none"])
@pytest.mark.parametrize("runs", [False, True])
def test_curves_figure_renders_each_band_with_and_without_runs(grid, band, runs):
    res = learning_curves(_mixed_frame(grid), band=band, runs=runs)
    assert_png(curves_figure(res, "png"))
    svg = curves_figure(res, "svg").decode()
    assert_svg(svg.encode())
    # the legend says what the band is and over how many runs
    assert f"<!-- {BAND_TEXTS[band]} (3 runs per condition) -->" in svg
    # ... and names controller, learner and variant of each condition
    for label in ("OL (bo, residual)", "OL (random, thesis)", "IMC reservoir (random, residual)"):
        assert f"<!-- {label} -->" in svg
    assert ("<!-- each run (thin) -->" in svg) is runs


def test_curves_figure_draws_one_thin_line_per_run(grid):
    frame = grid(bodies=("spider",), controllers=("open_loop",), runs=3, trials=4)
    svg_without = curves_figure(learning_curves(frame, band="none"), "svg").decode()
    svg_with = curves_figure(learning_curves(frame, band="none", runs=True), "svg").decode()
    # three run lines, thin and translucent (the legend's sample is less translucent)
    thin = "stroke-opacity: 0.35"
    assert svg_without.count(thin) == 0
    assert svg_with.count(thin) == 3


def test_curves_figure_band_none_draws_no_band(grid):
    frame = grid(bodies=("spider",), controllers=("open_loop",), runs=3, trials=4)
    none = curves_figure(learning_curves(frame, band="none"), "svg").decode()
    ci = curves_figure(learning_curves(frame), "svg").decode()
    # fill_between gives a filled path of the condition's colour at alpha 0.2
    assert "fill-opacity: 0.2" in ci and "fill-opacity: 0.2" not in none


def test_curves_figure_counts_runs_that_differ(grid):
    frame = grid(bodies=("spider",), controllers=("open_loop", "imc_reservoir"),
                 runs=3, trials=3)
    frame = frame[~((frame["controller"] == "imc_reservoir") & (frame["run"] == 2))]
    svg = curves_figure(learning_curves(frame, band="se"), "svg").decode()
    assert "<!-- mean ± SE (2–3 runs per condition) -->" in svg
