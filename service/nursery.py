"""The service object an app holds: settings, the database, the lease and the dispatcher."""

from __future__ import annotations

import logging
import threading

from db import Database
from service.dispatcher import Dispatcher, Launcher
from service.evolution import Stepper
from service.lease import Lease, LeaseHeld
from service.settings import Settings

log = logging.getLogger(__name__)

__all__ = ["LeaseHeld", "Nursery"]


class Nursery:
    """One service: opens (and migrates) the database; ``start()`` takes the database's
    service lease and runs the dispatcher.

    Args:
        settings: the service's settings.
        launcher: how experiments run (Ray streaming tasks by default).
    """

    def __init__(self, settings: Settings, launcher: Launcher | None = None) -> None:
        self.settings = settings
        self.db = Database(settings.db_url)
        self.db.migrate()
        self._launcher = launcher
        self.dispatcher: Dispatcher | None = None
        self.lease = Lease(
            self.db,
            seconds=settings.lease_seconds,
            heartbeat_seconds=settings.lease_heartbeat_seconds,
            on_lost=self._lease_lost,
        )
        self._owns_ray = False
        self._lock = threading.RLock()
        # ends generations and queues the next ones while this service dispatches
        self._evolution = Stepper(self.db, settings.poll_seconds, on_move=self.wake)

    def acquire(self) -> None:
        """Takes the database's service lease (``start()`` does it too).

        Raises:
            LeaseHeld: another live service dispatches on this database.
        """
        self.lease.acquire()

    def start(self) -> None:
        """Takes the lease, starts Ray (local, or joins ``RAY_ADDRESS``) and the
        dispatcher.

        Raises:
            LeaseHeld: another live service dispatches on this database; nothing started.
        """
        with self._lock:
            if self.dispatcher is not None:
                return
            self.lease.acquire()
            try:
                launcher = self._launcher
                if launcher is None:
                    from service.runtime import RayLauncher, init_ray, ray

                    self._owns_ray = self._owns_ray or not ray.is_initialized()
                    init_ray(self.settings)
                    launcher = RayLauncher(self.settings.ray_scheduling, settings=self.settings)
                self.dispatcher = Dispatcher(self.settings, self.db, launcher)
                resumed = self.dispatcher.start()
                self._evolution.start()
            except BaseException:
                self.dispatcher = None
                self.lease.release()
                raise
        log.info("dispatcher started; %d experiment(s) resume", len(resumed))

    def stop(self) -> None:
        """Stops the dispatcher and releases the lease; running experiments stay
        ``running`` and resume on the next start."""
        with self._lock:
            self._evolution.stop()
            if self.dispatcher is not None:
                self.dispatcher.stop()
                self.dispatcher = None
            self.lease.release()

    def _lease_lost(self, reason: str) -> None:
        """Another service took the lease over: this one stops dispatching at once.

        Runs in the lease's heartbeat thread, which :meth:`stop` joins: so it takes no
        lock (stopping a dispatcher twice is harmless)."""
        d, self.dispatcher = self.dispatcher, None
        if d is not None:
            d.stop()

    def health(self) -> str | None:
        """Why the service is degraded (database writes failing, the Ray cluster lost,
        the lease in trouble), or None when it is fine."""
        reasons = []
        if self.lease.problem:
            reasons.append(self.lease.problem)
        d = self.dispatcher
        if d is not None and (r := d.problem()):
            reasons.append(r)
        return "; ".join(reasons) or None

    def wake(self) -> None:
        if self.dispatcher is not None:
            self.dispatcher.wake()

    def close(self) -> None:
        """Stops, closes the database and shuts down the Ray this service started."""
        self.stop()
        self.db.dispose()
        if self._owns_ray:
            from service.runtime import ray

            try:
                ray.shutdown()
            except Exception as exc:  # noqa: BLE001 - going away anyway
                log.warning("ray.shutdown: %s", exc)
            self._owns_ray = False
