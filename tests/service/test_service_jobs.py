"""The retest's replays on the session's Ray cluster, with a stub replay task: progress
as replays come back (``ray.wait``), a failed replay, and the timeout."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from service import retest
from service.retest import ReplayFailed, ReplayJob, ReplayTimeout
from service.settings import Settings


def stub_task(ray):
    """A replay task that waits until the file ``spec["gate"]`` exists (if named; at most
    ``spec["wait"]`` s, then it fails), fails if ``spec["fail"]``, and answers its noise
    seed as the fitness (defined here: pickled by value for Ray)."""

    def replay(spec, params, checkpoint, noise_sigma, noise_seed):
        import os
        import time as _time

        gate = spec.get("gate")
        if gate is not None:
            deadline = _time.monotonic() + spec.get("wait", 60.0)
            while not os.path.exists(gate.format(seed=noise_seed)):
                if _time.monotonic() > deadline:
                    raise RuntimeError(f"gate {gate} never opened")
                _time.sleep(0.01)
        if spec.get("fail"):
            raise RuntimeError(f"servo {noise_seed} exploded")
        return {"fitness": float(noise_seed), "d_dir": noise_sigma, "d_dev": 0.0}

    return ray.remote(num_cpus=1, max_retries=0)(replay)


def jobs(n: int, **spec) -> list[ReplayJob]:
    return [ReplayJob(experiment_id=100 + k, repeat=k % 2, spec=dict(spec), params=[0.0],
                      checkpoint=None, noise_sigma=0.05, noise_seed=k) for k in range(n)]


@pytest.fixture
def stub(ray_address, monkeypatch):
    from service import runtime

    monkeypatch.setattr(runtime, "replay_task", stub_task(runtime.ray))
    return Settings(ray_address=None)


def test_progress_counts_replays_as_they_come_back(stub, tmp_path):
    # Replay k may finish once gate k exists; the progress callback opens the gate of
    # the next replay each time one comes back, so they come back one at a time.
    gate = str(tmp_path / "gate-{seed}")
    seen: list[tuple[int, int]] = []

    def progress(done: int, total: int) -> None:
        seen.append((done, total))
        if done < total:
            Path(gate.format(seed=done)).touch()

    got = retest.replay_jobs(stub, jobs(6, gate=gate), progress=progress, timeout=120)
    assert [r["fitness"] for r in got] == [float(k) for k in range(6)]  # in the jobs' order
    assert seen == [(d, 6) for d in range(7)]


def test_a_failed_replay_says_which_and_why(stub):
    batch = jobs(3) + [ReplayJob(7, 1, {"fail": True}, [0.0], None, 0.05, 42)]
    with pytest.raises(ReplayFailed) as failed:
        retest.replay_jobs(stub, batch, timeout=120)
    text = str(failed.value)
    assert "experiment 7 (repeat 1)" in text and "servo 42 exploded" in text
    assert "\n" not in text


def test_replays_still_out_after_the_timeout_fail_and_are_cancelled(stub, tmp_path):
    t0 = time.monotonic()
    with pytest.raises(ReplayTimeout) as late:
        retest.replay_jobs(stub, jobs(2, gate=str(tmp_path / "never-{seed}")), timeout=1.0)
    assert time.monotonic() - t0 < 10
    assert "2 of 2 replays still running after 1 s" in str(late.value)
    # cancelled: the cluster's 2 CPUs are free again for the next replays
    t0 = time.monotonic()
    assert len(retest.replay_jobs(stub, jobs(2), timeout=60)) == 2
    assert time.monotonic() - t0 < 30
