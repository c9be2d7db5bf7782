"""The service object an app holds: settings, the database and the dispatcher."""

from __future__ import annotations

import logging

from db import Database
from service.dispatcher import Dispatcher, Launcher
from service.settings import Settings

log = logging.getLogger(__name__)


class Nursery:
    """One service: opens (and migrates) the database; ``start()`` runs the dispatcher.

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

    def start(self) -> None:
        """Starts Ray (local, or joins ``RAY_ADDRESS``) and the dispatcher."""
        if self.dispatcher is not None:
            return
        launcher = self._launcher
        if launcher is None:
            from service.runtime import RayLauncher, init_ray

            init_ray(self.settings)
            launcher = RayLauncher(self.settings.ray_scheduling)
        self.dispatcher = Dispatcher(self.settings, self.db, launcher)
        resumed = self.dispatcher.start()
        log.info("dispatcher started; %d experiment(s) resume", len(resumed))

    def stop(self) -> None:
        """Stops the dispatcher; running experiments stay ``running`` and resume on the
        next start."""
        if self.dispatcher is not None:
            self.dispatcher.stop()
            self.dispatcher = None

    def wake(self) -> None:
        if self.dispatcher is not None:
            self.dispatcher.wake()

    def close(self) -> None:
        self.stop()
        self.db.dispose()
