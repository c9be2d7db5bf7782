"""Analysis of a grid of experiments (issue 5): curves, statistics, retest, figures, report.

Pure functions over plain trial rows (see :mod:`service.analysis.rows` for their
shape); no database and no HTTP. Every result has ``to_dict()`` returning JSON-safe
values (no NaN, no infinity), so an endpoint can return it as it is.
"""

from .comparisons import AssumptionFailure
from .curves import Curve, CurvesResult, learning_curves
from .endvalues import EndValueStats, end_value_stats
from .figures import (
    FIGURE_NAMES,
    curves_figure,
    end_values_figure,
    render_figure,
    retest_figure,
)
from .report import markdown_to_html, report_html, report_markdown
from .retest import RetestAnalysis, retest_analysis
from .rows import RetestRow, TrialRow
from .stattests import NOT_ENOUGH_DATA, NotEnoughData, holm
from .tracking import TrackingErrorStats, tracking_error_stats

__all__ = [
    "FIGURE_NAMES",
    "NOT_ENOUGH_DATA",
    "AssumptionFailure",
    "Curve",
    "CurvesResult",
    "EndValueStats",
    "NotEnoughData",
    "RetestAnalysis",
    "RetestRow",
    "TrackingErrorStats",
    "TrialRow",
    "curves_figure",
    "end_value_stats",
    "end_values_figure",
    "holm",
    "learning_curves",
    "markdown_to_html",
    "render_figure",
    "report_html",
    "report_markdown",
    "retest_analysis",
    "retest_figure",
    "tracking_error_stats",
]
