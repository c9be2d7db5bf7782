"""Analysis of a grid of experiments: curves, statistics, retest, figures, report.

Pure functions over plain trial rows (see :mod:`service.analysis.rows` for their
shape); no database and no HTTP. Every result has ``to_dict()`` returning JSON-safe
values (no NaN, no infinity), so an endpoint can return it as it is.

The names below load their module on first use (PEP 562), so that importing one light
module of the package (:mod:`service.analysis.numbers`, the number format the command
line prints with) does not import numpy, pandas, scipy, matplotlib and the controllers.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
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

#: Each exported name and the module of the package that defines it.
_EXPORTS = {
    "AssumptionFailure": "comparisons",
    "Curve": "curves",
    "CurvesResult": "curves",
    "learning_curves": "curves",
    "EndValueStats": "endvalues",
    "end_value_stats": "endvalues",
    "FIGURE_NAMES": "figures",
    "curves_figure": "figures",
    "end_values_figure": "figures",
    "render_figure": "figures",
    "retest_figure": "figures",
    "markdown_to_html": "report",
    "report_html": "report",
    "report_markdown": "report",
    "RetestAnalysis": "retest",
    "retest_analysis": "retest",
    "RetestRow": "rows",
    "TrialRow": "rows",
    "NOT_ENOUGH_DATA": "stattests",
    "NotEnoughData": "stattests",
    "holm": "stattests",
    "TrackingErrorStats": "tracking",
    "tracking_error_stats": "tracking",
}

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


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value  # looked up once
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
