"""The dispatcher: turns queued experiments into worker streams and commits their trials.

Three kinds of thread:

* the scheduler: claims queued experiments (``queued -> running``, compare-and-set
  under a fresh launch token) up to the concurrency cap, launches each with its
  committed history and newest checkpoint, cancels launches whose experiment was
  cancelled, and supervises (see below);
* the consumer, one for every launch: it waits on all their streams at once (the
  launcher's ``wait``, ``ray.wait`` over the Ray tasks' generators) and queues what
  arrives (:mod:`service.stream` messages). It takes nothing more from a launch while
  :data:`service.stream.WINDOW` of its messages wait to be written: a slow database
  pauses the workers rather than filling memory;
* the writer, the only thread that writes trials: it drains the queue and commits a
  batch of messages per transaction (one trial at a time when the load is light).

A launch that dies (a task error, a killed worker, a lost node) goes back to the queue
and resumes from its last committed trial, at most ``max_retries`` times; then the
experiment is ``failed`` with the reason. On start every experiment left ``running``
(a killed service) is queued again and resumes the same way.

Supervision, so that no experiment stays ``running`` for nothing:

* a message the database refuses with an operational error (locked, read-only, disk
  full, connection lost) is kept and retried, in order, with exponential backoff, for
  up to ``write_retry_seconds``; past that it is given up (logged as an error) and its
  launch is cancelled and relaunched from the last committed trial. While writes fail,
  :meth:`Dispatcher.problem` says so (``/health`` is ``degraded``);
* an experiment ``running`` in the database with no live launch here and no message of
  its launch waiting (a lost message, a stream that ended without a word) is requeued
  after ``orphan_seconds``, without counting a failure;
* when the launcher reports its cluster lost (``health()``, or a launch raising
  :class:`service.supervisor.ClusterLost`), launching stops, every live launch is
  requeued without counting a failure, and ``recover()`` is tried with exponential
  backoff (``ray_backoff_seconds`` doubling up to ``ray_backoff_max_seconds``) until the
  cluster is back.
"""

from __future__ import annotations

import logging
import math
import queue
import threading
import time
import uuid
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

from db import RUNNING, Database, store
from db.errors import transient_db_error
from service.settings import Settings
from service.spec_mapping import experiment_spec
from service.stream import (
    WINDOW,
    End,
    Envelope,
    Error,
    Lost,
    Message,
    Start,
    Stop,
    StreamMessage,
    Trial,
)
from service.supervisor import Backoff, ClusterLost, Problems, clock, one_line

log = logging.getLogger(__name__)

#: The writer's backoff between two attempts at messages the database refused.
WRITE_BACKOFF_FIRST = 0.1
WRITE_BACKOFF_CAP = 5.0
#: The longest the consumer waits on the streams before it looks for new launches.
CONSUMER_WAIT_SECONDS = 0.05


class Stream(Protocol):
    """One launched experiment, read by the consumer without blocking."""

    def poll(self) -> StreamMessage | None:
        """The next message if it has arrived (:class:`End` once the task returned),
        else None, at once. Raises what killed the task (:class:`ClusterLost` when its
        cluster died with it)."""

    def cancel(self) -> None: ...


class Launcher(Protocol):
    """Makes worker streams and waits on many at once. Optionally also
    ``health() -> str | None`` (why the cluster cannot run launches now, None when it
    can), ``recover()`` (restart or reconnect the cluster; raises if it could not) and
    ``close()`` (called when the dispatcher stops)."""

    def launch(
        self,
        spec: dict[str, Any],
        history: Sequence[tuple[list[float], float | None]],
        checkpoint: bytes | None,
    ) -> Stream: ...

    def capacity(self) -> int: ...

    def wait(self, streams: Sequence[Stream], timeout: float) -> list[Stream]:
        """Those of ``streams`` (its own) whose ``poll()`` has an answer now, waiting
        up to ``timeout`` seconds for the first."""


@dataclass
class _Launch:
    experiment_id: int
    token: str
    stream: Stream | None = None
    cancelled: bool = False
    #: detached by a cluster loss: the dispatcher queued its "lost" message itself
    lost: bool = False
    started: float = field(default_factory=time.monotonic)


