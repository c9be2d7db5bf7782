"""One service per database: the lease row (refusal naming the holder, heartbeat, stale
takeover, a dead holder on this host, release on a clean stop), and ``serve`` failing
fast, with one line, on a busy port or a held lease."""

from __future__ import annotations

import datetime as dt
import os
import socket
import subprocess
import sys
import time

import pytest
from sqlalchemy import update

from db import store
from db.models import ServiceLease, utcnow
from service import experiments, grids
from service.lease import Lease, LeaseHeld
from service.nursery import Nursery
from tests.service.support import REPO, FakeLauncher, free_port, settings_for, wait_for


def make(tmp_path, **kw):
    return Nursery(settings_for(tmp_path, **kw), launcher=FakeLauncher(delay=0.02))


def lease_row(n):
    with n.db.session(write=False) as s:
        return store.get_lease(s)


def test_second_service_on_one_database_refuses_naming_the_first(tmp_path):
    a, b = make(tmp_path), make(tmp_path)
    a.start()
    try:
        row = lease_row(a)
        assert (row["host"], row["pid"]) == (socket.gethostname(), os.getpid())
        with pytest.raises(LeaseHeld) as err:
            b.start()
        msg = str(err.value)
        assert "\n" not in msg
        assert f"host {socket.gethostname()}" in msg and f"pid {os.getpid()}" in msg
        assert f"since {row['started_at']:%Y-%m-%d %H:%M:%S}" in msg
        assert b.dispatcher is None and lease_row(a)["holder"] == a.lease.holder
        assert a.health() is None
    finally:
        b.close()
        a.close()


def test_heartbeat_renews_the_lease(tmp_path):
    n = make(tmp_path, lease_seconds=3, lease_heartbeat_seconds=0.1)
    n.start()
    try:
        first = lease_row(n)["heartbeat_at"]
        wait_for(lambda: lease_row(n)["heartbeat_at"] > first, 5)
        assert lease_row(n)["started_at"] <= first
    finally:
        n.close()


def test_release_on_clean_stop_lets_the_next_service_start(tmp_path):
    a = make(tmp_path)
    _, (eid,) = grids.create_grid(
        a.db, a.settings, name="g", bodies=["spider"], controllers=["open_loop"], runs=1,
        trials=500, trial_seconds=1.0, seed=1,
    )
    a.start()
    wait_for(lambda: experiments.get_experiment(a.db, eid)["trials_done"] >= 3, 20)
    a.close()
    assert lease_row(a) is None
    assert experiments.get_experiment(a.db, eid)["state"] == "running"  # resumes next start
    b = make(tmp_path)
    try:
        b.start()
        assert lease_row(b)["holder"] == b.lease.holder
        wait_for(lambda: experiments.get_experiment(b.db, eid)["launches"] == 2, 20)
    finally:
        b.close()


def _started(n) -> bool:
    try:
        n.start()
    except LeaseHeld:
        return False
    return True


def test_stale_lease_is_taken_over_and_its_holder_stops_dispatching(tmp_path):
    a = make(tmp_path, lease_seconds=1.5, lease_heartbeat_seconds=0.2)
    b = make(tmp_path, lease_seconds=1.5, lease_heartbeat_seconds=0.2)
    a.start()
    try:
        with pytest.raises(LeaseHeld):
            b.start()
        a.lease.heartbeat_seconds = 4.0  # the holder falls silent (frozen, cut off)
        t0 = time.monotonic()
        wait_for(lambda: _started(b), 5, every=0.1)
        assert time.monotonic() - t0 >= 1.0  # not before it was stale
        assert lease_row(b)["holder"] == b.lease.holder
        # the old holder finds out at its next heartbeat and stops dispatching
        wait_for(lambda: a.dispatcher is None, 8)
        reason = a.health()
        assert "lease lost" in reason and f"pid {os.getpid()}" in reason, reason
        assert b.health() is None and b.dispatcher.running
    finally:
        a.close()
        assert lease_row(b)["holder"] == b.lease.holder  # a, no longer the holder, left it
        b.close()
    assert lease_row(b) is None


def test_lease_of_a_dead_process_on_this_host_is_taken_at_once(tmp_path):
    n = make(tmp_path)
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    now = utcnow()
    with n.db.session() as s:
        store.insert_lease(s, holder="killed", host=socket.gethostname(), pid=dead.pid,
                           now=now)
    try:
        n.start()
        assert lease_row(n)["holder"] == n.lease.holder
    finally:
        n.close()


def test_fresh_lease_of_another_host_is_respected(tmp_path):
    n = make(tmp_path)
    with n.db.session() as s:
        store.insert_lease(s, holder="other", host="elsewhere", pid=1,
                           now=utcnow() - dt.timedelta(seconds=5))
    held = r"host elsewhere, pid 1, since .* \(last heartbeat 5 s ago\)"
    with pytest.raises(LeaseHeld, match=held):
        n.start()
    with n.db.session() as s:  # silent for longer than lease_seconds (30 s)
        s.execute(update(ServiceLease).values(heartbeat_at=utcnow() - dt.timedelta(seconds=31)))
    try:
        n.start()
        assert lease_row(n)["holder"] == n.lease.holder
    finally:
        n.close()


def test_lease_alone_acquire_release(tmp_path):
    n = make(tmp_path)
    lease = Lease(n.db, seconds=30)
    lease.acquire()
    lease.acquire()  # idempotent
    assert lease_row(n)["holder"] == lease.holder
    lease.release()
    lease.release()
    assert lease_row(n) is None
    n.close()


# ----------------------------------------------------------------- serve fails fast


def _serve(env, timeout=60):
    t0 = time.monotonic()
    p = subprocess.run([sys.executable, "-c", "from api.app import serve; serve()"],
                       cwd=REPO, env=env, capture_output=True, text=True, timeout=timeout)
    return p, time.monotonic() - t0


def _env(tmp_path, port):
    return {**os.environ, "NURSERY_DB_URL": f"sqlite:///{tmp_path}/svc.db",
            "NURSERY_PORT": str(port), "NURSERY_LOG_LEVEL": "warning",
            "RAY_ADDRESS": "127.0.0.1:1"}  # never reached: nothing may start Ray


def test_serve_on_a_busy_port_fails_fast_with_one_line(tmp_path):
    busy = socket.socket()
    busy.bind(("127.0.0.1", 0))
    busy.listen()
    port = busy.getsockname()[1]
    try:
        p, took = _serve(_env(tmp_path, port))
    finally:
        busy.close()
    assert p.returncode == 1
    lines = p.stderr.strip().splitlines()
    assert lines == [f"error: cannot listen on 127.0.0.1:{port}: Address already in use"], p.stderr
    assert not (tmp_path / "svc.db").exists()  # nothing started, not even the database
    assert took < 30


def test_serve_on_a_held_database_fails_fast_naming_the_holder(tmp_path):
    n = Nursery(settings_for(tmp_path, db_url=f"sqlite:///{tmp_path}/svc.db"),
                launcher=FakeLauncher())
    n.acquire()
    try:
        p, _ = _serve(_env(tmp_path, free_port()))
    finally:
        n.close()
    assert p.returncode == 1
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1, p.stderr
    assert lines[0].startswith("error: database sqlite:///") and "in use by another" in lines[0]
    assert f"host {socket.gethostname()}, pid {os.getpid()}, since " in lines[0]
