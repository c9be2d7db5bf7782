"""The service's settings: the one reader of the environment.

Every field reads ``NURSERY_<FIELD>`` (``NURSERY_DB_URL``, ``NURSERY_TOKEN``, ...),
except the Ray ones, which read Ray's own variables (``RAY_ADDRESS``,
``RAY_AUTH_MODE``, ``RAY_USAGE_STATS_ENABLED``).
"""

from __future__ import annotations

from pathlib import Path

from pydantic import AliasChoices, Field
from pydantic_settings import BaseSettings, SettingsConfigDict


class Settings(BaseSettings):
    """Settings of one service process.

    Attributes:
        db_url: SQLAlchemy URL; a SQLite file ``nursery.db`` in the working folder by
            default (``NURSERY_DB_URL``; PostgreSQL works the same).
        token: with it set, every request but ``/health`` needs
            ``Authorization: Bearer <token>`` (``NURSERY_TOKEN``).
        host, port: where ``serve`` listens (loopback by default).
        max_running: experiments run at once (one CPU each); 0 = the Ray cluster's CPUs.
        max_grid_experiments, max_grid_trials: the grid size cap a request is held to.
        max_retries: relaunches of an experiment whose worker died, before ``failed``.
        dispatch: run the dispatcher in the app (False: a read-only API / tests).
        poll_seconds: how often the dispatcher looks at the queue when not woken.
        ray_address: join this cluster; unset starts a local one bound to loopback.
        ray_num_cpus: CPUs of the local cluster (unset: all).
        ray_auth_mode: passed to Ray as ``RAY_AUTH_MODE`` (``disabled`` keeps Ray from
            writing ``~/.ray/auth_token`` for a loopback-only local cluster).
        ray_usage_stats: Ray's usage statistics (off).
        ray_scheduling: ``SPREAD`` (experiments spread over nodes) or ``DEFAULT``.
        media_dir: where rendered body pictures and gait animations are cached; unset:
            ``<database file>.media`` beside a SQLite file, else ``nursery-media`` in
            the working folder (see :meth:`media_path`).
        dashboard: serve the browser dashboard at ``/`` (when it is installed).
        mujoco_gl: MuJoCo's offscreen GL backend for pictures and gaits (``MUJOCO_GL``;
            ``egl`` by default); it takes effect only if set before ``mujoco`` is
            imported, which :func:`service.settings.apply_process_environment` does.
    """

    model_config = SettingsConfigDict(env_prefix="NURSERY_", extra="ignore", populate_by_name=True)

    db_url: str = "sqlite:///nursery.db"
    token: str | None = None
    host: str = "127.0.0.1"
    port: int = Field(default=8000, ge=0, le=65535)
    log_level: str = "info"

    max_running: int = Field(default=0, ge=0)
    max_grid_experiments: int = Field(default=1000, ge=1)
    max_grid_trials: int = Field(default=1_000_000, ge=1)
    max_retries: int = Field(default=3, ge=0)
    dispatch: bool = True
    poll_seconds: float = Field(default=1.0, gt=0)

    ray_address: str | None = Field(
        default=None, validation_alias=AliasChoices("RAY_ADDRESS", "NURSERY_RAY_ADDRESS")
    )
    ray_num_cpus: int | None = Field(default=None, ge=1)
    ray_auth_mode: str | None = Field(
        default="disabled", validation_alias=AliasChoices("RAY_AUTH_MODE", "NURSERY_RAY_AUTH_MODE")
    )
    ray_usage_stats: bool = Field(
        default=False,
        validation_alias=AliasChoices("RAY_USAGE_STATS_ENABLED", "NURSERY_RAY_USAGE_STATS"),
    )
    ray_scheduling: str = Field(default="SPREAD", pattern="^(SPREAD|DEFAULT)$")

    media_dir: Path | None = None
    dashboard: bool = True
    mujoco_gl: str | None = Field(
        default="egl", validation_alias=AliasChoices("MUJOCO_GL", "NURSERY_MUJOCO_GL")
    )

    def media_path(self) -> Path:
        """The folder of the media cache (``media_dir``, or derived from ``db_url``)."""
        if self.media_dir is not None:
            return Path(self.media_dir)
        if self.db_url.startswith("sqlite:///") and ":memory:" not in self.db_url:
            return Path(self.db_url[len("sqlite:///"):] + ".media")
        return Path("nursery-media")


def apply_process_environment(settings: Settings) -> None:
    """Writes the variables libraries read at import time into this process's
    environment (and so its children's): ``MUJOCO_GL``. Call before ``mujoco`` loads."""
    import os

    if settings.mujoco_gl:
        os.environ["MUJOCO_GL"] = settings.mujoco_gl
