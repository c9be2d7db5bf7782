"""The IMC that experiments run by default is the torch fast path, and resumes exactly."""

from __future__ import annotations

import itertools
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from tests.workers.support import plain_record
from workers.controllers import IMCController
from workers.controllers.imc import IMCConfig
from workers.controllers.imc_torch import TorchIMCController
from workers.experiment import run_experiment
from workers.spec import ExperimentSpec

ROOT = Path(__file__).resolve().parents[2]


def _spec(controller: str, **kw) -> ExperimentSpec:
    base = dict(body="spider", controller=controller, trials=4, trial_seconds=2.0, seed=5,
                learner_options={"n_init": 2, "n_candidates": 256})
    base.update(kw)
    return ExperimentSpec(**base)


@pytest.mark.parametrize("controller", ["imc_vanilla", "imc_reservoir",
                                        "imc_vanilla_residual", "imc_reservoir_residual"])
def test_an_imc_experiment_runs_the_torch_fast_path_by_default(controller, built):
    records = list(run_experiment(_spec(controller, trials=1)))
    assert len(records) == 1 and records[0].prediction_error is not None
    (ctrl,) = built
    assert type(ctrl) is IMCController and ctrl.impl == "fast"
    assert ctrl.step_path == "compiled"  # its step as one C++ call into ATen
    assert ctrl.name == controller
    assert isinstance(ctrl.inv.W[0], torch.Tensor) and ctrl.inv.W[0].dtype == torch.float64
    assert ctrl.step_count == 16  # it learned, once per control step


def test_the_reference_is_what_impl_torch_names(built):
    next(run_experiment(_spec("imc_reservoir", trials=1, controller_options={"impl": "torch"})))
    assert type(built[0]) is TorchIMCController and built[0].impl == "torch"


@pytest.mark.parametrize(("controller", "options"), [
    ("imc_vanilla_residual", {}),
    ("imc_reservoir_residual", {"feedback": False}),
    ("imc_vanilla", {"impl": "torch"}),
])
def test_resume_is_bit_exact_whatever_torch_rng_did(controller, options):
    spec = _spec(controller, controller_options=options)
    torch.manual_seed(0)
    full = [plain_record(r) for r in run_experiment(spec)]
    records = list(itertools.islice(run_experiment(spec), 2))
    torch.manual_seed(12345)  # the controller draws nothing from torch's generator
    torch.rand(1000)
    resumed = [plain_record(r) for r in run_experiment(spec, records, records[1].checkpoint)]
    assert resumed == full[2:]


_CHILD = """
import json, sys
import torch
torch.set_num_threads(1)
from workers.experiment import run_experiment
from workers.spec import ExperimentSpec
arg = json.loads(sys.stdin.read())
spec = ExperimentSpec.from_dict(arg["spec"])
out = []
for r in run_experiment(spec, arg["history"], bytes.fromhex(arg["checkpoint"])):
    d = r.to_dict()
    for key in ("wall_physics", "wall_controller", "wall_learner"):
        d.pop(key)
    d["checkpoint"] = r.checkpoint.hex()
    out.append(d)
print(json.dumps(out))
"""


def test_resume_in_a_fresh_process_is_bit_exact():
    spec = _spec("imc_vanilla", trials=3)
    full = list(run_experiment(spec))
    arg = {"spec": spec.to_dict(), "history": [[full[0].params, full[0].fitness]],
           "checkpoint": full[0].checkpoint.hex()}
    done = subprocess.run([sys.executable, "-c", _CHILD], input=json.dumps(arg), cwd=ROOT,
                          capture_output=True, text=True, timeout=300, check=True)
    resumed = json.loads(done.stdout.strip().splitlines()[-1])
    assert resumed == [json.loads(json.dumps(plain_record(r))) for r in full[1:]]


@pytest.mark.parametrize("variant", ["vanilla", "reservoir"])
def test_predict_is_the_forward_model_of_the_last_command(variant, fake_plant):
    k = 4
    fast = IMCController(k, IMCConfig(variant=variant), np.random.default_rng(1))
    ref = TorchIMCController(k, IMCConfig(variant=variant), np.random.default_rng(1))
    p = fake_plant(k)
    r = np.linspace(-0.5, 0.5, 2 * k)
    for _ in range(5):
        y = p.y()
        u = fast.command(y, r)
        ref.command(y, r)
        before = fast.flat_params()
        np.testing.assert_array_equal(fast.predict(y, u), fast.fwd.out.numpy())
        np.testing.assert_array_equal(fast.flat_params(), before)
        np.testing.assert_allclose(fast.predict(y, u), ref.predict(y, u), atol=1e-12)
        p.step(u)
        fast.observe(p.y(), r), ref.observe(p.y(), r)


def test_an_unknown_implementation_is_refused_by_the_spec():
    from workers.spec import ExperimentSpec

    with pytest.raises(ValueError,
                       match=r"controller_options.impl must be one of \('fast', 'torch'\)"):
        ExperimentSpec(body="spider", controller="imc_vanilla",
                       controller_options={"impl": "numpy"}).validate()


@pytest.mark.parametrize("variant", ["vanilla", "reservoir"])
def test_the_trial_scope_changes_no_result(variant):
    # A trial's loop runs inside the controller's scope (inference mode, entered once);
    # called outside it, command and observe enter it themselves: the same arithmetic.
    k = 4
    made = [IMCController(k, IMCConfig(variant=variant), np.random.default_rng(3))
            for _ in range(2)]
    inside, outside = made
    assert not torch.is_inference_mode_enabled()
    rng = np.random.default_rng(4)
    ys, rs = rng.uniform(-1, 1, (30, 2 * k)), rng.uniform(-1, 1, (30, 2 * k))
    with inside.trial_scope():
        assert torch.is_inference_mode_enabled()
        a = [(inside.command(y, r), inside.observe(y, r))[0] for y, r in zip(ys, rs, strict=True)]
    b = [(outside.command(y, r), outside.observe(y, r))[0] for y, r in zip(ys, rs, strict=True)]
    np.testing.assert_array_equal(np.array(a), np.array(b))
    np.testing.assert_array_equal(inside.params, outside.params)
    assert inside.prediction_error() == outside.prediction_error() > 0.0
    assert inside.step_count == outside.step_count == 30
