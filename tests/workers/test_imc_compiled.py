"""The IMC's compiled step runs by default and is bit-identical to its Python step.

Both paths of :class:`~workers.controllers.imc.IMCController` issue the same ATen
operations on the same tensors, so commands, learned parameters, Adam state, the
per-trial error statistics, experiment records and checkpoints must be equal bit for
bit; when the step cannot be built the Python step runs and says why.
"""

from __future__ import annotations

import itertools
import logging

import numpy as np
import pytest
import torch

from tests.workers.support import plain_record
from workers.controllers import imc_compiled
from workers.controllers.imc import IMCConfig, IMCController
from workers.experiment import run_experiment
from workers.spec import ExperimentSpec

CONFIGS = list(itertools.product(("vanilla", "reservoir"), (False, True), (True, False)))


def _drive(ctrl: IMCController, trials: int, seed: int) -> list:
    """Commands and per-trial statistics of ``trials`` trials of made-up states."""
    rng = np.random.default_rng(seed)
    k2 = 2 * ctrl.k
    out: list = []
    for _ in range(trials):
        ctrl.reset_trial()
        y = rng.uniform(-1.0, 1.0, k2)
        with ctrl.trial_scope():
            for _ in range(120):
                r = rng.uniform(-1.0, 1.0, k2)
                out.append(ctrl.command(y, r))
                y = np.clip(0.8 * y + 0.3 * rng.normal(size=k2), -1.0, 1.0)
                ctrl.observe(y, r)
        out.append((ctrl.prediction_error(), ctrl.prediction_baseline()))
    return out


def _assert_same(a: list, b: list) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        if isinstance(x, tuple):
            assert x == y
        else:
            assert np.array_equal(x, y)


@pytest.mark.parametrize(("variant", "residual", "feedback"), CONFIGS)
def test_the_compiled_step_is_bit_identical_to_the_python_step(variant, residual, feedback):
    cfg = IMCConfig(variant=variant, residual=residual, feedback=feedback)
    k = 7
    python = IMCController(k, cfg, np.random.default_rng(4), compiled=False)
    compiled = IMCController(k, cfg, np.random.default_rng(4), compiled=True)
    assert (python.step_path, compiled.step_path) == ("python", "compiled")
    a, b = _drive(python, 2, seed=11), _drive(compiled, 2, seed=11)
    assert len(a) == 242
    _assert_same(a, b)
    sa, sb = python.state_arrays(), compiled.state_arrays()
    assert sa.keys() == sb.keys()
    for key in sa:
        assert np.array_equal(sa[key], sb[key]), key
    assert np.array_equal(python.params, compiled.params)
    assert compiled.step_count == 240
    # it learned: the parameters moved from their initial values
    fresh = IMCController(k, cfg, np.random.default_rng(4), compiled=False)
    assert not np.array_equal(fresh.params[: fresh.n_learned], compiled.params[: fresh.n_learned])


@pytest.mark.parametrize("controller", ["imc_vanilla", "imc_reservoir_residual"])
def test_an_experiment_runs_the_compiled_step_and_records_what_the_python_step_does(
    controller, built, monkeypatch
):
    spec = ExperimentSpec(body="spider", controller=controller, trials=3, trial_seconds=2.0,
                          seed=2, learner_options={"n_init": 2, "n_candidates": 256})
    default = [plain_record(r) for r in run_experiment(spec)]
    monkeypatch.setenv(imc_compiled.ENV_SWITCH, "0")
    records = list(run_experiment(spec))
    python = [plain_record(r) for r in records]
    assert [c.step_path for c in built] == ["compiled", "python"]
    assert default == python
    # the Python step's checkpoint resumed on the compiled step goes on alike
    monkeypatch.delenv(imc_compiled.ENV_SWITCH)
    resumed = [plain_record(r) for r in run_experiment(spec, records[:1], records[0].checkpoint)]
    assert built[-1].step_path == "compiled"
    assert resumed == python[1:]


