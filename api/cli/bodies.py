"""``nursery bodies``: list, show, mjcf, validate and render robot bodies."""

from __future__ import annotations

import argparse
import json
import os
import warnings
from pathlib import Path

from api.cli.errors import CliError, UsageError
from service import bodies as svc


def register(subs: argparse._SubParsersAction) -> None:
    p = subs.add_parser("bodies", help="the robot bodies")
    cmds = p.add_subparsers(dest="bodies_command", required=True)
    cmds.add_parser("list", help="the builtin bodies with their counts").set_defaults(
        handler=_list)
    show = cmds.add_parser("show", help="one body's counts, mass and bounding box")
    show.add_argument("name", help="builtin name or body file")
    show.add_argument("--json", action="store_true", help="print JSON")
    show.set_defaults(handler=_show)
    mjcf = cmds.add_parser("mjcf", help="print a body's MJCF")
    mjcf.add_argument("name")
    mjcf.set_defaults(handler=_mjcf)
    val = cmds.add_parser("validate", help="check a body file")
    val.add_argument("file")
    val.set_defaults(handler=_validate)
    ren = cmds.add_parser("render", help="render a picture (MuJoCo offscreen: MUJOCO_GL=egl "
                                          "or osmesa)")
    ren.add_argument("name")
    ren.add_argument("--out", required=True, help="PNG file to write (its folder must exist)")
    ren.add_argument("--width", type=int, default=640)
    ren.add_argument("--height", type=int, default=480)
    ren.set_defaults(handler=_render)


def _load(name: str) -> svc.Body:
    try:
        return svc.body_from(name)
    except FileNotFoundError as exc:
        raise UsageError(str(exc)) from None
    except svc.BodyError as exc:
        raise UsageError(f"invalid body {name}: {exc}") from None


def _list(args: argparse.Namespace) -> int:
    print(f"{'name':8} {'hinges':>6} {'pairs':>5} {'weights':>7} {'mass/kg':>8}")
    for b in svc.list_bodies():
        print(f"{b['name']:8} {b['hinges']:>6} {b['neighbour_pair_count']:>5} "
              f"{b['weight_count']:>7} {b['mass']:>8.3f}")
    return 0


def _show(args: argparse.Namespace) -> int:
    info = svc.describe_body(_load(args.name))
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    box = info["bounding_box"]["size"]
    print(f"{info['name']}: {info['hinges']} hinges, {info['neighbour_pair_count']} "
          f"neighbour pairs, {info['weight_count']} CPG weights, {info['mass']:.3f} kg, "
          f"{box[0]:.3f} x {box[1]:.3f} x {box[2]:.3f} m")
    return 0


def _mjcf(args: argparse.Namespace) -> int:
    print(svc.body_mjcf(_load(args.name)), end="")
    return 0


def _validate(args: argparse.Namespace) -> int:
    path = Path(args.file)
    if not path.is_file():
        raise UsageError(f"no such file: {args.file}")
    try:
        body = svc.validate_body_text(path.read_text(), default_name=path.stem)
    except svc.BodyError as exc:
        raise UsageError(f"{args.file}: {exc}") from None
    print(f"{args.file}: valid body {body.name!r}, {body.hinge_count} hinges, "
          f"{body.weight_count} CPG weights")
    return 0


#: The values of MUJOCO_GL that render without a display.
OFFSCREEN_GL = ("egl", "osmesa")


def _gl_problem() -> str | None:
    """Why rendering cannot work here, checked before a body is built: MuJoCo takes its
    GL backend from MUJOCO_GL when it is first imported, and without one it wants a
    display (glfw)."""
    gl = os.environ.get("MUJOCO_GL", "").strip().lower()
    if gl in ("disable", "disabled", "off", "false", "0"):
        return f"MUJOCO_GL={gl} turns rendering off: set MUJOCO_GL=egl (or osmesa)"
    if not gl and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return ("rendering needs an OpenGL backend: set MUJOCO_GL=egl (or osmesa) for "
                "offscreen rendering, e.g. MUJOCO_GL=egl nursery bodies render ...")
    return None


def _render(args: argparse.Namespace) -> int:
    if not (16 <= args.width <= 4096 and 16 <= args.height <= 4096):
        raise UsageError("--width and --height must lie within 16..4096")
    out = Path(args.out)
    if out.is_dir():
        raise UsageError(f"--out {args.out} is a folder: give the PNG file to write")
    if not out.parent.is_dir():  # before the render, which takes a while
        raise UsageError(f"no such folder: {out.parent}")
    problem = _gl_problem()
    if problem:
        raise UsageError(problem)
    body = _load(args.name)
    try:
        with warnings.catch_warnings():  # glfw warns on stderr before it fails
            warnings.simplefilter("ignore")
            png = svc.render_body_png(body, args.width, args.height)
    except Exception as exc:  # noqa: BLE001 - MuJoCo's GL errors have no common base
        gl = os.environ.get("MUJOCO_GL") or "unset"
        raise CliError(f"cannot render {args.name} (MUJOCO_GL={gl}): "
                       f"{type(exc).__name__}: {' '.join(str(exc).split())}") from None
    try:
        out.write_bytes(png)
    except OSError as exc:
        raise CliError(f"cannot write {args.out}: {exc.strerror or exc}") from None
    print(f"wrote {args.out} ({len(png)} bytes)")
    return 0
