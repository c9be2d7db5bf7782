"""Step response of one hinge under each servo model: the picture in docs/bodies.md.

One hinge on a welded core, turned 90 degrees (its axis vertical: no gravity load), is
commanded from 0 to 0.8 of its range and held there for 2 s. The angle is sampled at
every physics step; the servo's targets are written once per control period, as in a
trial. Writes ``docs/img/servo-step.png`` (or ``--out``) and prints the time to 90 %.

    MUJOCO_GL=egl .venv/bin/python bench/servo_step_response.py
"""

from __future__ import annotations

import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from robots.body import parse_body_yaml  # noqa: E402
from robots.mjcf import PhysicsParams, ServoParams  # noqa: E402
from robots.modules import HINGE_RANGE  # noqa: E402
from robots.sim import Simulation  # noqa: E402

ONE_HINGE = "core:\n  front: {type: hinge, rotation: 90, front: {type: brick}}\n"
SERVOS = [("position (kp 3)", "position", {}), ("revolve, P 1", "revolve", {"p": 1.0}),
          ("revolve, P 2", "revolve", {"p": 2.0}), ("revolve, P 6", "revolve", {"p": 6.0})]


def response(model: str, options: dict, seconds: float, command: float):
    """``(times, angles in units of the range)`` of a step to ``command``."""
    sim = Simulation(parse_body_yaml(ONE_HINGE), physics=PhysicsParams(
        fixed_base=True, servo=ServoParams.from_options(model, options)))
    times, angles = [0.0], [0.0]
    u = np.array([command])
    for _ in range(int(round(seconds / sim.control_period))):
        sim.write_targets(u)
        for _ in range(sim.nstep):
            mujoco.mj_step(sim.model, sim.data)
            times.append(sim.time)
            angles.append(float(sim.joint_angles()[0] / HINGE_RANGE))
    return np.array(times), np.array(angles)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/img/servo-step.png")
    args = ap.parse_args()
    fig, ax = plt.subplots(figsize=(6.4, 3.6), dpi=120)
    for label, model, options in SERVOS:
        t, a = response(model, options, 2.0, 0.8)
        hit = np.flatnonzero(a >= 0.9 * 0.8)
        t90 = f"{t[hit[0]]:.3f} s" if hit.size else "> 2 s"
        print(f"{label:16s} 90 % of the step after {t90}; angle at 0.125 s {a[25]:.3f}, "
              f"at 2 s {a[-1]:.3f}")
        ax.plot(t, a, label=f"{label} (90 %: {t90})")
    ax.axhline(0.8, color="grey", lw=0.8, ls="--")
    for k in range(1, 17):
        ax.axvline(k * 0.125, color="0.9", lw=0.5, zorder=0)
    ax.set_xlabel("time, s (grey lines: control updates, 8 Hz)")
    ax.set_ylabel("hinge angle / (0.25 pi)")
    ax.set_title("Step to 0.8 of the range, one unloaded hinge")
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
