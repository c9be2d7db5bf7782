"""``nursery bodies``: list, show, mjcf, validate and render robot bodies."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from api.cli.errors import UsageError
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
    ren = cmds.add_parser("render", help="render a picture (MuJoCo offscreen)")
    ren.add_argument("name")
    ren.add_argument("--out", required=True, help="PNG file to write")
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


def _render(args: argparse.Namespace) -> int:
    if not (16 <= args.width <= 4096 and 16 <= args.height <= 4096):
        raise UsageError("--width and --height must lie within 16..4096")
    png = svc.render_body_png(_load(args.name), args.width, args.height)
    Path(args.out).write_bytes(png)
    print(f"wrote {args.out} ({len(png)} bytes)")
    return 0
