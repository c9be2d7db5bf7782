"""The thesis' figures, rendered to PNG or SVG bytes so an endpoint can serve them.

Figures are built on ``matplotlib.figure.Figure`` with the Agg canvas, never through
pyplot, so no global figure state is kept and rendering from several threads of a web
server is safe. Empty input or groups without enough data give a figure with a note
rather than an exception.
"""

from __future__ import annotations

import functools
import io
import math
import threading
from collections.abc import Callable, Sequence
from typing import Literal, TypeVar

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import MaxNLocator

from .curves import CurvesResult
from .endvalues import EndValueStats
from .labels import (
    condition_colour,
    condition_label,
    learner_hatch,
    learner_linestyle,
    naming,
    noise_text,
)
from .retest import RetestAnalysis
from .rows import RETEST_METRICS, body_sort_key, condition_of, condition_sort_key

FigureFormat = Literal["png", "svg"]
FIGURE_NAMES = ("curves", "end_values", "retest")
METRIC_LABELS = {"fitness": "fitness (m²)", "d_dir": "$D_{dir}$ (m)", "d_dev": "$D_{dev}$ (m)"}


#: matplotlib is not thread-safe (its mathtext parser, used by labels such as
#: ``$D_{dir}$``, least of all): one figure is made at a time, in any thread.
_RENDER_LOCK = threading.RLock()
_F = TypeVar("_F", bound=Callable[..., bytes])


def _one_at_a_time(make: _F) -> _F:
    @functools.wraps(make)
    def locked(*args: object, **kwargs: object) -> bytes:
        with _RENDER_LOCK:
            return make(*args, **kwargs)

    return locked  # type: ignore[return-value]


def _render(fig: Figure, fmt: FigureFormat) -> bytes:
    if fmt not in ("png", "svg"):
        raise ValueError(f"format must be 'png' or 'svg', not {fmt!r}")
    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    # No creation date in the file: the same analysis gives the same bytes.
    metadata = {"Date": None} if fmt == "svg" else {"Software": None}
    fig.savefig(buf, format=fmt, metadata=metadata, bbox_inches="tight")
    return buf.getvalue()


def _note_figure(title: str, note: str, fmt: FigureFormat) -> bytes:
    fig = Figure(figsize=(6, 3))
    ax = fig.add_subplot()
    ax.set_axis_off()
    ax.set_title(title)
    ax.text(0.5, 0.5, note, ha="center", va="center", transform=ax.transAxes)
    return _render(fig, fmt)


def _panel_grid(fig: Figure, count: int, ncols: int = 3) -> list:
    ncols = max(1, min(ncols, count))
    nrows = math.ceil(count / ncols)
    axes = fig.subplots(nrows, ncols, squeeze=False)
    flat = list(axes.ravel())
    for ax in flat[count:]:
        ax.set_axis_off()
    return flat[:count]


def _floats(values: Sequence[float | None]) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in values], dtype=float)


def _runs_text(curves: CurvesResult) -> str:
    """ "3 runs", or "2-3 runs" where the conditions (or a partial grid) differ."""
    counts = [max(c.runs) for c in curves.curves if c.runs]
    lo, hi = min(counts), max(counts)
    if lo == hi:
        return f"{hi} run" if hi == 1 else f"{hi} runs"
    return f"{lo}–{hi} runs"


