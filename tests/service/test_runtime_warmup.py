"""The service warms its Ray workers at start, and a failing warm-up stops nothing.

Both tests start a real :class:`service.nursery.Nursery` with the Ray launcher on the
session's local cluster: the launcher it makes runs one warm-up task per live node,
whose worker reports which of the worker stack's modules it now holds.
"""

from __future__ import annotations

import logging
import threading

from service import runtime
from service.nursery import Nursery
from tests.service.support import settings_for


def _alive_nodes() -> list[str]:
    return sorted(n["NodeID"] for n in runtime.ray.nodes()
                  if n.get("Alive") and n.get("Resources", {}).get("CPU", 0) >= 1)


def test_the_service_start_warms_each_node_once(tmp_path, ray_address) -> None:
    nursery = Nursery(settings_for(tmp_path))
    try:
        nursery.start()
        warm = nursery.dispatcher.launcher.warm_up
        assert warm is not None and warm.wait(240)
        assert warm.errors == []
        assert sorted(r["node"] for r in warm.results) == _alive_nodes()
        for res in warm.results:
            # what the worker process holds after the task, not what it was asked for
            assert res["modules"] == list(runtime.WARM_MODULES)
            # it built (or loaded) the compiled IMC step, so no experiment waits for it
            assert res["imc_step"] == "compiled"
    finally:
        nursery.close()


def test_a_failing_warm_up_is_logged_and_the_service_starts(
    tmp_path, ray_address, monkeypatch, caplog
) -> None:
    monkeypatch.setattr(runtime, "WARM_MODULES", ("json", "no_such_module_for_a_warm_up"))
    caplog.set_level(logging.WARNING, logger="service.runtime")
    nursery = Nursery(settings_for(tmp_path))
    try:
        nursery.start()
        assert nursery.dispatcher is not None
        warm = nursery.dispatcher.launcher.warm_up
        assert warm.wait(240)
        assert warm.results == []
        assert len(warm.errors) == len(_alive_nodes())
        assert all("no_such_module_for_a_warm_up" in e for e in warm.errors)
        logged = [r.getMessage() for r in caplog.records if r.name == "service.runtime"]
        assert any(m.startswith("warm-up failed") and "no_such_module_for_a_warm_up" in m
                   for m in logged)
        assert nursery.health() is None
    finally:
        nursery.close()


def test_stopping_a_warm_up_that_waits_ends_its_thread(ray_address, monkeypatch) -> None:
    """A warm-up still waiting when the service stops must not be left inside a call
    into Ray: Ray's shutdown would then end the whole process."""
    ray = runtime.ray

    @ray.remote(num_cpus=0, max_concurrency=2)
    class Gate:
        def __init__(self) -> None:
            self._open = threading.Event()

        def wait(self) -> dict:
            self._open.wait()
            return {}

        def open(self) -> None:
            self._open.set()

    gate = Gate.options(name="warm-up-gate").remote()

    @ray.remote(num_cpus=0, max_retries=0)
    def held_at_the_gate(modules):
        return ray.get(ray.get_actor("warm-up-gate").wait.remote())

    monkeypatch.setattr(runtime, "warm_up_worker", held_at_the_gate)
    try:
        warm = runtime.WarmUp(timeout=600).start()
        assert warm._thread is not None and warm._thread.is_alive()
        assert not warm.wait(0.5)  # it waits for a task held at the gate
        warm.stop(timeout=10)
        assert not warm._thread.is_alive()
        assert warm.wait(0)
        assert warm.results == [] and warm.errors == []
    finally:
        ray.get(gate.open.remote())
        ray.kill(gate)


def test_the_dispatcher_stops_the_launchers_warm_up(tmp_path, ray_address) -> None:
    nursery = Nursery(settings_for(tmp_path))
    try:
        nursery.start()
        warm = nursery.dispatcher.launcher.warm_up
        assert warm is not None
        nursery.stop()
        assert warm._stopping.is_set()
        assert warm._thread is not None and not warm._thread.is_alive()
    finally:
        nursery.close()
