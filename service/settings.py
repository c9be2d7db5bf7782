"""The service's settings: the one reader of the environment.

Every field reads ``NURSERY_<FIELD>`` (``NURSERY_DB_URL``, ``NURSERY_TOKEN``, ...),
except the Ray ones, which read Ray's own variables (``RAY_ADDRESS``,
``RAY_AUTH_MODE``, ``RAY_USAGE_STATS_ENABLED``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

from pydantic import AliasChoices, Field, field_validator
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict


class Settings(BaseSettings):
    """Settings of one service process.

    Attributes:
        db_url: SQLAlchemy URL; a SQLite file ``nursery.db`` in the working folder by
            default (``NURSERY_DB_URL``; PostgreSQL works the same).
        token: with it set, every request but ``/health`` needs
            ``Authorization: Bearer <token>`` (``NURSERY_TOKEN``); set but empty is
            an error, not "no token".
        host, port: where ``serve`` listens (loopback by default).
        allowed_hosts: names a request's ``Host`` header may give besides the loopback
            names and ``host`` (``NURSERY_ALLOWED_HOSTS``, comma-separated; ``*``: any).
        max_body_bytes: the largest request body (``NURSERY_MAX_BODY_BYTES``, 1 MiB).
        max_running: experiments run at once (one CPU each); 0 = the Ray cluster's CPUs.
        max_grid_experiments, max_grid_trials: the grid size cap a request is held to.
        max_body_modules: the most modules a new custom body may have (1-1024; the
            default is ``robots.body.MAX_BODY_MODULES``, 256).
        max_retries: relaunches of an experiment whose worker died, before ``failed``.
        dispatch: run the dispatcher in the app (False: a read-only API / tests).
        poll_seconds: how often the dispatcher looks at the queue when not woken.
        orphan_seconds: an experiment ``running`` with no live launch in this service
            (a lost message, a dead stream) for this long is relaunched from its last
            committed trial.
        write_retry_seconds: how long the writer retries a message the database refuses
            (with backoff) before it gives the message up and relaunches its experiment.
        ray_check_seconds: how often the Ray cluster's health is checked.
        ray_backoff_seconds, ray_backoff_max_seconds: the first and the longest wait
            between two attempts to restart (or reconnect to) a lost Ray cluster.
        lease_seconds: a service lease whose holder is silent for this long is stale and
            may be taken over by another service on the same database.
        lease_heartbeat_seconds: how often the holder renews its lease.
        retest_jobs: noise retests run at once (each a job of replays on the workers);
            more wait in the queue (``service.jobs``).
        retest_timeout_seconds: a retest job whose replays are not all back this long
            after they were sent fails (and stores nothing).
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
    allowed_hosts: Annotated[list[str], NoDecode] = Field(default_factory=list)
    max_body_bytes: int = Field(default=1024 * 1024, ge=1024, le=1024**3)
    log_level: str = "info"

    max_running: int = Field(default=0, ge=0)
    max_grid_experiments: int = Field(default=1000, ge=1)
    max_grid_trials: int = Field(default=1_000_000, ge=1)
    # le: robots.body.MAX_BODY_MODULES_CEILING
    max_body_modules: int = Field(default=256, ge=1, le=1024)
    max_retries: int = Field(default=3, ge=0)
    dispatch: bool = True
    poll_seconds: float = Field(default=1.0, gt=0)
    orphan_seconds: float = Field(default=10.0, gt=0)
    write_retry_seconds: float = Field(default=60.0, ge=0)
    ray_check_seconds: float = Field(default=5.0, gt=0)
    ray_backoff_seconds: float = Field(default=1.0, gt=0)
    ray_backoff_max_seconds: float = Field(default=60.0, gt=0)
    lease_seconds: float = Field(default=30.0, gt=0)
    lease_heartbeat_seconds: float = Field(default=5.0, gt=0)
    retest_jobs: int = Field(default=2, ge=1, le=64)
    retest_timeout_seconds: float = Field(default=6 * 3600.0, gt=0)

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

    @field_validator("token")
    @classmethod
    def _token_not_empty(cls, value: str | None) -> str | None:
        if value is not None and not value.strip():
            raise ValueError("NURSERY_TOKEN is set but empty: give a token, or unset it")
        return value

    @field_validator("allowed_hosts", mode="before")
    @classmethod
    def _comma_separated(cls, value: object) -> object:
        if isinstance(value, str):
            return [h.strip() for h in value.split(",") if h.strip()]
        return value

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
