"""A one-line progress bar on stderr: trial (or replay), best so far, time left."""

from __future__ import annotations

import sys
from typing import TextIO


def format_seconds(seconds: float) -> str:
    seconds = max(0, int(round(seconds)))
    h, rem = divmod(seconds, 3600)
    m, s = divmod(rem, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


class ProgressBar:
    """Redraws in place on a terminal; prints about 20 plain lines elsewhere (logs, CI),
    never the same count twice.

    Args:
        total: the units of work (``total`` may be set again as it becomes known).
        unit: what is counted, e.g. ``trial`` or ``replay``.
    """

    def __init__(self, total: int, stream: TextIO | None = None, width: int = 24,
                 unit: str = "trial") -> None:
        self.total = total
        self.stream = stream or sys.stderr
        self.width = width
        self.unit = unit
        self.tty = self.stream.isatty()
        self._printed: int | None = None
        self._open = False

    def update(self, done: int, elapsed: float, best: float | None, label: str = "") -> None:
        total = max(self.total, 0)
        left = elapsed / done * (total - done) if done else 0.0
        filled = int(self.width * done / total) if total else self.width
        bar = "#" * filled + "-" * (self.width - filled)
        best_text = "" if best is None else f"best {best:.3f} m^2 "
        line = (f"{label}{self.unit} {done}/{total} [{bar}] {best_text}"
                f"elapsed {format_seconds(elapsed)} left {format_seconds(left)}")
        if self.tty:
            self.stream.write("\r" + line + " " * 4)
            self._open = done != total
            if done == total:
                self.stream.write("\n")
        elif done != self._printed and (done % max(1, total // 20) == 0 or done == total):
            self.stream.write(line + "\n")
            self._printed = done
        self.stream.flush()

    def close(self) -> None:
        """Ends a line left open on a terminal (the work stopped before its total)."""
        if self._open:
            self.stream.write("\n")
            self.stream.flush()
            self._open = False
