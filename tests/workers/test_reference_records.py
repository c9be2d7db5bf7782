"""Trial records stay bit-identical to stored reference values.

The reference file ``reference_records.json`` holds, for a few short experiments
(spider and gecko, open loop and reservoir IMC, a revolve servo, learning under
actuator noise, a saturating feedback law; 2 s trials, random search so that only the
trial loop is under test), every record field but the wall times as exact floats
(``float.hex``) and a hash of each checkpoint, plus noisy replays of one trial. Any
change to the control loop or the controllers must leave these values unchanged.

Exact floats depend on the build of MuJoCo, torch and numpy and on the instruction set
torch's kernels use (``torch.backends.cpu.get_cpu_capability()``: an IMC's parameters
after one trial differ in the last bits between AVX2 and AVX-512 kernels), so the file
holds one reference per such environment and the comparison runs where one matches,
and is skipped, saying why, elsewhere. To add or rewrite this environment's reference
(only when a change of the results is intended, or for a new environment, from a
commit whose results are trusted): ``.venv/bin/python -m tests.workers.test_reference_records
--write``.
"""

from __future__ import annotations

import hashlib
import json
import platform
import sys
from importlib import metadata
from pathlib import Path
from typing import Any

import pytest

REFERENCE = Path(__file__).with_name("reference_records.json")
CASES: list[dict[str, Any]] = [
    {"body": body, "controller": controller}
    for body in ("spider", "gecko")
    for controller in ("open_loop", "imc_reservoir")
] + [
    {"body": "spider", "controller": "open_loop", "servo": "revolve"},
    {"body": "gecko", "controller": "imc_reservoir", "noise_sigma": 0.03},
    # a stiff feedback law: commands at the limit, so the saturation count is tested
    {"body": "spider", "controller": "p_feedback", "options": {"gain": 10.0}},
]
TRIALS = 3
FLOATS = ("fitness", "d_dir", "d_dev", "end_x", "end_y", "path_length", "tracking_error",
          "prediction_error", "saturation")
REPLAY_FLOATS = FLOATS + ("applied_noise_std", "applied_noise_mean")


def _versions() -> dict[str, str]:
    import torch

    return {"mujoco": metadata.version("mujoco"), "torch": metadata.version("torch"),
            "numpy": metadata.version("numpy"), "machine": platform.machine(),
            "cpu_capability": torch.backends.cpu.get_cpu_capability()}


def _hex(v: float | None) -> str | None:
    return None if v is None else float(v).hex()


def _spec(case: dict[str, Any]):
    from workers.spec import ExperimentSpec

    return ExperimentSpec(body=case["body"], controller=case["controller"], learner="random",
                          seed=5, trials=TRIALS, trial_seconds=2.0,
                          servo=case.get("servo", "position"),
                          noise_sigma=case.get("noise_sigma", 0.0),
                          controller_options=case.get("options", {}))


def _case_key(case: dict[str, Any]) -> str:
    return json.dumps(case, sort_keys=True)


def compute() -> dict[str, Any]:
    """Every case's records and replays as exact, JSON-able values."""
    import torch

    from workers.experiment import replay_trial, run_experiment

    torch.set_num_threads(1)
    out: dict[str, Any] = {}
    for case in CASES:
        spec = _spec(case)
        records = list(run_experiment(spec))
        rows = []
        for r in records:
            row = {key: _hex(getattr(r, key)) for key in FLOATS}
            row["params"] = [_hex(p) for p in r.params]
            row["unstable"] = r.unstable
            row["checkpoint_sha256"] = hashlib.sha256(r.checkpoint).hexdigest()
            rows.append(row)
        replays = []
        for sigma, seed in ((0.0, 0), (0.05, 17)):
            rep = replay_trial(spec, records[1].params, records[0].checkpoint, sigma, seed)
            row = {key: _hex(getattr(rep, key)) for key in REPLAY_FLOATS}
            row["unstable"] = rep.unstable
            replays.append(row)
        out[_case_key(case)] = {"records": rows, "replays": replays}
    return out


def _stored() -> list[dict[str, Any]]:
    return json.loads(REFERENCE.read_text())["references"]


def test_records_equal_the_stored_reference() -> None:
    here = _versions()
    matching = [ref for ref in _stored() if ref["versions"] == here]
    if not matching:
        written = [ref["versions"] for ref in _stored()]
        pytest.skip(f"references written with {written}, this is {here}")
    stored = matching[0]
    now = compute()
    assert sorted(now) == sorted(stored["cases"])
    for key, want in stored["cases"].items():
        got = now[key]
        for i, (g, w) in enumerate(zip(got["records"], want["records"], strict=True)):
            assert g == w, f"{key} trial {i + 1}"
        for i, (g, w) in enumerate(zip(got["replays"], want["replays"], strict=True)):
            assert g == w, f"{key} replay {i}"


def write() -> None:
    """Store this environment's reference, replacing an earlier one of the same."""
    here = _versions()
    kept = [ref for ref in _stored() if ref["versions"] != here] if REFERENCE.exists() else []
    refs = [*kept, {"versions": here, "cases": compute()}]
    REFERENCE.write_text(json.dumps({"references": refs}, indent=1, sort_keys=True) + "\n")
    print(f"wrote {REFERENCE} ({len(refs)} references)")


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        sys.exit("usage: python -m tests.workers.test_reference_records --write")
    write()
