"""``nursery bodies``: the robot bodies, builtin and custom.

Here (no service): ``list``, ``show``, ``mjcf``, ``validate`` and ``render`` read the
builtin bodies and body files. On a service (``--remote``, or ``--url``): ``list`` and
``show`` see the bodies registered there too, ``add`` registers a body file, ``delete``
removes a custom body no experiment uses.
"""

from __future__ import annotations

import argparse
import json
import os
import warnings
from pathlib import Path
from typing import Any

from api.cli.errors import CliError, UsageError
from api.cli.parsing import add_command
from api.client import API, DEFAULT_URL

URL_HELP = f"the service (implies --remote; default: NURSERY_URL, else {DEFAULT_URL})"


def _remote_options(p: argparse.ArgumentParser, *, flag: bool = True) -> None:
    if flag:
        p.add_argument("--remote", action="store_true",
                       help="ask the service: builtin bodies and those registered there")
    p.add_argument("--url", help=URL_HELP if flag else URL_HELP.replace("implies --remote; ", ""))


def register(subs: argparse._SubParsersAction) -> None:
    p = add_command(subs, "bodies", "the robot bodies: list, show, add, delete, mjcf, validate, "
                                    "render",
                    "The robot bodies: the builtin ones (the thesis' six), body files, and "
                    "(--remote) the custom bodies registered in a service.")
    cmds = p.add_subparsers(dest="bodies_command", required=True, metavar="COMMAND",
                            title="commands")
    ls = add_command(cmds, "list", "the bodies with their counts",
                     "The builtin bodies with their counts; with --remote every body the "
                     "service knows, builtin and custom.")
    _remote_options(ls)
    ls.add_argument("--json", action="store_true", help="print JSON instead of a table")
    ls.set_defaults(handler=_list)

    show = add_command(cmds, "show", "one body's counts, mass and bounding box",
                       "One body: its modules, hinges, neighbour pairs, CPG weights, mass and "
                       "settled bounding box (here: simulated with MuJoCo; --remote: as the "
                       "service has it, a registered custom body too).")
    show.add_argument("name", help="builtin name or body file (--remote: any body's name)")
    show.add_argument("--json", action="store_true",
                      help="print JSON (every fact, with --remote the YAML and parameter names)")
    _remote_options(show)
    show.set_defaults(handler=_show)

    add = add_command(cmds, "add", "register a body file with the service",
                      "Registers a body file with the service (POST /api/v1/bodies): it is "
                      "validated there, and grids can then name it. A grid file may also name "
                      "the body file itself (bodies: [bodies/crab.yaml]): submit uploads it.")
    add.add_argument("file", help="the body's YAML file")
    add.add_argument("--name", help="the name to register it under (default: the file's stem; "
                                    "1-64 letters, digits, '_', '.', '-')")
    _remote_options(add, flag=False)
    add.set_defaults(handler=_add)

    rm = add_command(cmds, "delete", "remove a custom body from the service",
                     "Removes a custom body from the service (DELETE /api/v1/bodies/NAME); "
                     "refused while experiments use it, and for builtin bodies.")
    rm.add_argument("name", help="the custom body's name")
    _remote_options(rm, flag=False)
    rm.set_defaults(handler=_delete)

    mjcf = add_command(cmds, "mjcf", "print a body's MJCF",
                       "Prints the MuJoCo model (MJCF XML) a body is simulated with.")
    mjcf.add_argument("name", help="builtin name or body file")
    mjcf.set_defaults(handler=_mjcf)

    val = add_command(cmds, "validate", "check a body file",
                      "Checks a body file here, without a service; an error names the "
                      "offending module's path.")
    val.add_argument("file", help="the body's YAML file")
    val.set_defaults(handler=_validate)

    ren = add_command(cmds, "render", "render a picture of a body (PNG)",
                      "Renders a picture of the settled body with MuJoCo. Offscreen it needs "
                      "MUJOCO_GL=egl (or osmesa).")
    ren.add_argument("name", help="builtin name or body file")
    ren.add_argument("--out", required=True, help="PNG file to write (its folder must exist)")
    ren.add_argument("--width", type=int, default=640, help="pixels, 16-4096")
    ren.add_argument("--height", type=int, default=480, help="pixels, 16-4096")
    ren.set_defaults(handler=_render)


