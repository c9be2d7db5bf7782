"""The dispatcher: turns queued experiments into worker streams and commits their trials.

Three kinds of thread:

* the scheduler: claims queued experiments (``queued -> running``, compare-and-set
  under a fresh launch token) up to the concurrency cap, launches each with its
  committed history and newest checkpoint, and cancels launches whose experiment was
  cancelled;
* one consumer per launch, which only reads its stream and queues the messages;
* the writer, the only thread that writes trials: it drains the queue and commits a
  batch of messages per transaction (one trial at a time when the load is light).

A launch that dies (a task error, a killed worker, a lost node) goes back to the queue
and resumes from its last committed trial, at most ``max_retries`` times; then the
experiment is ``failed`` with the reason. On start every experiment left ``running``
(a killed service) is queued again and resumes the same way.
"""

from __future__ import annotations

import logging
import math
import queue
import threading
import time
import uuid
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

from db import RUNNING, Database, store
from service.settings import Settings

log = logging.getLogger(__name__)


class Stream(Protocol):
    def __iter__(self) -> Iterator[dict[str, Any]]: ...

    def cancel(self) -> None: ...


class Launcher(Protocol):
    def launch(
        self,
        spec: dict[str, Any],
        history: Sequence[tuple[list[float], float | None]],
        checkpoint: bytes | None,
    ) -> Stream: ...

    def capacity(self) -> int: ...


@dataclass
class _Launch:
    experiment_id: int
    token: str
    stream: Stream | None = None
    thread: threading.Thread | None = None
    cancelled: bool = False
    started: float = field(default_factory=time.monotonic)


def experiment_spec(exp: Any) -> dict[str, Any]:
    """The worker spec (``workers.spec.ExperimentSpec`` fields) of a stored experiment."""
    return {
        "body": exp.body,
        "controller": exp.controller,
        "learner": exp.learner,
        "seed": int(exp.seed),
        "trials": int(exp.trials_total),
        "trial_seconds": float(exp.trial_seconds),
        "learner_options": dict(exp.learner_options or {}),
        "controller_options": dict(exp.controller_options or {}),
        "target_direction": float(exp.target_direction or 0.0),
        "body_yaml": exp.body_yaml,
        "servo": exp.servo or "position",
        "servo_options": dict(exp.servo_options or {}),
    }


