"""Behaviour that the broader dispatcher tests let slip: one bad message of a batch does
not hold back the others; extend leaves a running experiment running and accepts failed
or cancelled ones; the retest noise seed depends on the experiment's seed. Each test is
one that ``scripts/mutants.py`` expects to fail when that behaviour is broken."""

from __future__ import annotations

import contextlib
import threading

from db import store
from service import experiments, grids
from service.dispatcher import Dispatcher
from service.nursery import Nursery
from service.stream import Envelope, Trial
from tests.service.support import (
    FakeLauncher,
    FakeStream,
    fake_record,
    fake_trial,
    settings_for,
    wait_for,
)


def make(tmp_path, launcher=None, **kw):
    kw.setdefault("max_retries", 0)  # one death fails the experiment
    return Nursery(settings_for(tmp_path, **kw), launcher=launcher or FakeLauncher())


def grid(n, *, runs=1, trials=5):
    return grids.create_grid(
        n.db, n.settings, name="g", bodies=["spider"], controllers=["open_loop"],
        runs=runs, trials=trials, trial_seconds=1.0, seed=1,
    )


def exp(n, eid):
    return experiments.get_experiment(n.db, eid)


def numbers(n, eid):
    return [r["number"] for r in experiments.trials(n.db, eid)[0]]


def spec_of(n, eid):
    e = exp(n, eid)
    return {"seed": e["seed"], "controller": e["controller"]}


def assert_trials_are_the_fake_runs(n, eid, total):
    rows, count = experiments.trials(n.db, eid)
    assert count == total and [r["number"] for r in rows] == list(range(1, total + 1))
    spec = spec_of(n, eid)
    assert [r["fitness"] for r in rows] == [fake_record(spec, k)["fitness"]
                                           for k in range(1, total + 1)]


class HeldStream(FakeStream):
    """A fake stream whose first launch hands out its start and its trials before
    ``launcher.hold_before``, then nothing until the launcher lets it go on."""

    def due(self) -> float:
        fl = self.launcher
        taken_start_and_trials = self.taken  # the start, then trial k is the (k+1)-th
        if (not self.history and not fl.go_on.is_set() and not self.cancelled.is_set()
                and taken_start_and_trials >= fl.hold_before):
            fl.holding.set()
            return float("inf")
        return super().due()


class HeldLauncher(FakeLauncher):
    """Launches :class:`HeldStream`s: ``holding`` is set once one is parked."""

    def __init__(self, hold_before: int) -> None:
        super().__init__()
        self.hold_before = hold_before
        self.holding = threading.Event()
        self.go_on = threading.Event()

    def launch(self, spec, history, checkpoint):
        self.launches.append((dict(spec), len(history), checkpoint))
        stream = HeldStream(self, spec, history, checkpoint)
        self.streams.append(stream)
        return stream

    def let_go(self) -> None:
        self.go_on.set()
        self.changed.set()


# ------------------------------------------------------------------ write path


def trial_message(eid: int, token: str, trial: Trial) -> Envelope:
    """A trial of the launch ``token`` as the dispatcher's writer takes it."""
    return Envelope(eid, token, trial)


def test_one_bad_message_of_a_batch_does_not_hold_back_the_others(tmp_path):
    n = make(tmp_path)
    _, (a, b) = grid(n, runs=2, trials=3)
    d = Dispatcher(n.settings, n.db, FakeLauncher())
    with n.db.session() as s:
        assert store.claim(s, a, "launch-a") and store.claim(s, b, "launch-b")
    spec_a = spec_of(n, a)
    good = fake_trial(spec_of(n, b), 1)
    unreadable = Trial({**good.record, "number": "one"}, good.checkpoint)
    batch = [
        trial_message(a, "launch-a", fake_trial(spec_a, 1)),
        trial_message(b, "launch-b", unreadable),
        trial_message(a, "launch-a", fake_trial(spec_a, 2)),
    ]
    try:
        assert d.write(batch) == 2
        assert numbers(n, a) == [1, 2] and numbers(n, b) == []
        assert d.dropped == 1  # the unreadable one is given up, not held for a retry
        assert exp(n, a)["trials_done"] == 2 and exp(n, b)["trials_done"] == 0
    finally:
        n.close()


# ------------------------------------------------------------------ extend


