"""BO finds the maximum of its own acquisition, and the local-search baseline behaves."""

from __future__ import annotations

import numpy as np
import pytest

from workers.learners import LocalSearchLearner, make_learner
from workers.learners.acq_check import acquisition_gap
from workers.learners.bo import BOLearner, BOOptions
from workers.learners.local_search import FAILURE_FACTOR, SUCCESS_FACTOR, LocalOptions


def _bump_problem(seed: int, n: int, d: int = 18) -> tuple[np.ndarray, np.ndarray]:
    """Scattered points on an 18-D bump of height 8 (fitness-like scale, noisy)."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(size=(n, d))
    centre = rng.uniform(size=d)
    y = 8.0 * np.exp(-np.sum((x - centre) ** 2, axis=1) / 0.5) + rng.normal(0, 0.3, n)
    return x, y


PROBLEMS = [(0, 60), (1, 120), (2, 200)]


@pytest.mark.parametrize(("seed", "n"), PROBLEMS)
def test_proposal_is_within_one_percent_of_a_much_longer_search(seed: int, n: int) -> None:
    x, y = _bump_problem(seed, n)
    mine, best = acquisition_gap(BOLearner(18, seed, BOOptions(n_init=10)), n + 1, x, y)
    assert best - mine <= 0.01 * abs(best), (mine, best)


def test_a_uniform_sweep_alone_misses_the_maximum() -> None:
    # What the shells and the refinement are for: Sobol points alone fall short.
    gaps = []
    for seed, n in PROBLEMS:
        x, y = _bump_problem(seed, n)
        sweep_only = BOLearner(18, seed, BOOptions(n_init=10, n_local=0, n_starts=0))
        mine, best = acquisition_gap(sweep_only, n + 1, x, y)
        gaps.append((best - mine) / abs(best))
    assert min(gaps) > 0.01, gaps


def test_shell_radii_are_validated() -> None:
    assert BOOptions.from_dict({"shell_radii": [0.1, 0.2]}).shell_radii == (0.1, 0.2)
    for bad in ([0.0], [float("nan")], [3.0], ["a"]):
        with pytest.raises(ValueError, match="shell_radii"):
            BOOptions.from_dict({"shell_radii": bad})


def _sphere(x: np.ndarray) -> float:
    return -float(np.sum((x - 0.3) ** 2))


def test_local_search_follows_the_one_fifth_rule_and_stays_in_the_box() -> None:
    learner = LocalSearchLearner(4, 0, LocalOptions(n_init=5, sigma0=0.1))
    xs: list[np.ndarray] = []
    ys: list[float] = []
    for n in range(1, 61):
        p = learner.propose(n, np.array(xs).reshape(-1, 4), np.array(ys))
        assert p.shape == (4,) and np.all((p >= 0) & (p <= 1))
        xs.append(p)
        ys.append(_sphere(p))
    x, y = np.array(xs), np.array(ys)
    parent, parent_y, sigma = learner.state(x, y)
    assert parent_y == y.max() and np.array_equal(parent, x[np.argmax(y)])
    successes = sum(y[i] > y[:i].max() for i in range(5, 60))
    failures = 55 - successes
    expected = 0.1 * SUCCESS_FACTOR**successes * FAILURE_FACTOR**failures
    assert sigma == pytest.approx(max(expected, learner.options.sigma_min))
    assert y.max() > y[:5].max()  # it improved on the LHS start


def test_local_search_is_a_pure_function_of_the_history() -> None:
    rng = np.random.default_rng(1)
    x = rng.uniform(size=(30, 3))
    y = rng.normal(size=30)
    a = make_learner("local", 3, 7, {"n_init": 10}).propose(31, x, y)
    b = make_learner("local", 3, 7, {"n_init": 10}).propose(31, x, y)
    assert a.tobytes() == b.tobytes()
    assert not np.array_equal(a, make_learner("local", 3, 8, {"n_init": 10}).propose(31, x, y))
    # Same LHS start as BO and random.
    np.testing.assert_array_equal(make_learner("local", 3, 7, {"n_init": 10}).initial,
                                  make_learner("bo", 3, 7, {"n_init": 10}).initial)


def test_local_search_beats_random_on_a_smooth_bowl() -> None:
    def best(name: str, seed: int) -> float:
        learner = make_learner(name, 8, seed, {"n_init": 10})
        xs: list[np.ndarray] = []
        ys: list[float] = []
        for n in range(1, 81):
            p = learner.propose(n, np.array(xs).reshape(-1, 8), np.array(ys))
            xs.append(p)
            ys.append(_sphere(p))
        return max(ys)

    local = [best("local", s) for s in range(4)]
    rnd = [best("random", s) for s in range(4)]
    assert min(local) > max(rnd), (local, rnd)


@pytest.mark.parametrize("options, field", [
    ({"sigma0": -1}, "sigma0"), ({"sigma0": 0.9}, "sigma_min <= sigma0 <= sigma_max"),
    ({"sigma_max": float("inf")}, "sigma_max"), ({"tau": 1}, "unknown learner_options"),
])
def test_local_search_rejects_bad_options(options: dict, field: str) -> None:
    with pytest.raises(ValueError, match=field):
        make_learner("local", 3, 0, options)


@pytest.mark.slow
def test_real_spider_run_proposals_reach_the_acquisition_maximum() -> None:
    # Three real BO experiments (spider, open loop, 120 trials of 60 s, seeds 0, 1 and
    # 2); every second GP-UCB step is checked against the much longer search (about 8
    # minutes in all). One run's 35 steps are too few to tell a search that misses more
    # often from an unlucky run; a faster search once passed seed 1 and missed 23 % of
    # seed 2's steps (by up to 18 %).
    from workers.experiment import ExperimentContext, run_experiment
    from workers.spec import ExperimentSpec

    rel = []
    for seed in (0, 1, 2):
        spec = ExperimentSpec(body="spider", controller="open_loop", learner="bo",
                              seed=seed, trials=120)
        records = list(run_experiment(spec))
        x = np.array([r.params for r in records])
        y = np.array([r.fitness for r in records])
        learner = ExperimentContext(spec).learner
        for number in range(learner.options.n_init + 1, spec.trials + 1, 2):
            mine, best = acquisition_gap(learner, number, x[: number - 1], y[: number - 1])
            rel.append((best - mine) / abs(best))
    assert len(rel) == 105
    assert np.mean(np.array(rel) <= 0.005) >= 0.95, sorted(rel)[-5:]
