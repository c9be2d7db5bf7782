import numpy as np
import pytest
import torch
from botorch.acquisition import UpperConfidenceBound
from gpytorch.kernels import MaternKernel

from workers.learners import BOLearner, BOOptions, RandomLearner, make_learner
from workers.learners.acquisition import UCB
from workers.learners.gp import GPPosterior, build_gp
from workers.learners.lhs import latin_hypercube

XSTAR = np.array([0.2, 0.7, 0.4, 0.8, 0.3, 0.6])


def synthetic(x: np.ndarray) -> float:
    """A 6-D bump of height 2 at XSTAR on a gentle bowl; max ~2.0 at XSTAR."""
    return float(2.0 * np.exp(-np.sum((x - XSTAR) ** 2) / (2 * 0.25**2))
                 - 0.5 * np.sum((x - 0.5) ** 2))


def _best_after(name: str, seed: int, budget: int, opts: dict) -> float:
    learner = make_learner(name, 6, seed, opts)
    xs, ys = [], []
    for n in range(1, budget + 1):
        p = learner.propose(n, np.array(xs).reshape(-1, 6), np.array(ys))
        assert p.shape == (6,) and np.all((p >= 0) & (p <= 1))
        xs.append(p)
        ys.append(synthetic(p))
    return max(ys)


def test_lhs_is_stratified_and_seeded():
    x = latin_hypercube(20, 3, np.random.default_rng(0))
    assert x.shape == (20, 3)
    for j in range(3):
        np.testing.assert_array_equal(np.sort(np.floor(x[:, j] * 20)), np.arange(20))
    np.testing.assert_array_equal(x, latin_hypercube(20, 3, np.random.default_rng(0)))


def test_first_samples_are_the_shared_lhs_design():
    bo, rnd = BOLearner(5, 7), RandomLearner(5, 7)
    assert bo.options.n_init == 50
    np.testing.assert_array_equal(bo.initial, rnd.initial)
    for n in (1, 25, 50):
        np.testing.assert_array_equal(bo.propose(n, np.zeros((n - 1, 5)), np.zeros(n - 1)),
                                      bo.initial[n - 1])
    assert not np.array_equal(BOLearner(5, 8).initial, bo.initial)


def test_random_learner_is_seeded_per_trial():
    a, b = RandomLearner(4, 3, n_init=2), RandomLearner(4, 3, n_init=2)
    np.testing.assert_array_equal(a.propose(10, None, None), b.propose(10, None, None))
    assert not np.array_equal(a.propose(10, None, None), a.propose(11, None, None))


def test_gp_hyperparameters_fixed_and_mean_is_data_mean():
    rng = np.random.default_rng(0)
    x = torch.from_numpy(rng.uniform(size=(30, 4)))
    y = torch.from_numpy(rng.normal(3.0, 2.0, 30))
    model = build_gp(x, y, BOOptions())
    assert isinstance(model.covar_module.base_kernel, MaternKernel)
    assert model.covar_module.base_kernel.nu == 2.5
    assert float(model.covar_module.base_kernel.lengthscale.detach()) == pytest.approx(0.2)
    assert float(model.covar_module.outputscale.detach()) == pytest.approx(1.0)
    assert torch.allclose(model.likelihood.noise, torch.tensor(1e-3, dtype=torch.float64))
    assert float(model.mean_module.constant.detach()) == pytest.approx(float(y.mean()))


def test_ucb_equals_botorch_ucb():
    rng = np.random.default_rng(1)
    x = torch.from_numpy(rng.uniform(size=(60, 6)))
    y = torch.from_numpy(rng.normal(size=60) * 3)
    model = build_gp(x, y, BOOptions())
    c = torch.from_numpy(rng.uniform(size=(200, 6)))
    c = torch.cat([c, x[:5]])
    with torch.no_grad():
        ours = UCB(GPPosterior(model), 9.0)(c)
        theirs = UpperConfidenceBound(model, beta=9.0)(c.unsqueeze(1))
    torch.testing.assert_close(ours, theirs, atol=1e-8, rtol=1e-8)
    swept = UCB(GPPosterior(model), 9.0).batch(c, chunk=64)  # the in-place Matern sweep
    torch.testing.assert_close(swept, theirs, atol=1e-7, rtol=1e-7)


@pytest.mark.parametrize("standardize", [False, True])
def test_chosen_point_has_the_best_ucb_among_candidates(standardize):
    rng = np.random.default_rng(2)
    x = rng.uniform(size=(70, 6))
    y = np.array([synthetic(p) for p in x]) * 5
    opts = BOOptions(n_init=10, n_candidates=512, standardize=standardize)
    learner = BOLearner(6, 0, opts)
    p = learner.propose(71, x, y)
    search = learner.last_search
    acq = UpperConfidenceBound(search["posterior"].model, beta=9.0)
    with torch.no_grad():
        cand_vals = acq(search["candidates"].unsqueeze(1))
        chosen = acq(torch.from_numpy(p).reshape(1, 1, 6))
    assert float(chosen) >= float(cand_vals.max()) - 1e-6
    assert float(chosen) == pytest.approx(search["best_value"], abs=1e-6)


def test_bo_is_deterministic_for_a_seed():
    rng = np.random.default_rng(3)
    x = rng.uniform(size=(20, 6))
    y = np.array([synthetic(p) for p in x])
    opts = {"n_init": 5, "n_candidates": 256}
    a = make_learner("bo", 6, 11, opts).propose(21, x, y)
    b = make_learner("bo", 6, 11, opts).propose(21, x, y)
    assert a.tobytes() == b.tobytes()


def test_bo_beats_random_on_average():
    opts = {"n_init": 10, "n_candidates": 1024}
    seeds = range(4)
    bo = [_best_after("bo", s, 35, opts) for s in seeds]
    rnd = [_best_after("random", s, 35, opts) for s in seeds]
    assert np.mean(bo) > np.mean(rnd) + 0.3, (bo, rnd)
    bo_std = [_best_after("bo", s, 35, {**opts, "standardize": True}) for s in seeds]
    assert np.mean(bo_std) > np.mean(rnd) + 0.3, (bo_std, rnd)


def test_non_finite_fitness_does_not_break_the_gp():
    rng = np.random.default_rng(4)
    x = rng.uniform(size=(12, 3))
    y = rng.normal(size=12)
    y[3] = np.nan
    y[5] = -np.inf
    p = BOLearner(3, 0, BOOptions(n_init=2, n_candidates=64)).propose(13, x, y)
    assert np.all(np.isfinite(p))


def test_bad_options_name_the_field():
    with pytest.raises(ValueError, match="lengthscale"):
        BOOptions.from_dict({"lengthscale": -1})
    with pytest.raises(ValueError, match="unknown learner_options"):
        BOOptions.from_dict({"kappa": 3})
    with pytest.raises(ValueError, match="standardize"):
        BOOptions.from_dict({"standardize": "yes"})
    with pytest.raises(ValueError, match="learner"):
        make_learner("cmaes", 3, 0, {})