def test_extend_of_a_running_experiment_keeps_it_running_and_its_launch(tmp_path):
    fl = HeldLauncher(hold_before=3)
    n = make(tmp_path, fl)
    _, (eid,) = grid(n, trials=5)
    n.start()
    try:
        # parked before trial 3 with trials 1 and 2 committed: 3 of its 5 trials left
        wait_for(lambda: fl.holding.is_set() and exp(n, eid)["trials_done"] == 2, 20, 0.01)
        assert exp(n, eid)["state"] == "running"
        out = experiments.extend(n.db, eid, 3)
        assert (out["state"], out["trials_total"]) == ("running", 8)
        assert exp(n, eid)["state"] == "running"
        fl.let_go()
        wait_for(lambda: exp(n, eid)["state"] == "completed", 20)
        assert_trials_are_the_fake_runs(n, eid, 8)
        # the first launch ran to the end of its 5 trials, then one more ran 6..8
        assert [h for _, h, _ in fl.launches] == [0, 5]
        assert exp(n, eid)["failures"] == 0
    finally:
        fl.let_go()
        n.close()


def test_extend_of_a_cancelled_experiment_keeps_it_cancelled_until_resumed(tmp_path):
    n = make(tmp_path)
    _, (eid,) = grid(n, trials=4)
    try:
        experiments.cancel(n.db, eid)
        out = experiments.extend(n.db, eid, 2)
        assert (out["state"], out["trials_total"]) == ("cancelled", 6)
        assert experiments.resume(n.db, eid)["state"] == "queued"
        n.start()
        wait_for(lambda: exp(n, eid)["state"] == "completed", 20)
        assert_trials_are_the_fake_runs(n, eid, 6)
    finally:
        n.close()


def test_extend_of_a_failed_experiment_keeps_it_failed_until_resumed(tmp_path):
    fl = FakeLauncher()
    fl.fail_at = {3: 1}  # the first launch dies before trial 3
    n = make(tmp_path, fl)
    _, (eid,) = grid(n, trials=5)
    n.start()
    try:
        wait_for(lambda: exp(n, eid)["state"] == "failed", 20)
        out = experiments.extend(n.db, eid, 2)
        assert (out["state"], out["trials_total"], out["trials_done"]) == ("failed", 7, 2)
        assert experiments.resume(n.db, eid)["state"] == "queued"
        n.wake()
        wait_for(lambda: exp(n, eid)["state"] == "completed", 20)
        assert_trials_are_the_fake_runs(n, eid, 7)
        assert [h for _, h, _ in fl.launches] == [0, 2]  # resumed after trial 2
    finally:
        n.close()


class ClaimedOnCommit:
    """A database whose every write session, once committed, is followed at once by a
    dispatcher claiming the experiment: the race a running service has on every action."""

    def __init__(self, db, experiment_id: int) -> None:
        self._db, self._id = db, experiment_id

    def __getattr__(self, name):
        return getattr(self._db, name)

    @contextlib.contextmanager
    def session(self, *, write: bool = True):
        with self._db.session(write=write) as s:
            yield s
        if write:
            with self._db.session() as s:
                store.claim(s, self._id, "dispatcher")


def test_resume_answers_the_state_it_set_even_when_claimed_at_once(tmp_path):
    n = make(tmp_path)
    _, (eid,) = grid(n, trials=4)
    try:
        experiments.cancel(n.db, eid)
        raced = ClaimedOnCommit(n.db, eid)
        assert experiments.resume(raced, eid)["state"] == "queued"
        assert exp(n, eid)["state"] == "running"  # the claim did happen after the reply
    finally:
        n.close()


def test_extend_of_a_completed_experiment_answers_queued_even_when_claimed_at_once(tmp_path):
    n = make(tmp_path)
    _, (eid,) = grid(n, trials=1)
    n.start()
    try:
        wait_for(lambda: exp(n, eid)["state"] == "completed", 20)
        n.stop()
        raced = ClaimedOnCommit(n.db, eid)
        out = experiments.extend(raced, eid, 2)
        assert (out["state"], out["trials_total"]) == ("queued", 3)
        assert exp(n, eid)["state"] == "running"
    finally:
        n.close()


# ------------------------------------------------------------------ retest


def test_retest_noise_seed_follows_the_experiment_seed():
    from service.retest import retest_noise_seed

    for repeat in (0, 1, 5):
        assert retest_noise_seed(3, 101, repeat) == retest_noise_seed(3, 101, repeat)
        assert retest_noise_seed(3, 101, repeat) != retest_noise_seed(3, 102, repeat)
        assert retest_noise_seed(3, 101, repeat) != retest_noise_seed(3, 0, repeat)
    many = {retest_noise_seed(3, seed) for seed in range(200)}
    assert len(many) == 200
