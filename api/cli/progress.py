"""A one-line progress bar on stderr: trial, best so far, time left."""

from __future__ import annotations

import sys
from typing import TextIO


def format_seconds(seconds: float) -> str:
    seconds = max(0, int(round(seconds)))
    h, rem = divmod(seconds, 3600)
    m, s = divmod(rem, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


class ProgressBar:
    """Redraws in place on a terminal; prints about 20 plain lines elsewhere (logs, CI)."""

    def __init__(self, total: int, stream: TextIO | None = None, width: int = 24) -> None:
        self.total = total
        self.stream = stream or sys.stderr
        self.width = width
        self.tty = self.stream.isatty()
        self._every = max(1, total // 20)

    def update(self, done: int, elapsed: float, best: float | None, label: str = "") -> None:
        left = elapsed / done * (self.total - done) if done else 0.0
        filled = int(self.width * done / self.total)
        bar = "#" * filled + "-" * (self.width - filled)
        best_text = "" if best is None else f"best {best:.3f} m^2 "
        line = (f"{label}trial {done}/{self.total} [{bar}] {best_text}"
                f"elapsed {format_seconds(elapsed)} left {format_seconds(left)}")
        if self.tty:
            self.stream.write("\r" + line + " " * 4)
            if done == self.total:
                self.stream.write("\n")
        elif done % self._every == 0 or done == self.total:
            self.stream.write(line + "\n")
        self.stream.flush()
