"""Variants: named option sets that make a condition of a grid, beside its controllers and
learners.

A grid lists its variants as a mapping ``{name: overrides}`` (or a list of
``{name, ...overrides}``); each variant's overrides replace the grid's own settings for
its experiments: ``controller_options``, ``learner_options`` and ``servo_options`` are
merged key by key over the grid's, ``servo``, ``physics`` (the preset, ``thesis`` or
``fast``) and ``target_direction`` replace it. The
body, seed, runs, trials and trial length stay the grid's: a variant changes the
condition, never the sample, so run ``r`` of a body has the same seed in every variant
and the comparison between variants stays paired.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from service.errors import InvalidInput

#: What a variant may set.
VARIANT_KEYS = (
    "controller_options",
    "learner_options",
    "servo",
    "servo_options",
    "target_direction",
    "physics",
)
#: Options merged key by key over the grid's; the other keys replace the grid's value.
MERGED_KEYS = ("controller_options", "learner_options", "servo_options")
#: Grid-wide settings a variant can never set, with the reason told to the client.
GRID_ONLY = {
    "body": "the bodies are the grid's own axis",
    "bodies": "the bodies are the grid's own axis",
    "seed": "seeds derive from the grid so that variants stay paired",
    "runs": "every variant has the grid's runs",
    "trials": "every variant has the grid's trial budget",
    "trial_seconds": "every variant has the grid's trial length",
    "controller": "the controllers are the grid's own axis",
    "controllers": "the controllers are the grid's own axis",
    "learner": "the learners are the grid's own axis",
    "learners": "the learners are the grid's own axis",
    "variant": "a variant's name is its key",
}
NAME_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.+-]{0,39}$")
MAX_VARIANTS = 20


@dataclass(frozen=True)
class Variant:
    """One named condition: the overrides it applies to the grid's settings."""

    name: str
    overrides: dict[str, Any] = field(default_factory=dict)

    def apply(self, base: Mapping[str, Any]) -> dict[str, Any]:
        """The grid's per-experiment settings with this variant's overrides applied."""
        out = dict(base)
        for key, value in self.overrides.items():
            if key in MERGED_KEYS:
                out[key] = {**dict(base.get(key) or {}), **value}
            else:
                out[key] = value
        return out

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, **self.overrides}


def _entries(raw: Any) -> list[tuple[str, Any, tuple[Any, ...]]]:
    """``(name, overrides, location)`` of each variant, in the order given."""
    loc = ("body", "variants")
    if isinstance(raw, Mapping):
        return [(name, value, (*loc, name)) for name, value in raw.items()]
    if isinstance(raw, list):
        out = []
        for i, item in enumerate(raw):
            if not isinstance(item, Mapping) or "name" not in item:
                raise InvalidInput((*loc, i), "each variant in a list needs a 'name'")
            rest = {k: v for k, v in item.items() if k != "name"}
            out.append((item["name"], rest, (*loc, i)))
        return out
    raise InvalidInput(loc, "must be a mapping of name to options, or a list of named options")


def parse_variants(raw: Any) -> list[Variant]:
    """Checks and normalises a grid's ``variants`` (``None``: the grid has none).

    Raises:
        InvalidInput: a duplicate or malformed name, an unknown key, a grid-wide
            setting, an option set that is not a mapping; located at the variant.
    """
    if raw is None:
        return []
    entries = _entries(raw)
    if not entries:
        raise InvalidInput(("body", "variants"), "must name at least one variant, or be left out")
    if len(entries) > MAX_VARIANTS:
        raise InvalidInput(("body", "variants"),
                           f"at most {MAX_VARIANTS} variants, got {len(entries)}")
    seen: set[str] = set()
    out = []
    for name, overrides, loc in entries:
        if not isinstance(name, str) or not NAME_PATTERN.match(name):
            raise InvalidInput(loc, f"variant name {name!r} must be 1-40 letters, digits or "
                                    "_ . + -, starting with a letter or digit")
        if name in seen:
            raise InvalidInput(loc, f"variant {name!r} appears twice")
        seen.add(name)
        if overrides is None:
            overrides = {}
        if not isinstance(overrides, Mapping):
            raise InvalidInput(loc, f"variant {name!r} must be a mapping of options")
        clean: dict[str, Any] = {}
        for key, value in overrides.items():
            if key in GRID_ONLY:
                raise InvalidInput((*loc, key),
                                   f"a variant cannot set {key!r}: {GRID_ONLY[key]}")
            if key not in VARIANT_KEYS:
                raise InvalidInput((*loc, key), f"unknown variant key {key!r}; a variant may "
                                                f"set {', '.join(VARIANT_KEYS)}")
            if key in MERGED_KEYS or key == "servo_options":
                if not isinstance(value, Mapping):
                    raise InvalidInput((*loc, key), f"{key} must be a mapping")
                value = dict(value)
            clean[key] = value
        out.append(Variant(name, clean))
    return out