def test_a_step_that_cannot_be_built_leaves_the_python_step_and_says_why(
    monkeypatch, caplog, tmp_path
):
    import torch.utils.cpp_extension as cpp_extension

    def no_compiler(*args, **kwargs):
        raise RuntimeError("Ninja is required to load C++ extensions")

    monkeypatch.setenv(imc_compiled.ENV_CACHE, str(tmp_path))  # nothing cached there
    monkeypatch.setattr(cpp_extension, "load", no_compiler)
    imc_compiled._built.cache_clear()
    caplog.set_level(logging.WARNING, logger=imc_compiled.__name__)
    try:
        assert imc_compiled.step_module() is None
        ctrl = IMCController(6, IMCConfig(), np.random.default_rng(0))
        assert ctrl.step_path == "python"
        with pytest.raises(RuntimeError, match="compiled IMC step is not available"):
            IMCController(6, IMCConfig(), np.random.default_rng(0), compiled=True)
    finally:
        imc_compiled._built.cache_clear()
    (message,) = [r.getMessage() for r in caplog.records]
    assert "Ninja is required" in message and "Python step runs" in message
    assert list(tmp_path.rglob("*.so")) == []  # a failed build leaves nothing to load
    assert list(tmp_path.rglob("build-*")) == []  # nor its work folder
    # loaded again once the failure is gone
    monkeypatch.undo()
    assert IMCController(6, IMCConfig(), np.random.default_rng(0)).step_path == "compiled"


def test_the_library_is_cached_per_source(monkeypatch, tmp_path):
    monkeypatch.setenv(imc_compiled.ENV_CACHE, str(tmp_path))
    here = imc_compiled.library_path()
    assert here.is_relative_to(tmp_path) and here.name == "nursery_imc_step.so"
    changed = tmp_path / "imc_step.cpp"
    changed.write_bytes(imc_compiled.SOURCE.read_bytes() + b"\n// changed\n")
    monkeypatch.setattr(imc_compiled, "SOURCE", changed)
    assert imc_compiled.library_path().parent != here.parent


@pytest.mark.slow
def test_a_machine_without_the_library_builds_it_once_and_loads_it_after(
    monkeypatch, tmp_path
):
    monkeypatch.setenv(imc_compiled.ENV_CACHE, str(tmp_path))
    imc_compiled._built.cache_clear()
    try:
        built = imc_compiled.step_module()
        target = imc_compiled.library_path()
        assert built is not None and target.exists()
        assert [p.name for p in target.parent.iterdir()] == [target.name]  # work folder gone
        stamp = target.stat().st_mtime_ns
        imc_compiled._built.cache_clear()
        assert imc_compiled.step_module() is not None
        assert target.stat().st_mtime_ns == stamp  # loaded, not built again
        ctrl = IMCController(6, IMCConfig(variant="vanilla"), np.random.default_rng(0))
        ref = IMCController(6, IMCConfig(variant="vanilla"), np.random.default_rng(0),
                            compiled=False)
        assert ctrl.step_path == "compiled"
        _assert_same(_drive(ctrl, 1, seed=3), _drive(ref, 1, seed=3))
    finally:
        imc_compiled._built.cache_clear()


def test_the_switch_is_read_for_each_controller(monkeypatch):
    monkeypatch.setenv(imc_compiled.ENV_SWITCH, "0")
    assert IMCController(6, IMCConfig(), np.random.default_rng(0)).step_path == "python"
    monkeypatch.setenv(imc_compiled.ENV_SWITCH, "1")
    assert IMCController(6, IMCConfig(), np.random.default_rng(0)).step_path == "compiled"


def test_the_compiled_step_works_outside_inference_mode():
    """command/observe enter torch's inference mode themselves; so does the C++ step."""
    ctrl = IMCController(6, IMCConfig(variant="vanilla"), np.random.default_rng(0),
                         compiled=True)
    ref = IMCController(6, IMCConfig(variant="vanilla"), np.random.default_rng(0),
                        compiled=False)
    assert not torch.is_inference_mode_enabled()
    y, r = np.full(12, 0.1), np.full(12, -0.2)
    assert np.array_equal(ctrl.command(y, r), ref.command(y, r))
    ctrl.observe(y * 0.5, r)
    ref.observe(y * 0.5, r)
    assert np.array_equal(ctrl.params, ref.params)
