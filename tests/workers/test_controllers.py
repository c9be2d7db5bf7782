import numpy as np
import pytest
import torch

from robots.body import load_body
from workers.controllers import DEFAULT_IMPL, OpenLoop, make_controller
from workers.controllers.imc import IMCConfig, IMCController
from workers.controllers.imc_torch import TorchIMCController
from workers.controllers.layout import init_params, learned_count, make_layout
from workers.cpg import CPGNetwork
from workers.experiment import ExperimentContext
from workers.spec import ExperimentSpec


def test_table2_defaults():
    c = IMCConfig()
    assert (c.lr, c.beta1, c.beta2, c.eps, c.weight_decay) == (0.005, 0.9, 0.99, 1e-6, 1e-3)
    assert c.init == "default"


@pytest.mark.parametrize("k", [1, 6, 8, 10])
def test_learned_parameter_counts(k):
    # vanilla: every layer of 4k-4k-4k-k and 3k-3k-3k-2k; reservoir: the two output layers
    inv_all = (4 * k) * (4 * k) * 2 + 4 * k * 2 + (4 * k) * k + k
    fwd_all = (3 * k) * (3 * k) * 2 + 3 * k * 2 + (3 * k) * (2 * k) + 2 * k
    assert inv_all + fwd_all == 60 * k * k + 17 * k
    assert learned_count(k, "vanilla") == inv_all + fwd_all
    assert learned_count(k, "reservoir") == (4 * k * k + k) + (6 * k * k + 2 * k)
    _, total, n_out = make_layout(k)
    assert total == inv_all + fwd_all and n_out == learned_count(k, "reservoir")
    for variant in ("vanilla", "reservoir"):
        ref = TorchIMCController(k, IMCConfig(variant=variant), np.random.default_rng(0))
        n_grad = sum(p.numel() for m in (ref.inverse, ref.forward_model)
                     for p in m.parameters() if p.requires_grad)
        assert n_grad == learned_count(k, variant)


def test_init_default_and_thesis():
    k = 4
    slots, _, _ = make_layout(k)
    flat = init_params(k, np.random.default_rng(0), "default")
    by = {(s.model, s.layer, s.kind): s for s in slots}
    for s in slots:
        fan_in = by[(s.model, s.layer, "W")].shape[1]
        vals = flat[s.offset : s.offset + s.size]
        assert np.all(np.abs(vals) <= 1 / np.sqrt(fan_in))
    thesis = init_params(k, np.random.default_rng(0), "thesis")
    assert 0.9 < thesis.std() < 1.1
    with pytest.raises(ValueError, match="init"):
        init_params(k, np.random.default_rng(0), "xavier")


def test_open_loop_commands_next_reference():
    ol = OpenLoop(3)
    r = np.array([0.1, -0.2, 0.3, 9.0, 9.0, 9.0])
    np.testing.assert_array_equal(ol.command(np.zeros(6), r), r[:3])
    assert ol.prediction_error() is None and ol.state_arrays() == {}


@pytest.mark.parametrize(("variant", "extra", "trials", "steps"), [
    ("vanilla", {}, 2, 240), ("reservoir", {}, 2, 240), ("vanilla", {"feedback": False}, 2, 240),
    # N(0, 1) init saturates tanh; Adam then turns rounding-level gradients into full
    # steps, so the two part after a few hundred steps (see docs/imc.md), when depends on
    # the CPU's BLAS kernels (on an AVX-512 EPYC the reservoir's Adam moments pass 1e-6
    # at about step 235, 1e-15 apart at step 120): 120 steps of one trial.
    ("reservoir", {"init": "thesis"}, 1, 120), ("vanilla", {"init": "thesis"}, 1, 120),
    ("vanilla", {"residual": True, "lr": 0.001}, 2, 240),
    ("reservoir", {"residual": True, "lr": 0.001}, 2, 240),
    ("reservoir", {"residual": True, "feedback": False, "weight_decay": 0.0}, 2, 240),
])
def test_fast_path_agrees_with_nn_module(variant, extra, trials, steps, fake_plant):
    body = load_body("spider")
    k = body.hinge_count
    ref = CPGNetwork.from_body(body, np.random.default_rng(1).uniform(size=18)).reference(240)
    r = ref.normalised
    config = IMCConfig(variant=variant, **extra)
    fast = IMCController(k, config, np.random.default_rng(5))
    slow = TorchIMCController(k, config, np.random.default_rng(5))
    np.testing.assert_array_equal(fast.params, slow.flat_params())
    pa, pb = fake_plant(k), fake_plant(k)
    worst = 0.0
    for _trial in range(trials):
        pa.reset(), pb.reset(), fast.reset_trial(), slow.reset_trial()
        for t in range(steps):
            ua, ub = fast.command(pa.y(), r[t + 1]), slow.command(pb.y(), r[t + 1])
            worst = max(worst, float(np.abs(ua - ub).max()))
            pa.step(ua), pb.step(ub)
            fast.observe(pa.y(), r[t + 1]), slow.observe(pb.y(), r[t + 1])
    assert worst < 1e-6
    np.testing.assert_allclose(fast.params, slow.flat_params(), atol=1e-6, rtol=0)
    a, b = fast.state_arrays(), slow.state_arrays()
    for key in ("params", "adam_m", "adam_v"):
        np.testing.assert_allclose(a[key], b[key], atol=1e-6, rtol=0)
    assert int(a["adam_step"][0]) == int(b["adam_step"][0]) == trials * steps
    assert fast.prediction_error() == pytest.approx(slow.prediction_error(), abs=1e-6)
    # the mean |y(t+1) - y(t)| of two trajectories equal to rounding (accumulated in
    # another order, too): 1.8e-12 apart after 240 steps of vanilla
    assert fast.prediction_baseline() == pytest.approx(slow.prediction_baseline(), abs=1e-9)


