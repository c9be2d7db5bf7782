"""The ``nursery`` command line: one sub-command module per resource.

Exit codes: 0 success, 2 bad input (one line on stderr saying what is wrong), 1 when the
work itself fails or a service answers an error or cannot be reached, 3 when ``submit
--wait`` sees experiments cancelled (and none failed; any failed: 1), 130 when
interrupted, 141 when the reader of its output went away (``nursery experiments -f json |
head``: the rest of the output is dropped, nothing printed, as a command killed by
SIGPIPE).
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from api.cli import bodies, compare, remote, reproduce, run
from api.cli.errors import CliError, UsageError
from api.client import NurseryError

#: The exit status when stdout's reader has gone (128 + SIGPIPE, as the shell reports a
#: command SIGPIPE killed).
EXIT_BROKEN_PIPE = 141

EXIT_CODES = """\
exit codes: 0 success; 2 bad input; 1 the work failed, or the service answered an error
or could not be reached (one line on stderr); 3 submit --wait saw experiments cancelled
(none failed); 130 interrupted; 141 the output's reader went away (| head)"""


class _OneLineParser(argparse.ArgumentParser):
    """argparse, but bad arguments print one line (not the usage block) and exit 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise UsageError(f"{self.prog}: {message}")


def build_parser() -> argparse.ArgumentParser:
    parser = _OneLineParser(prog="nursery", description=__doc__.splitlines()[0],
                            epilog=EXIT_CODES, formatter_class=argparse.RawDescriptionHelpFormatter)
    subs = parser.add_subparsers(dest="command", required=True, parser_class=_OneLineParser)
    bodies.register(subs)
    run.register(subs)
    remote.register(subs)
    compare.register(subs)
    reproduce.register(subs)
    return parser


def _drop_stdout() -> None:
    """Points stdout at the null device, so that the interpreter's last flush of what is
    still buffered does not fail (and print) again at exit."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):
        return  # not a file (tests capture it)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, fd)
    finally:
        os.close(devnull)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit code."""
    try:
        args = build_parser().parse_args(argv)
        code = int(args.handler(args) or 0)
        sys.stdout.flush()  # a reader gone is seen here, not at exit
        return code
    except BrokenPipeError:
        _drop_stdout()
        return EXIT_BROKEN_PIPE
    except UsageError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except (CliError, NurseryError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
