"""What the dispatcher's supervisor is made of: the error a launcher raises when the
cluster (not the experiment) is lost, an exponential backoff, and the service's list of
current problems that ``/health`` reports.

The supervision itself runs in the dispatcher's scheduler thread
(:meth:`service.dispatcher.Dispatcher.supervise`): it relaunches experiments left
``running`` without a live launch, and watches the cluster through the launcher's
optional ``health()`` and ``recover()``.
"""

from __future__ import annotations

import datetime as dt
import threading
import time


class ClusterLost(Exception):  # noqa: N818 - an event, not a programming error
    """The cluster under a launch is gone (the local raylet died, the cluster cannot be
    reached): the launch is relaunched once the cluster is back, and it does not count
    against the experiment's retries."""


class Backoff:
    """Exponential backoff: ``first``, then doubling up to ``cap`` seconds.

    Args:
        first: the first delay.
        cap: the longest delay.
    """

    def __init__(self, first: float, cap: float) -> None:
        self.first = float(first)
        self.cap = max(float(cap), self.first)
        self.attempts = 0

    def next(self) -> float:
        """The delay before the next attempt (and counts this attempt)."""
        delay = min(self.cap, self.first * (2.0 ** self.attempts))
        self.attempts += 1
        return delay

    @property
    def current(self) -> float:
        """The delay :meth:`next` gave last (``first`` before any attempt)."""
        return min(self.cap, self.first * (2.0 ** max(0, self.attempts - 1)))

    def reset(self) -> None:
        self.attempts = 0


def clock() -> str:
    """The wall-clock time now, as the service's log lines and reasons show it (UTC)."""
    return dt.datetime.now(dt.UTC).strftime("%H:%M:%S UTC")


def one_line(exc: BaseException, limit: int = 300) -> str:
    """``Type: message`` of an error on one line, at most ``limit`` characters."""
    text = " ".join(f"{type(exc).__name__}: {exc}".split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


class Problems:
    """The service's current problems, one reason per source (``"write"``, ``"ray"``,
    ``"lease"``...); thread-safe. Empty means healthy."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._reasons: dict[str, str] = {}
        self._since: dict[str, float] = {}

    def set(self, source: str, reason: str) -> None:
        with self._lock:
            self._reasons[source] = reason
            self._since.setdefault(source, time.monotonic())

    def clear(self, source: str) -> None:
        with self._lock:
            self._reasons.pop(source, None)
            self._since.pop(source, None)

    def get(self, source: str) -> str | None:
        with self._lock:
            return self._reasons.get(source)

    def reason(self) -> str | None:
        """Every current problem, oldest first, joined by ``"; "`` (None when none)."""
        with self._lock:
            if not self._reasons:
                return None
            order = sorted(self._reasons, key=lambda k: self._since[k])
            return "; ".join(self._reasons[k] for k in order)