def _recorded_commands(body: str, controller: str, impl: str, trials: int, seconds: float):
    ctx = ExperimentContext(ExperimentSpec(body=body, controller=controller, trials=trials,
                                           trial_seconds=seconds,
                                           controller_options={"impl": impl}))
    ctrl = ctx.controller
    assert ctrl.impl == impl
    commands = []
    command = ctrl.command

    def recording(y, r):
        u = command(y, r)
        commands.append(u.copy())
        return u

    ctrl.command = recording
    params = np.random.default_rng(0).uniform(size=ctx.d)
    for _ in range(trials):
        ctx.run_trial(params, 0.0, 0)
    return np.array(commands), ctrl


@pytest.mark.parametrize("body", ["spider", "snake", "babyB"])
@pytest.mark.parametrize("controller", ["imc_vanilla", "imc_reservoir", "imc_vanilla_residual",
                                        "imc_reservoir_residual"])
def test_fast_path_agrees_with_nn_module_on_real_bodies(body, controller):
    # Two 10 s trials (160 steps). Physics and learning together amplify rounding: any
    # two implementations (the old numpy one and the reference too) part beyond 1e-6
    # after 280-530 steps for the thesis' vanilla IMC (docs/imc.md), so not over 60 s.
    fast, a = _recorded_commands(body, controller, "fast", 2, 10.0)
    slow, b = _recorded_commands(body, controller, "torch", 2, 10.0)
    assert fast.shape == slow.shape == (160, a.k)
    assert np.abs(fast - slow).max() < 1e-6
    np.testing.assert_allclose(a.flat_params(), b.flat_params(), atol=1e-6, rtol=0)


def test_fast_path_builds_no_graph_and_stays_float64(fake_plant):
    k = 3
    ctrl = IMCController(k, IMCConfig(variant="vanilla"), np.random.default_rng(0))
    p = fake_plant(k)
    r = np.full(2 * k, 0.2)
    with torch.enable_grad():
        u = ctrl.command(p.y(), r)
        p.step(u)
        ctrl.observe(p.y(), r)
    tensors = [ctrl._p, ctrl._g, ctrl._m, ctrl._v, ctrl.fwd.out, ctrl.inv.h1]
    assert all(t.dtype == torch.float64 and not t.requires_grad and t.grad_fn is None
               for t in tensors)
    assert u.dtype == np.float64 and u.shape == (k,)
    u[:] = 9.0  # the returned command is the caller's own array
    assert np.abs(ctrl._u_np).max() <= 1.0


@pytest.mark.parametrize("variant", ["vanilla", "reservoir"])
def test_adam_fallback_matches_the_fused_kernel(variant, fake_plant):
    k = 4
    r = np.full(2 * k, 0.3)
    fused = IMCController(k, IMCConfig(variant=variant), np.random.default_rng(2))
    plain = IMCController(k, IMCConfig(variant=variant), np.random.default_rng(2))
    assert fused._fused_adam
    plain._fused_adam = False  # torch.optim.Adam's single-tensor step
    pa, pb = fake_plant(k), fake_plant(k)
    for _ in range(100):
        pa.step(fused.command(pa.y(), r)), pb.step(plain.command(pb.y(), r))
        fused.observe(pa.y(), r), plain.observe(pb.y(), r)
    np.testing.assert_allclose(fused.params, plain.params, atol=1e-12, rtol=0)
    assert fused.step_count == plain.step_count == 100


