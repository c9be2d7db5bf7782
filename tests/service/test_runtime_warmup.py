"""The service warms its Ray workers at start, and a failing warm-up stops nothing.

Both tests start a real :class:`service.nursery.Nursery` with the Ray launcher on the
session's local cluster: the launcher it makes runs one warm-up task per live node,
whose worker reports which of the worker stack's modules it now holds.
"""

from __future__ import annotations

import logging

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