class Dispatcher:
    """Runs queued experiments and commits their trials.

    Args:
        settings: ``max_running``, ``max_retries``, ``poll_seconds``,
            ``orphan_seconds``, ``write_retry_seconds``, ``ray_check_seconds``,
            ``ray_backoff_seconds`` and ``ray_backoff_max_seconds`` are used.
        db: the database (already migrated).
        launcher: makes a worker stream; :class:`service.runtime.RayLauncher` by default.
    """

    def __init__(self, settings: Settings, db: Database, launcher: Launcher | None = None) -> None:
        if launcher is None:
            from service.runtime import RayLauncher

            launcher = RayLauncher(settings.ray_scheduling, settings=settings)
        self.settings = settings
        self.db = db
        self.launcher = launcher
        self._active: dict[int, _Launch] = {}
        self._lock = threading.Lock()
        self._queue: queue.Queue[Envelope | Stop] = queue.Queue()
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._stop_deadline = 0.0
        self._writer_wake = threading.Event()
        self._consumer_wake = threading.Event()
        self._consumer: threading.Thread | None = None
        self._consumer_error: str | None = None
        self._threads: list[threading.Thread] = []
        #: messages of one launch taken from its stream and not yet written, at most
        self.window = WINDOW
        self.committed = 0  # trials committed by this dispatcher (for tests and benches)
        self.dropped = 0  # messages given up after write_retry_seconds
        self.batch_limit = 1000
        self.problems = Problems()
        # messages queued or held for a retry, per launch token (a launch with a message
        # on its way is not an orphan)
        self._inflight: Counter[str] = Counter()
        # launches one of whose messages was given up: relaunched at the next step
        self._broken: set[str] = set()
        # the writer's messages waiting for a retry, with when they first failed
        self._held: list[tuple[Envelope, float]] = []
        self._write_backoff = Backoff(WRITE_BACKOFF_FIRST, WRITE_BACKOFF_CAP)
        self._write_failing_since: float | None = None
        self._failing_clock = ""
        self._orphans: dict[tuple[int, str | None], float] = {}
        self._cluster_down: str | None = None
        self._cluster_down_at = 0.0
        self._recover_backoff = Backoff(settings.ray_backoff_seconds,
                                        settings.ray_backoff_max_seconds)
        self._next_recover = 0.0
        self._recover_attempts = 0
        self._next_cluster_check = 0.0
        self._scheduler_error: str | None = None

    # ---------------------------------------------------------------- lifecycle

    def start(self) -> list[int]:
        """Re-queues experiments left running, then starts the scheduler, the consumer
        and the writer.

        Returns:
            The ids of the experiments that were running and will resume.
        """
        with self.db.session() as s:
            resumed = store.requeue_running(s)
        if resumed:
            log.info("resuming experiments %s", resumed)
        self._stop.clear()
        self._consumer = threading.Thread(target=self._consumer_loop, name="nursery-consumer",
                                          daemon=True)
        self._threads = [
            threading.Thread(target=self._writer_loop, name="nursery-writer", daemon=True),
            threading.Thread(target=self._scheduler_loop, name="nursery-scheduler", daemon=True),
        ]
        self._consumer.start()
        for t in self._threads:
            t.start()
        return resumed

    def stop(self, timeout: float = 10.0) -> None:
        """Stops launching, cancels live launches (left ``running`` for the next start),
        commits what already arrived and joins the threads.

        The consumer reads the cancelled streams until they end (for at most
        ``timeout`` seconds); then the writer commits what is queued and returns."""
        deadline = time.monotonic() + timeout
        self._stop_deadline = deadline
        self._stop.set()
        self._wake.set()
        self._writer_wake.set()
        self._consumer_wake.set()
        with self._lock:
            launches = list(self._active.values())
        for la in launches:
            self._cancel(la)
        if self._consumer is not None:
            self._consumer.join(max(0.0, deadline - time.monotonic()))
            self._consumer = None
        self._queue.put(Stop())
        for t in self._threads:
            t.join(max(0.1, deadline - time.monotonic()))
        self._threads = []
        close = getattr(self.launcher, "close", None)
        if close is not None:
            close()

    def wake(self) -> None:
        """Looks at the queue now (after a grid was added or an action taken)."""
        self._wake.set()

    @property
    def running(self) -> bool:
        return bool(self._threads) and not self._stop.is_set()

    @property
    def cluster_down(self) -> str | None:
        """Why the cluster is lost (launching stopped), or None."""
        return self._cluster_down

    def problem(self) -> str | None:
        """What keeps the dispatcher from working as it should now (None: nothing)."""
        return self.problems.reason()

    def active_ids(self) -> list[int]:
        with self._lock:
            return sorted(self._active)

    def capacity(self) -> int:
        cap = self.settings.max_running
        return cap if cap > 0 else max(1, self.launcher.capacity())

    def in_flight(self) -> int:
        """Messages taken from the streams (or made here) and not yet written or given
        up: 0 when the database holds everything that arrived."""
        with self._lock:
            return sum(self._inflight.values())

    def _put(self, eid: int, token: str, message: Message) -> None:
        with self._lock:
            self._inflight[token] += 1
        self._queue.put(Envelope(eid, token, message))

    def _done(self, env: Envelope) -> None:
        with self._lock:
            self._inflight[env.token] -= 1
            if self._inflight[env.token] <= 0:
                del self._inflight[env.token]
        self._consumer_wake.set()  # its launch may have room for more now

    def _cancel(self, la: _Launch) -> None:
        """Stops a launch; the consumer still reads its stream until it ends."""
        la.cancelled = True
        if la.stream is not None:
            la.stream.cancel()

    # ---------------------------------------------------------------- scheduler

    def _scheduler_loop(self) -> None:
        while not self._stop.is_set():
            try:
                self._check_cluster()
                self._reconcile()
                self.supervise()
                if self._cluster_down is None:
                    self._launch_queued()
            except Exception as exc:  # noqa: BLE001 - keep scheduling; the DB may be busy
                reason = one_line(exc)
                if reason != self._scheduler_error:  # log each new error once, not per step
                    log.warning("scheduler step failed: %s", reason, exc_info=True)
                self._scheduler_error = reason
                self.problems.set("scheduler", f"scheduler failing since {clock()}: {reason}")
            else:
                if self._scheduler_error is not None:
                    log.info("scheduler steps work again")
                    self._scheduler_error = None
                    self.problems.clear("scheduler")
            self._wake.wait(self.settings.poll_seconds)
            self._wake.clear()

    def _reconcile(self) -> None:
        """Cancels launches whose experiment is no longer running under their token."""
        with self._lock:
            launches = list(self._active.values())
        if not launches:
            return
        with self.db.session(write=False) as s:
            states = store.experiment_states(s, [la.experiment_id for la in launches])
        for la in launches:
            state, token = states.get(la.experiment_id, (None, None))
            if (state != RUNNING or token != la.token) and not la.cancelled:
                self._cancel(la)

    def _launch_queued(self) -> None:
        with self._lock:
            free = self.capacity() - len(self._active)
            busy = set(self._active)
        if free <= 0:
            return
        with self.db.session(write=False) as s:
            ids = [i for i in store.queued_experiment_ids(s, free + len(busy)) if i not in busy]
        for eid in ids[:free]:
            if self._stop.is_set() or self._cluster_down is not None:
                return
            self._launch(eid)

    def _launch(self, experiment_id: int) -> None:
        token = uuid.uuid4().hex
        with self.db.session() as s:
            if not store.claim(s, experiment_id, token):
                return
            exp = store.get_experiment(s, experiment_id)
            spec = experiment_spec(exp)
            history = [
                (p, f if f is not None else math.nan)
                for p, f in store.trial_history(s, experiment_id)
            ]
            checkpoint = exp.checkpoint_last
        la = _Launch(experiment_id, token)
        with self._lock:
            self._active[experiment_id] = la
        try:
            la.stream = self.launcher.launch(spec, history, checkpoint)
        except Exception as exc:  # noqa: BLE001
            with self._lock:
                self._active.pop(experiment_id, None)
            if self._cluster_error(exc):
                reason = _describe(exc)
                self._lose_cluster(reason)
                self._put(experiment_id, token, Lost(reason))
            else:
                self._put(experiment_id, token, Error(f"launch failed: {exc}"))
            return
        self._consumer_wake.set()
        log.info("launched experiment %d from trial %d", experiment_id, len(history) + 1)

    # ----------------------------------------------------------------- consumer

    def _consumer_loop(self) -> None:
        """Reads every live launch's stream until the service stops (and the cancelled
        streams have ended, or ``stop``'s timeout has passed)."""
        while True:
            try:
                if not self._consume_once():
                    return
            except Exception as exc:  # noqa: BLE001 - a stuck consumer stalls every launch
                self._consumer_failed(exc)

    def _consume_once(self) -> bool:
        """Waits on all the readable streams at once, then takes what arrived from each
        (up to its room in :attr:`window`). False once the consumer is to return."""
        with self._lock:
            launches = [la for la in self._active.values() if la.stream is not None]
            # a cancelled launch is read to its end whatever it has in flight: what it
            # still sends is stale, and its end frees its slot
            readable = [la for la in launches
                        if la.cancelled or self._inflight[la.token] < self.window]
        if self._stop.is_set():
            if not launches or time.monotonic() >= self._stop_deadline:
                return False
            for la in launches:  # launched while the service was stopping
                if not la.cancelled:
                    self._cancel(la)
        if not readable:
            self._consumer_wake.wait(CONSUMER_WAIT_SECONDS)
            self._consumer_wake.clear()
            return True
        ready = self.launcher.wait([la.stream for la in readable if la.stream],
                                   CONSUMER_WAIT_SECONDS)
        if self._consumer_error is not None:
            log.info("waiting on the streams works again")
            self._consumer_error = None
        by_stream = {id(la.stream): la for la in readable}
        for stream in ready:
            la = by_stream.get(id(stream))
            if la is not None:
                self._take(la)
        return True

    def _take(self, la: _Launch) -> None:
        """Queues the messages that have arrived from one launch, while it has room."""
        assert la.stream is not None
        try:
            for _ in range(self.window):
                if la.lost:
                    return
                msg = la.stream.poll()
                if msg is None:
                    return
                if isinstance(msg, End):
                    if not la.cancelled:
                        self._put(la.experiment_id, la.token, msg)
                    self._forget(la)
                    return
                self._put(la.experiment_id, la.token, msg)
                with self._lock:
                    full = self._inflight[la.token] >= self.window
                if full and not la.cancelled:
                    return
        except Exception as exc:  # noqa: BLE001 - every way a task can die
            # A launch we cancelled (experiment cancelled, or the service stopping and
            # leaving it running for the next start) is no failure; one detached by a
            # cluster loss has had its Lost message queued already.
            if la.cancelled:
                pass
            elif self._cluster_error(exc):
                reason = _describe(exc)
                self._lose_cluster(reason)
                _cancel_aside([self._detach(la, reason)])
            else:
                self._put(la.experiment_id, la.token, Error(_describe(exc)))
            self._forget(la)

    def _forget(self, la: _Launch) -> None:
        """The launch's stream is over: its slot is free."""
        with self._lock:
            if self._active.get(la.experiment_id) is la:
                del self._active[la.experiment_id]

    def _consumer_failed(self, exc: Exception) -> None:
        """Waiting on the streams failed: a lost cluster is handled as such (its
        launches are requeued); anything else is logged, once per reason. Tried again
        after a pause."""
        if self._cluster_error(exc):
            self._lose_cluster(_describe(exc))
        else:
            reason = one_line(exc)
            if reason != self._consumer_error:
                log.warning("waiting on the streams failed: %s", reason, exc_info=True)
                self._consumer_error = reason
        self._consumer_wake.wait(CONSUMER_WAIT_SECONDS)
        self._consumer_wake.clear()

    # --------------------------------------------------------------- supervisor

    def supervise(self) -> list[int]:
        """Requeues experiments ``running`` in the database with no live launch here.

        A launch is live while it is active or has a message queued or held for a
        retry. One whose message was given up is requeued at once; any other orphan
        once it has been one for ``orphan_seconds``. Not counted as a failure.

        Returns:
            The ids requeued.
        """
        now = time.monotonic()
        with self.db.session(write=False) as s:
            running = store.running_launches(s)
        with self._lock:
            live = {la.token for la in self._active.values() if not la.lost}
            live |= set(self._inflight)
            broken = set(self._broken)
            self._broken &= {t for t in running.values() if t is not None}
        due: list[tuple[int, str | None, str]] = []
        orphans: dict[tuple[int, str | None], float] = {}
        for eid, token in running.items():
            if token is not None and token in broken:
                due.append((eid, token, "a message of its launch was given up"))
                continue
            if token is not None and token in live:
                continue
            first = self._orphans.get((eid, token), now)
            orphans[(eid, token)] = first
            if now - first >= self.settings.orphan_seconds:
                due.append((eid, token, f"no live launch for {now - first:.0f} s"))
        self._orphans = orphans
        requeued = []
        for eid, token, why in due:
            with self.db.session() as s:
                ok = store.requeue_launch(s, eid, token, f"relaunched: {why}")
            self._orphans.pop((eid, token), None)
            if ok:
                requeued.append(eid)
                log.warning("experiment %d was running with %s; relaunching it from its "
                            "last committed trial", eid, why)
        if requeued:
            self._wake.set()
        return requeued

    # ------------------------------------------------------------ cluster health

    def _health(self) -> str | None:
        health = getattr(self.launcher, "health", None)
        if health is None:
            return None
        try:
            return health()
        except Exception as exc:  # noqa: BLE001 - a probe that fails says the same
            return one_line(exc)

    def _cluster_error(self, exc: BaseException) -> bool:
        """Whether a launch died of its cluster rather than of its experiment."""
        return isinstance(exc, ClusterLost) or self._health() is not None

    def _check_cluster(self) -> None:
        """Notices a lost cluster (every ``ray_check_seconds``); while it is lost,
        tries to recover it with exponential backoff."""
        now = time.monotonic()
        if self._cluster_down is None:
            if now < self._next_cluster_check:
                return
            self._next_cluster_check = now + self.settings.ray_check_seconds
            reason = self._health()
            if reason is not None:
                self._lose_cluster(reason)
            return
        if now < self._next_recover:
            return
        self._recover_attempts += 1
        attempt = self._recover_attempts
        recover = getattr(self.launcher, "recover", None)
        try:
            if recover is not None:
                log.info("restarting the lost cluster (attempt %d)", attempt)
                recover()
            reason = self._health()
        except Exception as exc:  # noqa: BLE001 - try again later
            reason = one_line(exc)
        if reason is None:
            log.warning("cluster back after %.0f s and %d attempt(s); launching again",
                        time.monotonic() - self._cluster_down_at, attempt)
            with self._lock:
                self._cluster_down = None
            self._recover_backoff.reset()
            self._next_cluster_check = time.monotonic() + self.settings.ray_check_seconds
            self.problems.clear("ray")
            self._wake.set()
            return
        delay = self._recover_backoff.next()
        self._next_recover = time.monotonic() + delay
        log.warning("cluster restart attempt %d failed (%s); next in %.0f s",
                    attempt, reason, delay)
        self.problems.set("ray", f"Ray cluster lost ({self._cluster_down}); launching "
                                 f"stopped; restart attempt {attempt} failed: {reason}; "
                                 f"next in {delay:.0f} s")

    def _lose_cluster(self, reason: str) -> None:
        """Marks the cluster lost: no more launches; live ones are requeued (without
        counting a failure) and relaunched once the cluster is back."""
        with self._lock:
            if self._cluster_down is not None:
                return
            self._cluster_down = reason
            self._cluster_down_at = time.monotonic()
            self._recover_backoff.reset()
            self._recover_attempts = 0
            self._next_recover = time.monotonic() + self._recover_backoff.next()
            launches = list(self._active.values())
        log.error("cluster lost: %s; launching stopped, %d launch(es) requeued",
                  reason, len(launches))
        self.problems.set("ray", f"Ray cluster lost since {clock()} ({reason}); launching "
                                 "stopped, restarting")
        _cancel_aside([self._detach(la, reason) for la in launches])
        self._wake.set()

    def _detach(self, la: _Launch, reason: str) -> Stream | None:
        """Forgets a launch lost with its cluster and queues its requeue; returns its
        stream, to be cancelled (None if it was detached already)."""
        with self._lock:
            if la.lost:
                return None
            la.lost = la.cancelled = True
            if self._active.get(la.experiment_id) is la:
                del self._active[la.experiment_id]
        self._put(la.experiment_id, la.token, Lost(reason))
        return la.stream

    # ------------------------------------------------------------------- writer

    def _writer_loop(self) -> None:
        stopping = False
        while True:
            if self._held:
                self._writer_wake.wait(0.05 if self._stop.is_set() else self._write_backoff.current)
                self._writer_wake.clear()
            items: list[tuple[Envelope | Stop, float]] = list(self._held)
            self._held = []
            if not items:
                try:
                    items.append((self._queue.get(timeout=0.5), 0.0))
                except queue.Empty:
                    continue
            while len(items) < self.batch_limit:
                try:
                    items.append((self._queue.get_nowait(), 0.0))
                except queue.Empty:
                    break
            if any(isinstance(m, Stop) for m, _ in items):
                stopping = True
            self._write([(m, t) for m, t in items if isinstance(m, Envelope)], final=stopping)
            if stopping:
                break

    def write(self, batch: Iterable[Envelope]) -> int:
        """Commits a batch of stream messages in one transaction; the write path.

        Falls back to one transaction per message if the batch fails, so one bad
        message cannot hold back the others. Messages refused by the database itself
        (an operational error) are held for a retry (see the module's docstring).
        Returns the trials committed.
        """
        return self._write([(m, 0.0) for m in batch])

    def _write(self, items: list[tuple[Envelope, float]], *, final: bool = False) -> int:
        if not items:
            return 0
        batch = [m for m, _ in items]
        try:
            with self.db.session() as s:
                n, wake = self._apply(s, batch)
        except Exception as exc:  # noqa: BLE001
            n, wake = self._write_one_by_one(items, exc, final=final)
        else:
            for m in batch:
                self._done(m)
            self._write_works()
        self.committed += n
        if wake:
            self._wake.set()
        return n

    def _write_one_by_one(
        self, items: list[tuple[Envelope, float]], exc: Exception, *, final: bool
    ) -> tuple[int, bool]:
        if transient_db_error(exc):  # the database refuses writes: hold all, in order
            self._hold(items, exc, final=final)
            return 0, False
        log.warning("batch of %d failed (%s); writing one by one", len(items), one_line(exc))
        n, wake = 0, False
        for i, (m, _since) in enumerate(items):
            try:
                with self.db.session() as s:
                    k, w = self._apply(s, [m])
            except Exception as err:  # noqa: BLE001
                if transient_db_error(err):
                    self._hold(items[i:], err, final=final)
                    break
                log.exception("message %s of experiment %d refused", _kind(m), m.experiment_id)
                self._give_up(m, err, 0.0)
                continue
            self._done(m)
            n += k
            wake = wake or w
        else:
            self._write_works()
        return n, wake

    def _hold(self, items: list[tuple[Envelope, float]], exc: Exception, *, final: bool) -> None:
        """Keeps messages the database refused for a retry, or gives up those that have
        waited ``write_retry_seconds`` (all of them when the writer stops)."""
        now = time.monotonic()
        reason = one_line(exc)
        if self._write_failing_since is None:
            self._write_failing_since = now
            log.error("database writes failing: %s; holding %d message(s) for a retry",
                      reason, len(items))
            self._failing_clock = clock()
        keep: list[tuple[Envelope, float]] = []
        for m, since in items:
            since = since or now
            if final:
                self._done(m)  # the next start resumes it from its last committed trial
            elif now - since >= self.settings.write_retry_seconds:
                self._give_up(m, exc, now - since)
            else:
                keep.append((m, since))
        if final and items:
            log.error("stopping with %d message(s) the database refused (%s); their "
                      "experiments resume from the last committed trial on the next start",
                      len(items), reason)
        self._held = keep
        delay = self._write_backoff.next()
        self.problems.set("write", f"database writes failing since {self._failing_clock}: "
                                   f"{reason} ({len(keep)} message(s) held, next try in "
                                   f"{delay:.1f} s)")

    def _give_up(self, m: Envelope, exc: BaseException, waited: float) -> None:
        """A message is lost for good: its launch is cancelled and its experiment
        relaunched from its last committed trial (at the next supervisor step)."""
        eid, token = m.experiment_id, m.token
        self.dropped += 1
        log.error("message %s of experiment %d given up after %.1f s: %s; the experiment "
                  "is relaunched from its last committed trial", _kind(m), eid, waited,
                  one_line(exc))
        with self._lock:
            if token:
                self._broken.add(token)
            la = self._active.get(eid)
        if la is not None and la.token == token and not la.cancelled:
            self._cancel(la)
        self._done(m)
        self._wake.set()

    def _write_works(self) -> None:
        if self._write_failing_since is not None:
            log.warning("database writes work again after %.1f s",
                        time.monotonic() - self._write_failing_since)
            self._write_failing_since = None
            self.problems.clear("write")
        self._write_backoff.reset()

    def _apply(self, s: Any, batch: list[Envelope]) -> tuple[int, bool]:
        committed = 0
        wake = False
        with self._lock:
            broken = set(self._broken)
        # Consecutive trials of one launch are committed together (one compare-and-set);
        # any other message of that experiment flushes them first, keeping its order.
        pending: dict[int, tuple[str, list[dict[str, Any]]]] = {}

        def flush(eid: int) -> None:
            nonlocal committed
            token, recs = pending.pop(eid)
            statuses = store.commit_trials(s, eid, token, recs)
            committed += statuses.count("ok")
            if "gap" in statuses:
                log.error("experiment %d: trials out of order in %s", eid,
                          [r.get("number") for r in recs])

        for env in batch:
            eid, token, msg = env.experiment_id, env.token, env.message
            if token in broken:  # its experiment is relaunched; the rest of it is stale
                continue
            if isinstance(msg, Trial):
                if eid in pending and pending[eid][0] != token:
                    flush(eid)
                pending.setdefault(eid, (token, []))[1].append(msg.fields())
                continue
            if eid in pending:
                flush(eid)
            match msg:
                case Start(node=node, pid=pid, provenance=provenance):
                    store.record_worker(s, eid, token, node=node, pid=pid,
                                        provenance=dict(provenance))
                case End():
                    new = store.finish_stream(s, eid, token)
                    wake = True
                    log.info("experiment %d stream ended: %s", eid, new)
                case Error(reason=reason):
                    new = store.fail_or_retry(
                        s, eid, token, reason, max_retries=self.settings.max_retries
                    )
                    wake = True
                    if new is not None:
                        log.warning("experiment %d launch died (%s): %s", eid, new, reason)
                case Lost(reason=reason):
                    if store.requeue_launch(s, eid, token,
                                            f"relaunched: cluster lost ({reason})"):
                        log.warning("experiment %d requeued: its cluster was lost", eid)
                    wake = True
        for eid in list(pending):
            flush(eid)
        return committed, wake


def _kind(env: Envelope) -> str:
    """The name of a message's type, for the log."""
    return type(env.message).__name__


def _cancel_aside(maybe_streams: list[Stream | None]) -> None:
    """Cancels streams from one short-lived thread: best effort (a dead cluster may not
    answer), and the thread that lost them must not wait."""
    streams = [s for s in maybe_streams if s is not None]
    if not streams:
        return

    def cancel_all() -> None:
        for stream in streams:
            stream.cancel()

    threading.Thread(target=cancel_all, name="nursery-cancel", daemon=True).start()


def _describe(exc: BaseException) -> str:
    if isinstance(exc, ClusterLost):
        return " ".join(str(exc).split())[:2000] or "cluster lost"
    from service.runtime import describe_error

    return describe_error(exc)