def test_state_round_trip_continues_identically(fake_plant):
    k = 3
    r = np.full(2 * k, 0.2)
    a = IMCController(k, IMCConfig(variant="vanilla"), np.random.default_rng(0))
    p = fake_plant(k)
    for _ in range(20):
        a.command(p.y(), r)
        p.step(np.zeros(k))
        a.observe(p.y(), r)
    b = IMCController(k, IMCConfig(variant="vanilla"), np.random.default_rng(0))
    b.load_state_arrays(a.state_arrays())
    np.testing.assert_array_equal(a.params, b.params)
    assert b.step_count == 20
    a.reset_trial(), b.reset_trial()
    y = p.y()
    for _ in range(20):  # command and learn identically, bit for bit
        ua, ub = a.command(y, r), b.command(y, r)
        np.testing.assert_array_equal(ua, ub)
        p.step(ua)
        y = p.y()
        a.observe(y, r), b.observe(y, r)
    for key, val in a.state_arrays().items():
        assert val.tobytes() == b.state_arrays()[key].tobytes(), key
    # The two implementations read each other's checkpoints.
    t = TorchIMCController(k, IMCConfig(variant="vanilla"), np.random.default_rng(0))
    t.load_state_arrays(a.state_arrays())
    np.testing.assert_allclose(t.flat_params(), a.params, atol=0)
    a.reset_trial()
    ua, ut = a.command(y, r), t.command(y, r)
    np.testing.assert_allclose(ua, ut, atol=1e-12)
    a.observe(y, r), t.observe(y, r)
    np.testing.assert_allclose(t.flat_params(), a.params, atol=1e-12)
    back = IMCController(k, IMCConfig(variant="vanilla"), np.random.default_rng(0))
    back.load_state_arrays(t.state_arrays())
    for key, val in t.state_arrays().items():
        np.testing.assert_array_equal(back.state_arrays()[key], val)


def test_checkpoint_shapes_are_checked():
    c = IMCController(2, IMCConfig(variant="reservoir"), np.random.default_rng(0))
    arrays = c.state_arrays()
    arrays["adam_m"] = np.zeros(3)
    with pytest.raises(ValueError, match="adam_m has shape"):
        c.load_state_arrays(arrays)


@pytest.mark.parametrize("variant", ["vanilla", "reservoir"])
def test_frozen_params_bit_identical_learned_ones_change(variant):
    spec = ExperimentSpec(body="spider", controller=f"imc_{variant}", trials=1, trial_seconds=5.0)
    ctx = ExperimentContext(spec)
    ctrl = ctx.controller
    before = ctrl.params.copy()
    ctx.run_trial(np.random.default_rng(0).uniform(size=ctx.d), 0.0, 0)
    after = ctrl.params
    n = ctrl.n_learned
    assert before[n:].tobytes() == after[n:].tobytes()
    for s in ctrl.slots:
        sl = slice(s.offset, s.offset + s.size)
        changed = not np.array_equal(before[sl], after[sl])
        assert changed == (s.offset < n), (s, changed)
    if variant == "reservoir":
        assert all((s.layer == 2) == (s.offset < n) for s in ctrl.slots)
    else:
        assert n == ctrl.n_total


def test_make_controller_options():
    rng = np.random.default_rng(0)
    c = make_controller("imc_reservoir", 2, {"init": "thesis", "lr": 0.01}, rng)
    assert c.config.init == "thesis" and c.config.lr == 0.01
    assert DEFAULT_IMPL == "fast" and type(c) is IMCController and c.impl == "fast"
    assert type(make_controller("imc_vanilla", 2, {"impl": "fast"}, rng)) is IMCController
    ref = make_controller("imc_vanilla", 2, {"impl": "torch"}, rng)
    assert isinstance(ref, TorchIMCController) and ref.impl == "torch"
    with pytest.raises(ValueError, match="impl must be one of"):
        make_controller("imc_vanilla", 2, {"impl": "numpy"}, rng)
    with pytest.raises(ValueError, match="controller"):
        make_controller("pid", 2, {}, rng)
    with pytest.raises(ValueError, match="lr"):
        make_controller("imc_vanilla", 2, {"lr": -1.0}, rng)