@_one_at_a_time
def curves_figure(curves: CurvesResult, fmt: FigureFormat = "png") -> bytes:
    """Thesis Fig. 9: one panel per body; per condition its centre line (the mean, or
    the median for the IQR band) and the result's band, coloured by controller (shaded
    by learner, hue shifted by variant), dashed by learner, with each run's own line
    thin and translucent when the result carries them. The legend names each condition
    (controller, and learner and variant where they vary), says what the band is and
    over how many runs."""
    title = "Best-so-far fitness" if curves.kind == "best" else "Fitness per trial"
    if curves.partial:
        title += " (partial grid)"
    if not curves.curves:
        return _note_figure(title, "no data", fmt)
    bodies = sorted({c.body for c in curves.curves}, key=body_sort_key)
    named = naming(condition_of(c) for c in curves.curves)
    ncols = min(3, len(bodies))
    nrows = math.ceil(len(bodies) / ncols)
    with_runs = any(c.run_lines for c in curves.curves)
    entries = len({condition_of(c) for c in curves.curves}) + with_runs
    # up to 18 conditions: wrap the legend into rows, about two entries per panel wide,
    # and make the figure taller by the legend's rows (and its title's)
    ncol = max(1, min(entries, 2 * ncols + (ncols == 1)))
    legend_height = 0.22 * (math.ceil(entries / ncol) + 1) + 0.1
    height = 3.2 * nrows + legend_height
    fig = Figure(figsize=(4.2 * ncols, height))
    panels = dict(zip(bodies, _panel_grid(fig, len(bodies), ncols), strict=True))
    thin = set()
    with_band = curves.band != "none"
    for c in curves.curves:
        ax = panels[c.body]
        x = np.asarray(c.trials, dtype=float)
        cond = condition_of(c)
        colour = condition_colour(cond, named.variant_index(cond[2]))
        marker = "o" if len(x) == 1 else None  # a line of one point would not show
        for line in c.run_lines or []:
            ax.plot(x, _floats(line.values), color=colour, lw=0.7, alpha=0.35, marker=marker,
                    ms=3, label="_nolegend_", zorder=1)
        style = learner_linestyle(c.learner)
        ax.plot(x, c.center_values, color=colour, linestyle=style, marker=marker,
                label=condition_label(cond, named), zorder=3)
        if with_band:
            lo, hi = _floats(c.lower), _floats(c.upper)
            ax.fill_between(x, lo, hi, where=np.isfinite(lo), color=colour, alpha=0.2, lw=0,
                            zorder=2)
            if len(x) == 1 and np.isfinite(lo[0]):  # a band of one trial: an error bar
                mid = c.center_values[0]
                ax.errorbar(x, [mid], yerr=[[mid - lo[0]], [hi[0] - mid]], color=colour,
                            alpha=0.6, capsize=4, lw=1, zorder=2)
        if not c.band_complete:
            thin.add(c.body)
    for body, ax in panels.items():
        ax.set_title(body)
        ax.set_xlabel("trial")
        last = max(c.trials[-1] for c in curves.curves if c.body == body)
        if last <= 12:  # whole trial numbers only: no trial 1.5
            ax.set_xticks(range(1, last + 1))
        else:
            ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_ylabel("fitness (m²)")
        if body in thin:
            ax.text(
                0.02,
                0.98,
                "band: not enough data (runs < 2) at some trials",
                transform=ax.transAxes,
                va="top",
                fontsize=7,
            )
    seen: dict[str, object] = {}
    for ax in panels.values():
        handles, labels = ax.get_legend_handles_labels()
        for handle, lab in zip(handles, labels, strict=True):
            seen.setdefault(lab, handle)
    if with_runs:
        seen["each run (thin)"] = Line2D([], [], color="0.45", lw=0.7, alpha=0.6)
    what = f"{curves.band_label} ({_runs_text(curves)} per condition)"
    fig.legend(
        list(seen.values()),
        list(seen.keys()),
        loc="lower center",
        ncol=ncol,
        bbox_to_anchor=(0.5, -0.02),
        frameon=False,
        title=what,
        title_fontsize=9,
    )
    fig.suptitle(f"{title}: {curves.band_label}")
    fig.tight_layout(rect=(0, legend_height / height, 1, 1))
    return _render(fig, fmt)


@_one_at_a_time
def end_values_figure(stats: EndValueStats, fmt: FigureFormat = "png") -> bytes:
    """Thesis Fig. 10: bars of mean end value (error bar: SD) per body and condition,
    with brackets and stars between pairs that differ (* p < 0.05, ** p < 0.01)."""
    title = "End values (best fitness after the last trial)"
    if stats.partial:
        title += " (partial grid)"
    if not stats.groups:
        return _note_figure(title, "no data", fmt)
    bodies = sorted({g.body for g in stats.groups}, key=body_sort_key)
    conditions = sorted({condition_of(g) for g in stats.groups}, key=condition_sort_key)
    named = naming(conditions)
    width = 0.8 / len(conditions)
    fig = Figure(figsize=(max(6.0, 1.3 * len(bodies) * max(1, len(conditions)) / 2), 4.2))
    ax = fig.add_subplot()
    pos: dict[tuple[str, str, str], float] = {}
    top: dict[tuple[str, str, str], float] = {}
    for j, cond in enumerate(conditions):
        xs, means, errs = [], [], []
        for i, body in enumerate(bodies):
            group = next(
                (g for g in stats.groups if (g.body, *condition_of(g)) == (body, *cond)),
                None,
            )
            if group is None or group.summary.mean is None:
                continue
            x = i + (j - (len(conditions) - 1) / 2) * width
            xs.append(x)
            means.append(group.summary.mean)
            errs.append(group.summary.std or 0.0)
            pos[(body, *cond)] = x
            top[(body, *cond)] = group.summary.mean + (group.summary.std or 0.0)
        if xs:
            ax.bar(
                xs,
                means,
                width=width * 0.95,
                yerr=errs,
                capsize=3,
                color=condition_colour(cond, named.variant_index(cond[2])),
                label=condition_label(cond, named),
                hatch=learner_hatch(cond[1]),
            )
    span = max([abs(v) for v in top.values()] + [1e-9])
    step = 0.07 * span
    level: dict[str, float] = {}
    for comp in stats.per_body:
        t = comp.result.t_test
        if getattr(t, "stars", ""):
            ka, kb = (comp.body, *comp.a), (comp.body, *comp.b)
            if ka not in pos or kb not in pos:
                continue
            lo, hi = sorted((pos[ka], pos[kb]))
            under = [top[k] for k in pos if k[0] == comp.body and lo <= pos[k] <= hi]
            base = max(level.get(comp.body, -np.inf), *under) + step
            ys = [base, base + step / 2, base + step / 2, base]
            ax.plot([pos[ka], pos[ka], pos[kb], pos[kb]], ys, color="k", lw=1)
            ax.text((pos[ka] + pos[kb]) / 2, base + step / 2, t.stars, ha="center", va="bottom")
            level[comp.body] = base + step
    ax.set_xticks(range(len(bodies)), bodies)
    ax.set_ylabel("end fitness, m² (mean ± SD)")
    ax.set_title(title)
    ax.legend(frameon=False, fontsize=8, ncol=1 if len(conditions) <= 6 else 2)
    notes = [g for g in stats.groups if g.summary.n < 2]
    if notes:
        ax.text(
            0.01,
            0.99,
            "not enough data for some groups (n < 2): no error bar",
            transform=ax.transAxes,
            va="top",
            fontsize=7,
        )
    fig.tight_layout()
    return _render(fig, fmt)


