"""Progress as the command line shows it: on a terminal a rich progress bar (or block)
redrawn in place; into a pipe or a file, one timestamped line per change, so that a log
reads as a history and says nothing twice. Names are never cut: a line too long for the
terminal wraps. rich is imported only when a terminal shows progress.

:class:`ProgressBar` is a trial (or replay) count with the best so far and the time left
(shown only while work remains); :class:`LiveLines` is ``status --watch`` and ``submit
--wait``: the grid (and experiment) lines, redrawn, or printed when one of them changed.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Sequence
from typing import Any, TextIO


def format_seconds(seconds: float) -> str:
    seconds = max(0, int(round(seconds)))
    h, rem = divmod(seconds, 3600)
    m, s = divmod(rem, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


def timestamp(now: float | None = None) -> str:
    """The local time of a logged line, to the second: ``2026-12-13 14:05:09``."""
    return time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(now))


def _isatty(stream: TextIO) -> bool:
    try:
        return stream.isatty()
    except (AttributeError, ValueError):
        return False


def _console(stream: TextIO) -> Any:
    """A rich console drawing on ``stream`` (a terminal)."""
    from rich.console import Console

    return Console(file=stream, force_terminal=True, highlight=False)


class ProgressBar:
    """A rich progress bar on a terminal; elsewhere (logs, CI) about 20 timestamped
    lines, never the same count twice. The time left is shown only while work remains
    and once a unit is done (before, nothing is known of the rate).

    Args:
        total: the units of work (``total`` may be set again as it becomes known).
        unit: what is counted, e.g. ``trial`` or ``replay``.
    """

    def __init__(self, total: int, stream: TextIO | None = None, width: int = 24,
                 unit: str = "trial", clock: Callable[[], float] = time.time) -> None:
        self.total = total
        self.stream = stream or sys.stderr
        self.width = width
        self.unit = unit
        self.tty = _isatty(self.stream)
        self.clock = clock
        self._printed: int | None = None
        self._rich: Any = None  # rich's Progress while drawn on a terminal
        self._task: Any = None

    def _figures(self, done: int, elapsed: float, best: float | None,
                 active: bool = True) -> str:
        """The best so far, the time elapsed and (while work remains) the time left."""
        best_text = "" if best is None else f"best {best:.3f} m^2 "
        left = ""
        if active and 0 < done < self.total:
            left = f" left {format_seconds(elapsed / done * (self.total - done))}"
        return f"{best_text}elapsed {format_seconds(elapsed)}{left}"

    def line(self, done: int, elapsed: float, best: float | None, label: str = "",
             active: bool = True) -> str:
        """The progress as one plain line (what a log gets)."""
        total = max(self.total, 0)
        filled = min(int(self.width * done / total), self.width) if total else self.width
        bar = "#" * filled + "-" * (self.width - filled)
        figures = self._figures(done, elapsed, best, active)
        return f"{label}{self.unit} {done}/{total} [{bar}] {figures}"

    def update(self, done: int, elapsed: float, best: float | None, label: str = "",
               active: bool = True) -> None:
        """Shows ``done`` of the total; ``active``: whether work is still queued or
        running (when not, no time left is shown, whatever the count)."""
        total = max(self.total, 0)
        if self.tty:
            self._draw(done, total, f"{label}{self.unit}",
                       self._figures(done, elapsed, best, active))
            if done >= total or not active:
                self.close()
            return
        ended = done == total or not active
        if done != self._printed and (done % max(1, total // 20) == 0 or ended):
            line = self.line(done, elapsed, best, label, active)
            self.stream.write(f"{timestamp(self.clock())} {line}\n")
            self._printed = done
            self.stream.flush()

    def _draw(self, done: int, total: int, description: str, figures: str) -> None:
        if self._rich is None:
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn
            from rich.table import Column

            def fold() -> Column:  # a long name wraps, never cut
                return Column(no_wrap=False, overflow="fold")

            self._rich = Progress(
                TextColumn("{task.description}", table_column=fold()),
                BarColumn(bar_width=self.width), MofNCompleteColumn(),
                TextColumn("{task.fields[figures]}", table_column=fold()),
                console=_console(self.stream), auto_refresh=False,
                redirect_stdout=False, redirect_stderr=False)
            self._rich.start()
            self._task = self._rich.add_task(description, total=total, figures=figures)
        self._rich.update(self._task, completed=done, total=total, description=description,
                          figures=figures)
        self._rich.refresh()

    def close(self) -> None:
        """Ends the bar drawn on a terminal (done, or the work stopped before its total)."""
        if self._rich is not None:
            self._rich.stop()
            self._rich = None


#: One line of :class:`LiveLines`: a key (what it is about), the text that says whether
#: it changed (without estimates such as the time left), and the text shown.
Line = tuple[object, str, str]


class LiveLines:
    """Lines that change as work goes on (a grid's, its experiments').

    On a terminal :meth:`show` redraws the block in place (rich's live display; a line
    too long wraps, and a block taller than the terminal scrolls, nothing cut).
    Elsewhere it prints, each with a timestamp, only the lines whose text changed since
    they were last printed (a line's time left does not count as a change), and nothing
    when nothing changed.
    """

    def __init__(self, stream: TextIO | None = None,
                 clock: Callable[[], float] = time.time) -> None:
        self.stream = stream or sys.stdout
        self.tty = _isatty(self.stream)
        self.clock = clock
        self._shown: dict[object, str] = {}
        self._live: Any = None  # rich's Live while drawn on a terminal

    def show(self, lines: Sequence[Line]) -> None:
        if self.tty:
            from rich.text import Text

            text = Text("\n".join(t for _, _, t in lines), no_wrap=False, overflow="fold")
            if self._live is None:
                from rich.live import Live

                self._live = Live(console=_console(self.stream), auto_refresh=False,
                                  vertical_overflow="visible", redirect_stdout=False,
                                  redirect_stderr=False)
                self._live.start()
            self._live.update(text, refresh=True)
            return
        stamp = timestamp(self.clock())
        for key, change, text in lines:
            if self._shown.get(key) != change:
                self.stream.write(f"{stamp} {text}\n")
                self._shown[key] = change
        self.stream.flush()

    def close(self) -> None:
        """Leaves the last block drawn on a terminal as it is."""
        if self._live is not None:
            self._live.stop()
            self._live = None
