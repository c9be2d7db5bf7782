"""The ``nursery`` command line: one sub-command module per resource.

Exit codes: 0 success, 2 bad input (one line on stderr saying what is wrong), 1 when the
work itself fails or a service answers an error or cannot be reached.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from api.cli import bodies, compare, remote, reproduce, run
from api.cli.errors import CliError, UsageError


class _OneLineParser(argparse.ArgumentParser):
    """argparse, but bad arguments print one line (not the usage block) and exit 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise UsageError(f"{self.prog}: {message}")


def build_parser() -> argparse.ArgumentParser:
    parser = _OneLineParser(prog="nursery", description=__doc__.splitlines()[0])
    subs = parser.add_subparsers(dest="command", required=True, parser_class=_OneLineParser)
    bodies.register(subs)
    run.register(subs)
    remote.register(subs)
    compare.register(subs)
    reproduce.register(subs)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit code."""
    try:
        args = build_parser().parse_args(argv)
        return int(args.handler(args) or 0)
    except UsageError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except CliError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