def _light(colour: str) -> tuple[float, float, float, float]:
    r, g, b, _ = to_rgba(colour)
    return (r + (1 - r) * 0.6, g + (1 - g) * 0.6, b + (1 - b) * 0.6, 1.0)


@_one_at_a_time
def retest_figure(retest: RetestAnalysis, fmt: FigureFormat = "png") -> bytes:
    """Thesis Fig. 11: box plots of fitness, D_dir and D_dev per body and condition,
    without noise (light) and with noise (dark); the title names sigma and repeats."""
    title = "Retest of the best trials without (light) and with (dark) noise"
    title += f" ({noise_text(retest.sigma, retest.repeats)})"
    if not retest.experiments:
        return _note_figure(title, "no data", fmt)
    bodies = sorted({e.body for e in retest.experiments}, key=body_sort_key)
    conditions = sorted(
        {condition_of(e) for e in retest.experiments}, key=condition_sort_key
    )
    named = naming(conditions)
    fig = Figure(figsize=(max(6.0, 2.2 * len(bodies) * max(1, len(conditions)) / 2), 7.5))
    axes = fig.subplots(len(RETEST_METRICS), len(bodies), squeeze=False)
    for col, body in enumerate(bodies):
        for row, metric in enumerate(RETEST_METRICS):
            ax = axes[row][col]
            data, colours, ticks, tick_pos = [], [], [], []
            for cond in conditions:
                exps = [
                    e
                    for e in retest.experiments
                    if e.body == body and condition_of(e) == cond
                ]
                if not exps:
                    continue
                colour = condition_colour(cond, named.variant_index(cond[2]))
                data += [
                    [e.original[metric] for e in exps if e.original[metric] is not None],
                    [e.noisy[metric] for e in exps if e.noisy[metric] is not None],
                ]
                colours += [_light(colour), to_rgba(colour)]
                tick_pos.append(len(data) - 0.5)
                ticks.append(condition_label(cond, named))
            boxes = ax.boxplot(data, patch_artist=True, widths=0.6)
            for patch, colour in zip(boxes["boxes"], colours, strict=True):
                patch.set_facecolor(colour)
            ax.set_xticks(tick_pos, ticks, fontsize=7)
            if row == 0:
                ax.set_title(body)
            if col == 0:
                ax.set_ylabel(METRIC_LABELS[metric])
    fig.suptitle(title)
    fig.tight_layout()
    return _render(fig, fmt)


def render_figure(
    name: str, result: CurvesResult | EndValueStats | RetestAnalysis, fmt: FigureFormat = "png"
) -> bytes:
    """One of FIGURE_NAMES ("curves", "end_values", "retest") from its result object."""
    makers = {
        "curves": (curves_figure, CurvesResult),
        "end_values": (end_values_figure, EndValueStats),
        "retest": (retest_figure, RetestAnalysis),
    }
    if name not in makers:
        raise ValueError(f"figure must be one of {FIGURE_NAMES}, not {name!r}")
    maker, kind = makers[name]
    if not isinstance(result, kind):
        raise TypeError(f"figure {name!r} needs a {kind.__name__}")
    return maker(result, fmt)


__all__ = [
    "FIGURE_NAMES",
    "curves_figure",
    "end_values_figure",
    "render_figure",
    "retest_figure",
]
