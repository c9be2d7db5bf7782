"""The command line's argparse: one-line errors, help with each option's default, and
the sub-commands' descriptions.

Light on purpose: building the whole parser (for ``nursery --help`` or any verb) imports
nothing beyond the standard library; what a verb needs is imported when it runs.
"""

from __future__ import annotations

import argparse
import textwrap
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from api.cli.errors import UsageError

#: The width descriptions are filled to (as argparse fills the option's help).
WIDTH = 79


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Descriptions and epilogs as written (their line breaks kept); an option's help ends
    with its default, ``(default: 300)``, unless it has none (``None``, a flag's
    ``False``) or the help already says it."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if ("default" in text or default is None or default is False
                or default is argparse.SUPPRESS or default == []):
            return text
        if not action.option_strings and action.nargs not in ("?", "*"):
            return text  # a required positional: its default is never used
        shown = " ".join(map(str, default)) if isinstance(default, list | tuple) else default
        # the help is %-formatted afterwards: a % in the default must stay a %
        return f"{text} (default: {str(shown).replace('%', '%%')})"


class OneLineParser(argparse.ArgumentParser):
    """argparse, but bad arguments print one line (not the usage block) and exit 2; its
    help is laid out by :class:`HelpFormatter`."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> None:  # type: ignore[override]
        raise UsageError(f"{self.prog}: {message}")


def add_command(subs: argparse._SubParsersAction, name: str, summary: str,
                description: str | None = None) -> argparse.ArgumentParser:
    """A sub-command: ``summary`` is its line in the parent's list of commands, and
    ``description`` (default: the summary) opens its own ``--help``."""
    text = description or summary
    return subs.add_parser(name, help=summary,
                           description=textwrap.fill(text[:1].upper() + text[1:], WIDTH))


class LazyChoices(Sequence[str]):
    """The choices of an option, loaded on first use: ``nursery run``'s controllers and
    learners are the registries of the worker code, which imports torch; building the
    parser must not. Give the option a ``metavar`` (argparse lists the choices in the
    usage line otherwise) and ``%(choices)s`` in its help."""

    def __init__(self, load: Callable[[], Sequence[str]]) -> None:
        self._load = load
        self._names: tuple[str, ...] | None = None

    @property
    def names(self) -> tuple[str, ...]:
        if self._names is None:
            self._names = tuple(self._load())
        return self._names

    def __getitem__(self, index):  # type: ignore[no-untyped-def, override]
        return self.names[index]

    def __len__(self) -> int:
        return len(self.names)

    def __iter__(self) -> Iterator[str]:
        return iter(self.names)

    def __contains__(self, value: object) -> bool:
        return value in self.names