class Dispatcher:
    """Runs queued experiments and commits their trials.

    Args:
        settings: ``max_running``, ``max_retries`` and ``poll_seconds`` are used.
        db: the database (already migrated).
        launcher: makes a worker stream; :class:`service.runtime.RayLauncher` by default.
    """

    def __init__(self, settings: Settings, db: Database, launcher: Launcher | None = None) -> None:
        if launcher is None:
            from service.runtime import RayLauncher

            launcher = RayLauncher(settings.ray_scheduling)
        self.settings = settings
        self.db = db
        self.launcher = launcher
        self._active: dict[int, _Launch] = {}
        self._lock = threading.Lock()
        self._queue: queue.Queue[tuple[str, int, str, Any]] = queue.Queue()
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self.committed = 0  # trials committed by this dispatcher (for tests and benches)
        self.batch_limit = 1000

    # ---------------------------------------------------------------- lifecycle

    def start(self) -> list[int]:
        """Re-queues experiments left running, then starts the scheduler and the writer.

        Returns:
            The ids of the experiments that were running and will resume.
        """
        with self.db.session() as s:
            resumed = store.requeue_running(s)
        if resumed:
            log.info("resuming experiments %s", resumed)
        self._stop.clear()
        self._threads = [
            threading.Thread(target=self._writer_loop, name="nursery-writer", daemon=True),
            threading.Thread(target=self._scheduler_loop, name="nursery-scheduler", daemon=True),
        ]
        for t in self._threads:
            t.start()
        return resumed

    def stop(self, timeout: float = 10.0) -> None:
        """Stops launching, cancels live launches (left ``running`` for the next start),
        commits what already arrived and joins the threads."""
        self._stop.set()
        self._wake.set()
        with self._lock:
            launches = list(self._active.values())
        for la in launches:
            la.cancelled = True
            if la.stream is not None:
                la.stream.cancel()
        deadline = time.monotonic() + timeout
        for la in launches:
            if la.thread is not None:
                la.thread.join(max(0.0, deadline - time.monotonic()))
        self._queue.put(("stop", 0, "", None))
        for t in self._threads:
            t.join(max(0.1, deadline - time.monotonic()))
        self._threads = []

    def wake(self) -> None:
        """Looks at the queue now (after a grid was added or an action taken)."""
        self._wake.set()

    @property
    def running(self) -> bool:
        return bool(self._threads) and not self._stop.is_set()

    def active_ids(self) -> list[int]:
        with self._lock:
            return sorted(self._active)

    def capacity(self) -> int:
        cap = self.settings.max_running
        return cap if cap > 0 else max(1, self.launcher.capacity())

    # ---------------------------------------------------------------- scheduler

    def _scheduler_loop(self) -> None:
        while not self._stop.is_set():
            try:
                self._reconcile()
                self._launch_queued()
            except Exception:  # noqa: BLE001 - keep scheduling; the DB may be busy
                log.exception("scheduler step failed")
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
                la.cancelled = True
                if la.stream is not None:
                    la.stream.cancel()

    def _launch_queued(self) -> None:
        with self._lock:
            free = self.capacity() - len(self._active)
            busy = set(self._active)
        if free <= 0:
            return
        with self.db.session(write=False) as s:
            ids = [i for i in store.queued_experiment_ids(s, free + len(busy)) if i not in busy]
        for eid in ids[:free]:
            if self._stop.is_set():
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
            self._queue.put(("error", experiment_id, token, f"launch failed: {exc}"))
            return
        la.thread = threading.Thread(
            target=self._consume, args=(la,), name=f"nursery-exp-{experiment_id}", daemon=True
        )
        la.thread.start()
        log.info("launched experiment %d from trial %d", experiment_id, len(history) + 1)

    def _consume(self, la: _Launch) -> None:
        try:
            assert la.stream is not None
            for msg in la.stream:
                self._queue.put((msg.get("kind", "trial"), la.experiment_id, la.token, msg))
            if not la.cancelled:
                self._queue.put(("end", la.experiment_id, la.token, None))
        except BaseException as exc:  # noqa: BLE001 - every way a task can die
            from service.runtime import describe_error

            # A launch we cancelled (experiment cancelled, or the service stopping and
            # leaving it running for the next start) is no failure.
            if not la.cancelled:
                self._queue.put(("error", la.experiment_id, la.token, describe_error(exc)))
        finally:
            with self._lock:
                if self._active.get(la.experiment_id) is la:
                    del self._active[la.experiment_id]

    # ------------------------------------------------------------------- writer

    def _writer_loop(self) -> None:
        stop = False
        while not stop:
            try:
                first = self._queue.get(timeout=0.5)
            except queue.Empty:
                continue
            batch = [first]
            while len(batch) < self.batch_limit:
                try:
                    batch.append(self._queue.get_nowait())
                except queue.Empty:
                    break
            if any(m[0] == "stop" for m in batch):
                stop = True
                batch = [m for m in batch if m[0] != "stop"]
            self.write(batch)

    def write(self, batch: Iterable[tuple[str, int, str, Any]]) -> int:
        """Commits a batch of stream messages in one transaction; the write path.

        Falls back to one transaction per message if the batch fails, so one bad
        message cannot hold back the others. Returns the trials committed.
        """
        batch = list(batch)
        if not batch:
            return 0
        try:
            with self.db.session() as s:
                n, wake = self._apply(s, batch)
        except Exception:  # noqa: BLE001
            log.exception("batch of %d failed; writing one by one", len(batch))
            n, wake = 0, False
            for m in batch:
                try:
                    with self.db.session() as s:
                        k, w = self._apply(s, [m])
                    n += k
                    wake = wake or w
                except Exception:  # noqa: BLE001
                    log.exception("message %s of experiment %d dropped", m[0], m[1])
        self.committed += n
        if wake:
            self._wake.set()
        return n

    def _apply(self, s: Any, batch: list[tuple[str, int, str, Any]]) -> tuple[int, bool]:
        committed = 0
        wake = False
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

        for kind, eid, token, payload in batch:
            if kind == "trial":
                if eid in pending and pending[eid][0] != token:
                    flush(eid)
                pending.setdefault(eid, (token, []))[1].append(payload)
                continue
            if eid in pending:
                flush(eid)
            if kind == "start":
                store.record_worker(
                    s,
                    eid,
                    token,
                    node=payload.get("node"),
                    pid=payload.get("pid"),
                    provenance=payload.get("provenance"),
                )
            elif kind == "end":
                new = store.finish_stream(s, eid, token)
                wake = True
                log.info("experiment %d stream ended: %s", eid, new)
            elif kind == "error":
                new = store.fail_or_retry(
                    s, eid, token, str(payload), max_retries=self.settings.max_retries
                )
                wake = True
                if new is not None:
                    log.warning("experiment %d launch died (%s): %s", eid, new, payload)
        for eid in list(pending):
            flush(eid)
        return committed, wake