def _remote(args: argparse.Namespace) -> bool:
    return bool(getattr(args, "remote", False) or args.url)


def _client(args: argparse.Namespace):  # noqa: ANN202 - api.cli.client.Client
    from api.cli.client import Client, ClientSettings

    settings = ClientSettings()
    return Client(args.url or settings.url, settings.token)


def _load(name: str):  # noqa: ANN202 - service.bodies.Body
    from service import bodies as svc

    try:
        return svc.body_from(name)
    except FileNotFoundError as exc:
        raise UsageError(str(exc)) from None
    except svc.BodyError as exc:
        raise UsageError(f"invalid body {name}: {exc}") from None


def _table(rows: list[dict[str, Any]], kinds: bool) -> list[str]:
    width = max([len("name")] + [len(b["name"]) for b in rows])
    kind = f" {'kind':7}" if kinds else ""
    lines = [f"{'name':{width}}{kind} {'hinges':>6} {'pairs':>5} {'weights':>7} "
             f"{'modules':>7} {'mass/kg':>8}"]
    for b in rows:
        kind = f" {'builtin' if b.get('builtin', True) else 'custom':7}" if kinds else ""
        lines.append(f"{b['name']:{width}}{kind} {b['hinges']:>6} "
                     f"{b['neighbour_pair_count']:>5} {b['weight_count']:>7} "
                     f"{b['modules']:>7} {b['mass']:>8.3f}")
    return lines


def _list(args: argparse.Namespace) -> int:
    if _remote(args):
        rows = _client(args).get(f"{API}/bodies")["data"]
    else:
        from service import bodies as svc

        rows = svc.list_bodies()
    if args.json:
        print(json.dumps(rows, indent=2))
    else:
        print("\n".join(_table(rows, kinds=_remote(args))))
    return 0


def describe_line(info: dict[str, Any]) -> str:
    """One body in a line: its counts, mass and (when known) bounding box."""
    line = (f"{info['name']}: {info['modules']} modules, {info['hinges']} hinges, "
            f"{info['neighbour_pair_count']} neighbour pairs, {info['weight_count']} CPG "
            f"weights, {info['mass']:.3f} kg")
    box = (info.get("bounding_box") or {}).get("size")
    if box:
        line += f", {box[0]:.3f} x {box[1]:.3f} x {box[2]:.3f} m"
    return line


def _show(args: argparse.Namespace) -> int:
    if _remote(args):
        from urllib.parse import quote

        info = _client(args).get(f"{API}/bodies/{quote(args.name, safe='')}")
    else:
        from service import bodies as svc

        info = svc.describe_body(_load(args.name))
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    print(describe_line(info))
    if "builtin" in info:
        print(f"  {'builtin' if info['builtin'] else 'custom'} body, MJCF sha256 "
              f"{info.get('mjcf_sha256')}")
    if info.get("description"):
        print(f"  {' '.join(str(info['description']).split())}")
    return 0


def _add(args: argparse.Namespace) -> int:
    path = Path(args.file)
    if not path.is_file():
        raise UsageError(f"no such file: {args.file}")
    name = args.name or path.stem
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise UsageError(f"cannot read {args.file}: {exc}") from None
    from api.client import InvalidRequest

    try:
        info = _client(args).post(f"{API}/bodies", {"name": name, "yaml": text})
    except InvalidRequest as exc:
        raise CliError(f"{args.file}: {exc}") from None
    print(f"added {describe_line(info)}")
    return 0


def _delete(args: argparse.Namespace) -> int:
    from urllib.parse import quote

    _client(args).request("DELETE", f"{API}/bodies/{quote(args.name, safe='')}")
    print(f"deleted body {args.name}")
    return 0


def _mjcf(args: argparse.Namespace) -> int:
    from service import bodies as svc

    print(svc.body_mjcf(_load(args.name)), end="")
    return 0


def _validate(args: argparse.Namespace) -> int:
    from service import bodies as svc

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
    from service import bodies as svc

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
