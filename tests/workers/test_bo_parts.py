"""BO's three parts, each on its own: the GP model, the UCB acquisition, the maximiser."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from workers.learners.acquisition import UCB
from workers.learners.bo import BOOptions
from workers.learners.gp import GPPosterior, build_gp
from workers.learners.maximiser import SweepAndRefine


def _data(n: int, d: int, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    rng = np.random.default_rng(seed)
    x = rng.uniform(size=(n, d))
    y = np.sin(3.0 * x).sum(axis=1) + 2.0
    return torch.from_numpy(x), torch.from_numpy(y)


# ---------------------------------------------------------------------------- model


def test_posterior_mean_interpolates_the_data_within_the_noise() -> None:
    x, y = _data(15, 3, 0)
    noise = 1e-6
    posterior = GPPosterior(build_gp(x, y, BOOptions(noise=noise)))
    with torch.no_grad():
        mu, var = posterior.mean_var(x)
    assert float((mu - y).abs().max()) < 3.0 * math.sqrt(noise)
    assert float(var.max()) < noise


def test_posterior_reverts_to_the_prior_far_from_the_data() -> None:
    x, y = _data(15, 3, 1)
    posterior = GPPosterior(build_gp(x * 0.2, y, BOOptions()))  # data in [0, 0.2]^3
    far = torch.full((1, 3), 1.0, dtype=torch.float64)
    with torch.no_grad():
        mu, var = posterior.mean_var(far)
    # the data vary by about 1 around their mean; 7 lengthscales away they say ~nothing
    assert float(mu[0]) == pytest.approx(float(y.mean()), abs=1e-3)
    assert float(var[0]) == pytest.approx(1.0, abs=1e-3)  # the outputscale


@pytest.mark.parametrize("opts", [BOOptions(), BOOptions(lengthscale=0.37, variance=2.3,
                                                        noise=3e-4)])
def test_posterior_from_the_data_equals_the_models_to_the_last_bit(opts: BOOptions) -> None:
    x, y = _data(60, 7, 4)
    from_model = GPPosterior(build_gp(x, y, opts))
    from_data = GPPosterior.of_fixed_gp(x, y, opts)
    assert from_data._model is None  # nothing built yet
    for name in ("chol", "alpha", "mean_const", "prior_var", "_ls"):
        a, b = getattr(from_model, name), getattr(from_data, name)
        assert a.dtype == b.dtype and torch.equal(a, b), name
    assert from_model.noise.tobytes() == from_data.noise.tobytes()
    c = np.random.default_rng(5).uniform(size=(50, 7))
    for a, b in zip(from_model.mean_var_grad(c), from_data.mean_var_grad(c), strict=True):
        assert a.tobytes() == b.tobytes()
    # the model, built on demand, is the one GPPosterior(model) reads
    rebuilt = GPPosterior(from_data.model)
    assert torch.equal(rebuilt.chol, from_data.chol)
    assert float(from_data.model.covar_module.base_kernel.lengthscale) == float(
        from_model.model.covar_module.base_kernel.lengthscale)


def test_posterior_equals_botorch_and_the_sweep_equals_the_autograd_path() -> None:
    x, y = _data(40, 5, 2)
    model = build_gp(x, y, BOOptions())
    c = torch.from_numpy(np.random.default_rng(3).uniform(size=(300, 5)))
    posterior = GPPosterior(model)
    with torch.no_grad():
        mu, var = posterior.mean_var(c)
        theirs = model.posterior(c)
    torch.testing.assert_close(mu, theirs.mean.squeeze(-1), atol=1e-8, rtol=1e-8)
    torch.testing.assert_close(var, theirs.variance.squeeze(-1), atol=1e-8, rtol=1e-8)
    mu_b, var_b = posterior.mean_var_batch(c, chunk=64)
    torch.testing.assert_close(mu_b, mu, atol=1e-9, rtol=1e-9)
    torch.testing.assert_close(var_b, var, atol=1e-9, rtol=1e-9)


# ---------------------------------------------------------------------- acquisition


def _matern52(a: np.ndarray, b: np.ndarray, lengthscale: float, variance: float) -> np.ndarray:
    r = np.sqrt(((a[:, None, :] - b[None, :, :]) ** 2).sum(-1)) / lengthscale
    s = math.sqrt(5.0) * r
    return variance * (1.0 + s + s * s / 3.0) * np.exp(-s)


def test_ucb_is_mean_plus_sqrt_beta_std_by_hand() -> None:
    x, y = _data(12, 2, 4)
    opts = BOOptions(lengthscale=0.3, variance=2.0, noise=1e-2, beta=4.0)
    c = np.random.default_rng(5).uniform(size=(7, 2))
    xs, ys = x.numpy(), y.numpy()
    k_xx = _matern52(xs, xs, 0.3, 2.0) + 1e-2 * np.eye(len(xs))
    k_cx = _matern52(c, xs, 0.3, 2.0)
    m = ys.mean()
    mean = m + k_cx @ np.linalg.solve(k_xx, ys - m)
    var = 2.0 - np.einsum("ij,ji->i", k_cx, np.linalg.solve(k_xx, k_cx.T))
    by_hand = mean + 2.0 * np.sqrt(var)  # sqrt(beta) = 2
    ucb = UCB(GPPosterior(build_gp(x, y, opts)), opts.beta)
    # 1e-6: GPyTorch keeps the hyperparameters through softplus-constrained raw values
    with torch.no_grad():
        np.testing.assert_allclose(ucb(torch.from_numpy(c)).numpy(), by_hand, rtol=1e-6)
    np.testing.assert_allclose(ucb.batch(torch.from_numpy(c)).numpy(), by_hand, rtol=1e-6)
    mean_only = UCB(ucb.posterior, 0.0).batch(torch.from_numpy(c)).numpy()
    np.testing.assert_allclose(mean_only, mean, rtol=1e-6)


# ------------------------------------------------------------------------ maximiser


class _Bowl:
    """``-|x - centre|^2``: its maximum on the unit box is the centre clipped to it."""

    def __init__(self, centre: np.ndarray) -> None:
        self.centre = torch.from_numpy(centre)

    def __call__(self, c: torch.Tensor) -> torch.Tensor:
        return -((c - self.centre) ** 2).sum(-1)

    def batch(self, c: torch.Tensor) -> torch.Tensor:
        with torch.no_grad():
            return self(c)


@pytest.mark.parametrize(("centre", "best"), [
    ([0.2, 0.85, 0.5, 0.37], [0.2, 0.85, 0.5, 0.37]),
    ([1.3, -0.2, 0.5, 0.6], [1.0, 0.0, 0.5, 0.6]),  # the maximum on the box's boundary
])
def test_maximiser_finds_the_maximum_of_a_known_function_on_the_unit_box(
        centre: list[float], best: list[float]) -> None:
    search = SweepAndRefine(n_candidates=256, n_starts=4, refine_steps=100)
    cand = search.candidates(4, 0, 1, np.empty((0, 4)), np.empty(0))
    assert cand.shape == (256, 4)
    found = search.maximise(_Bowl(np.array(centre)), cand)
    np.testing.assert_allclose(found.x, best, atol=1e-5)
    assert found.value >= float(found.values.max())
    assert np.all((found.x >= 0.0) & (found.x <= 1.0))


def test_the_sweep_alone_returns_its_best_candidate() -> None:
    search = SweepAndRefine(n_candidates=64, n_starts=0)
    cand = search.candidates(3, 0, 1, np.empty((0, 3)), np.empty(0))
    bowl = _Bowl(np.array([0.4, 0.6, 0.5]))
    found = search.maximise(bowl, cand)
    i = int(torch.argmax(bowl.batch(cand)))
    assert found.x.tobytes() == cand[i].numpy().tobytes()
    assert found.value == pytest.approx(-float(((found.x - bowl.centre.numpy()) ** 2).sum()))


def test_candidates_are_sobol_the_best_points_and_shells_around_them() -> None:
    x = np.array([[0.5, 0.5, 0.5], [0.3, 0.6, 0.4], [0.8, 0.2, 0.5]])
    y = np.array([0.0, 2.0, 1.0])
    search = SweepAndRefine(n_candidates=32, n_local=2, shell_radii=(0.05, 0.1),
                            shell_points=5, n_starts=2)
    cand = search.candidates(3, 7, 4, x, y).numpy()
    assert cand.shape == (32 + 2 + 2 * 2 * 5, 3)
    np.testing.assert_array_equal(cand[32:34], x[[1, 2]])  # best first
    shells = cand[34:].reshape(2, 2, 5, 3)  # (point, radius, direction)
    for p, centre in enumerate(x[[1, 2]]):
        for r, radius in enumerate((0.05, 0.1)):
            dist = np.linalg.norm(shells[p, r] - centre, axis=-1)
            np.testing.assert_allclose(dist, radius, rtol=1e-12)
    again = search.candidates(3, 7, 4, x, y).numpy()
    assert again.tobytes() == cand.tobytes()
    assert not np.array_equal(search.candidates(3, 7, 5, x, y).numpy(), cand)


# ------------------------------------------------------------ the fast search's parts


def _fitted_ucb(n: int, d: int, seed: int, variance: float = 1.0) -> tuple[UCB, np.ndarray]:
    rng = np.random.default_rng(seed)
    x = rng.uniform(size=(n, d))
    y = 5.0 * np.sin(3.0 * x).sum(axis=1) + rng.normal(0.0, 0.5, n)
    opts = BOOptions(variance=variance)
    return UCB(GPPosterior(build_gp(torch.from_numpy(x), torch.from_numpy(y), opts)),
               opts.beta), x


@pytest.mark.parametrize("variance", [1.0, 2.5])
def test_the_written_out_gradient_equals_autograd(variance: float) -> None:
    ucb, x = _fitted_ucb(80, 6, 0, variance)
    rng = np.random.default_rng(1)
    # random points, one on an observed point (r = 0) and one on the box's corner
    c = np.vstack([rng.uniform(size=(6, 6)), x[3], np.zeros(6)])
    ct = torch.from_numpy(c).requires_grad_(True)
    value = ucb(ct)
    (grad,) = torch.autograd.grad(value.sum(), ct)
    mine, my_grad = ucb.value_and_grad(c)
    np.testing.assert_allclose(mine, value.detach().numpy(), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(my_grad, grad.numpy(), rtol=1e-7, atol=1e-9)


def test_the_sweep_distances_equal_gpytorchs_kernel() -> None:
    ucb, x = _fitted_ucb(50, 5, 2, variance=1.7)
    post = ucb.posterior
    c = torch.from_numpy(np.random.default_rng(3).uniform(size=(40, 5)))
    with torch.no_grad():
        theirs = post.model.covar_module(c, post.x).to_dense()
    torch.testing.assert_close(torch.from_numpy(post.cross(c)), theirs, atol=1e-9, rtol=1e-9)


@pytest.mark.parametrize(("n", "k"), [(300, 16), (120, 1), (20, 4)])
def test_top_finds_the_best_candidates_of_the_full_sweep(n: int, k: int) -> None:
    ucb, x = _fitted_ucb(n, 18, 4)
    search = SweepAndRefine()
    cand = search.candidates(18, 0, n + 1, x, ucb.posterior.model.train_targets.numpy())
    full = ucb.batch(cand)
    top, values = ucb.top(cand, k)
    expected = torch.argsort(full, descending=True, stable=True)[:k]
    assert top.tolist() == expected.tolist()
    computed = ~torch.isnan(values)
    torch.testing.assert_close(values[computed], full[computed], atol=1e-10, rtol=1e-12)
    if n >= 120:  # the bound rules most candidates out
        assert int(computed.sum()) < len(cand) // 4


def test_top_keeps_ties_in_index_order() -> None:
    ucb, x = _fitted_ucb(100, 18, 5)
    same = torch.full((200, 18), 0.5, dtype=torch.float64)  # 200 equal candidates
    top, _ = ucb.top(same, 8)
    assert top.tolist() == list(range(8))


def test_the_fast_and_the_autograd_search_propose_the_same_point() -> None:
    ucb, x = _fitted_ucb(200, 18, 6)
    search = SweepAndRefine()
    cand = search.candidates(18, 0, 201, x, ucb.posterior.model.train_targets.numpy())

    class Slow:  # the same UCB without top and value_and_grad
        def __call__(self, c: torch.Tensor) -> torch.Tensor:
            return ucb(c)

        def batch(self, c: torch.Tensor) -> torch.Tensor:
            return ucb.batch(c)

    fast, slow = search.maximise(ucb, cand), search.maximise(Slow(), cand)
    assert fast.value == pytest.approx(slow.value, rel=1e-9)
    np.testing.assert_allclose(fast.x, slow.x, atol=1e-5)
