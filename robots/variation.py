"""Body variation for evolution: random bodies, mutations of the module tree, crossover.

A genome here is a body file's plain data (the mapping ``{"name", "core": {...}}`` that
:func:`robots.body.parse_body` validates), so every individual can be stored, shown and
learned on exactly like a hand-written body. Every operator is pure: it copies its
parents, draws only from the generator it is given, and returns an :class:`Offspring`
whose body validated and respects the :class:`BodyLimits`, or raises
:class:`CannotVary` saying why nothing valid could be made (a body with no free slot
cannot grow; removing the only hinge would leave nothing to move).

Where a module can go is read from the parsed body (each module's lattice cell, heading
and roll), so only slots that point at a free cell in the lattice plane are offered;
the result is parsed again all the same, and a candidate that fails is skipped.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import yaml

from robots.body import (
    MAX_BODY_DEPTH,
    MAX_HINGES,
    Body,
    BodyError,
    ModuleNode,
    parse_body,
)
from robots.modules import MODULE_TYPES

ROTATIONS = (0, 90, 180, -90)
"""The rotations a new or re-rotated module may take (degrees about its attachment)."""
OPERATORS = ("add_module", "remove_subtree", "rotate", "swap_type")
"""The mutation operators, by name (the keys of a mutation's ``rates``)."""
_DIRECTIONS = ((1, 0), (0, 1), (-1, 0), (0, -1))


class CannotVary(ValueError):
    """No valid body could be made by an operator from these parents.

    Attributes:
        operator: the operator's name.
        reason: why, in words.
    """

    def __init__(self, operator: str, reason: str) -> None:
        super().__init__(f"{operator}: {reason}")
        self.operator = operator
        self.reason = reason


@dataclass(frozen=True)
class BodyLimits:
    """The bodies evolution may make.

    Attributes:
        max_modules: modules including the core, 2..256.
        min_hinges: at least this many hinges, 1..max_hinges.
        max_hinges: at most this many hinges, 1..64 (the CPG grows with k^2).
        max_depth: modules on the path from the core to any module, 1..128.
        hinge_probability: chance a new module is a hinge (else a brick), 0..1.
    """

    max_modules: int = 20
    min_hinges: int = 1
    max_hinges: int = 12
    max_depth: int = 8
    hinge_probability: float = 0.5

    def __post_init__(self) -> None:
        def integer(name: str, lo: int, hi: int) -> None:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
                raise ValueError(f"{name} must be an integer in {lo}..{hi}, got {v!r}")

        integer("max_modules", 2, 256)
        integer("max_hinges", 1, MAX_HINGES)
        integer("min_hinges", 1, self.max_hinges)
        integer("max_depth", 1, MAX_BODY_DEPTH)
        p = self.hinge_probability
        if isinstance(p, bool) or not isinstance(p, int | float) or not 0.0 <= p <= 1.0:
            raise ValueError(f"hinge_probability must be a number in 0..1, got {p!r}")
        if self.min_hinges > self.max_modules - 1:
            raise ValueError(f"min_hinges {self.min_hinges} cannot fit in {self.max_modules} "
                             "modules (the core is one)")

    def check(self, body: Body) -> str | None:
        """Why ``body`` breaks these limits, or None when it keeps them."""
        if len(body.modules) > self.max_modules:
            return f"{len(body.modules)} modules, more than {self.max_modules}"
        if not self.min_hinges <= body.hinge_count <= self.max_hinges:
            return (f"{body.hinge_count} hinges, outside {self.min_hinges}.."
                    f"{self.max_hinges}")
        deepest = max(m.path.count(".") for m in body.modules)
        if deepest > self.max_depth:
            return f"a module {deepest} deep, more than {self.max_depth}"
        return None


@dataclass(frozen=True)
class Offspring:
    """A new body and how it was made.

    Attributes:
        data: the body file's plain data (``yaml.safe_dump``-able).
        body: ``data`` parsed and validated.
        operator: ``random``, ``crossover`` or a mutation operator's name.
        detail: where it acted, e.g. ``core.left.front`` (empty for ``random``).
    """

    data: dict[str, Any]
    body: Body
    operator: str
    detail: str = ""

    def yaml_text(self) -> str:
        """The body file (stable key order, so equal bodies give equal text)."""
        return body_yaml(self.data)


def body_yaml(data: Mapping[str, Any]) -> str:
    """A body's plain data as body-file YAML (no aliases, keys as given)."""
    return yaml.safe_dump(dict(data), sort_keys=False, default_flow_style=False)


def body_data(body: Body) -> dict[str, Any]:
    """The plain data of a parsed body (the inverse of :func:`robots.body.parse_body`)."""
    def subtree(node: ModuleNode) -> dict[str, Any]:
        out: dict[str, Any] = {} if node.parent is None else {"type": node.type.name}
        if node.parent is not None and node.rotation:
            out["rotation"] = node.rotation
        for c in node.children:
            child = body.modules[c]
            out[child.slot] = subtree(child)
        return out

    data: dict[str, Any] = {"name": body.name}
    if body.description:
        data["description"] = body.description
    data["core"] = subtree(body.modules[0])
    return data


# -- the tree as plain data -------------------------------------------------------------

def _node_at(data: dict[str, Any], path: str) -> dict[str, Any]:
    """The mapping of the module at a dotted path (``core.front.left``)."""
    parts = path.split(".")
    node = data["core"]
    for key in parts[1:]:
        node = node[key]
    return node


def _parent_and_slot(data: dict[str, Any], path: str) -> tuple[dict[str, Any], str]:
    parent_path, slot = path.rsplit(".", 1)
    return _node_at(data, parent_path), slot


def _validated(data: dict[str, Any], limits: BodyLimits) -> Body | None:
    """``data`` parsed, or None when it is not a valid body within the limits."""
    try:
        body = parse_body(data, max_modules=max(limits.max_modules, 2))
    except BodyError:
        return None
    return None if limits.check(body) else body


def _free_slots(body: Body, limits: BodyLimits) -> list[tuple[str, str]]:
    """``(parent path, slot)`` of every empty slot a new module could fill: pointing at a
    free lattice cell, in the lattice plane, and not deeper than the limit."""
    taken = {m.cell for m in body.modules}
    out = []
    for m in body.modules:
        if m.path.count(".") + 1 > limits.max_depth:
            continue
        used = {body.modules[c].slot for c in m.children}
        for slot, turns in m.type.slots.items():
            if slot in used:
                continue
            if m.type.name == "brick" and slot != "front" and m.roll % 180 == 90:
                continue  # points out of the lattice plane
            if m.roll == 180:
                turns = (-turns) % 4
            dx, dy = _DIRECTIONS[(m.heading + turns) % 4]
            if (m.cell[0] + dx, m.cell[1] + dy) not in taken:
                out.append((m.path, slot))
    return out


def _shuffled(rng: np.random.Generator, items: list) -> list:
    return [items[i] for i in rng.permutation(len(items))]


def _new_module(rng: np.random.Generator, limits: BodyLimits) -> dict[str, Any]:
    kind = "hinge" if rng.random() < limits.hinge_probability else "brick"
    rotation = int(ROTATIONS[int(rng.integers(len(ROTATIONS)))])
    return {"type": kind, "rotation": rotation} if rotation else {"type": kind}


# -- random bodies ----------------------------------------------------------------------

def random_body(rng: np.random.Generator, limits: BodyLimits = BodyLimits(),
                name: str = "random", modules: int | None = None) -> Offspring:
    """A body grown from a bare core by adding modules at random free slots.

    Args:
        rng: the only source of randomness.
        limits: the body's bounds; the hinge count ends within them.
        name: the body's name.
        modules: how many modules to aim for, the core included (default: uniform in
            ``min_hinges + 1 .. max_modules``); growth stops early where no slot is free.

    Raises:
        CannotVary: no body within the limits was found in 100 attempts.
    """
    lo = limits.min_hinges + 1
    for _ in range(100):
        target = int(rng.integers(lo, limits.max_modules + 1)) if modules is None else modules
        target = min(max(target, lo), limits.max_modules)
        data: dict[str, Any] = {"name": name, "core": {}}
        hinges = 0
        for count in range(1, target):
            grown = parse_body(data, max_modules=limits.max_modules, allow_hingeless=True)
            slots = _free_slots(grown, limits)
            if not slots:
                break
            parent, slot = slots[int(rng.integers(len(slots)))]
            module = _new_module(rng, limits)
            if hinges + (target - count) <= limits.min_hinges:
                module["type"] = "hinge"  # every module still to place must be a hinge
            if hinges >= limits.max_hinges:
                module["type"] = "brick"
            _node_at(data, parent)[slot] = module
            hinges += module["type"] == "hinge"
        body = _validated(data, limits)
        if body is not None:
            return Offspring(data, body, "random")
    raise CannotVary("random", f"no body within the limits in 100 attempts ({limits})")


# -- mutations --------------------------------------------------------------------------

def add_module(data: Mapping[str, Any], rng: np.random.Generator,
               limits: BodyLimits = BodyLimits()) -> Offspring:
    """One new brick or hinge (random type and rotation) at a random free slot."""
    body = _validated(dict(data), _loose(limits))
    if body is None:
        raise CannotVary("add_module", "the parent is not a valid body")
    if len(body.modules) >= limits.max_modules:
        raise CannotVary("add_module", f"the body already has {len(body.modules)} modules")
    for parent, slot in _shuffled(rng, _free_slots(body, limits)):
        child = copy.deepcopy(dict(data))
        module = _new_module(rng, limits)
        if body.hinge_count >= limits.max_hinges:
            module["type"] = "brick"
        _node_at(child, parent)[slot] = module
        new = _validated(child, limits)
        if new is not None:
            return Offspring(child, new, "add_module", f"{parent}.{slot}")
    raise CannotVary("add_module", "no free slot takes a module within the limits")


def remove_subtree(data: Mapping[str, Any], rng: np.random.Generator,
                   limits: BodyLimits = BodyLimits()) -> Offspring:
    """A random module other than the core removed with everything attached to it."""
    body = _validated(dict(data), _loose(limits))
    if body is None:
        raise CannotVary("remove_subtree", "the parent is not a valid body")
    for m in _shuffled(rng, list(body.modules[1:])):
        child = copy.deepcopy(dict(data))
        parent, slot = _parent_and_slot(child, m.path)
        del parent[slot]
        new = _validated(child, limits)
        if new is not None:
            return Offspring(child, new, "remove_subtree", m.path)
    raise CannotVary("remove_subtree",
                     f"every removal leaves fewer than {limits.min_hinges} hinge(s)")


def rotate(data: Mapping[str, Any], rng: np.random.Generator,
           limits: BodyLimits = BodyLimits()) -> Offspring:
    """A random module other than the core turned to another rotation (where the turned
    subtree still fits the lattice)."""
    body = _validated(dict(data), _loose(limits))
    if body is None:
        raise CannotVary("rotate", "the parent is not a valid body")
    for m in _shuffled(rng, list(body.modules[1:])):
        for rotation in _shuffled(rng, [r for r in ROTATIONS if r != m.rotation]):
            child = copy.deepcopy(dict(data))
            node = _node_at(child, m.path)
            node.pop("rotation", None)
            if rotation:
                node["rotation"] = rotation
            new = _validated(child, limits)
            if new is not None:
                return Offspring(child, new, "rotate", m.path)
    raise CannotVary("rotate", "no module can turn without leaving the lattice")


def swap_type(data: Mapping[str, Any], rng: np.random.Generator,
              limits: BodyLimits = BodyLimits()) -> Offspring:
    """A random brick made a hinge or hinge made a brick, where the slots allow (a hinge
    has only a front slot, so a brick with side children stays a brick)."""
    body = _validated(dict(data), _loose(limits))
    if body is None:
        raise CannotVary("swap_type", "the parent is not a valid body")
    for m in _shuffled(rng, list(body.modules[1:])):
        other = "brick" if m.type.name == "hinge" else "hinge"
        if not all(body.modules[c].slot in MODULE_TYPES[other].slots for c in m.children):
            continue
        child = copy.deepcopy(dict(data))
        _node_at(child, m.path)["type"] = other
        new = _validated(child, limits)
        if new is not None:
            return Offspring(child, new, "swap_type", m.path)
    raise CannotVary("swap_type", "no module can change type within the limits")


MUTATIONS: dict[str, Callable[..., Offspring]] = {
    "add_module": add_module,
    "remove_subtree": remove_subtree,
    "rotate": rotate,
    "swap_type": swap_type,
}


def mutate(data: Mapping[str, Any], rng: np.random.Generator,
           rates: Mapping[str, float] | None = None,
           limits: BodyLimits = BodyLimits()) -> Offspring:
    """One mutation, its operator drawn with probability proportional to ``rates``
    (default: all equal); an operator that cannot act gives way to the others, drawn
    again among those left.

    Raises:
        ValueError: an unknown operator or a negative or all-zero rate.
        CannotVary: no operator could act.
    """
    rates = dict(rates) if rates is not None else dict.fromkeys(OPERATORS, 1.0)
    unknown = sorted(set(rates) - set(OPERATORS))
    if unknown:
        raise ValueError(f"unknown mutation operator(s) {unknown}; known: {list(OPERATORS)}")
    if any(not np.isfinite(r) or r < 0 for r in rates.values()) or not any(rates.values()):
        raise ValueError("mutation rates must be finite, >= 0 and not all zero")
    left = [op for op in OPERATORS if rates.get(op, 0.0) > 0]
    reasons = []
    while left:
        w = np.array([rates[op] for op in left], dtype=np.float64)
        op = left[int(rng.choice(len(left), p=w / w.sum()))]
        try:
            return MUTATIONS[op](data, rng, limits)
        except CannotVary as exc:
            reasons.append(str(exc))
            left.remove(op)
    raise CannotVary("mutate", "; ".join(reasons))


def crossover(a: Mapping[str, Any], b: Mapping[str, Any], rng: np.random.Generator,
              limits: BodyLimits = BodyLimits()) -> Offspring:
    """Parent ``a`` with one of its subtrees (not the core) replaced by a subtree of
    ``b``, or with a subtree of ``b`` grafted into one of its free slots; the first
    random pairing that gives a valid body within the limits.

    Raises:
        CannotVary: no pairing of ``a``'s places and ``b``'s subtrees fits.
    """
    body_a = _validated(dict(a), _loose(limits))
    body_b = _validated(dict(b), _loose(limits))
    if body_a is None or body_b is None:
        raise CannotVary("crossover", "a parent is not a valid body")
    places = [m.path for m in body_a.modules[1:]]
    places += [f"{p}.{s}" for p, s in _free_slots(body_a, limits)]
    donors = [m.path for m in body_b.modules[1:]]
    for place in _shuffled(rng, places):
        for donor in _shuffled(rng, donors):
            child = copy.deepcopy(dict(a))
            parent, slot = _parent_and_slot(child, place)
            parent[slot] = copy.deepcopy(_node_at(dict(b), donor))
            new = _validated(child, limits)
            if new is not None:
                return Offspring(child, new, "crossover", f"{place}<-{donor}")
    raise CannotVary("crossover", "no subtree of the second parent fits the first")


def _loose(limits: BodyLimits) -> BodyLimits:
    """Limits a parent is read under: any valid body up to the module cap (a named
    initial body may be larger than what evolution makes)."""
    return BodyLimits(max_modules=256, min_hinges=1, max_hinges=MAX_HINGES,
                      max_depth=MAX_BODY_DEPTH, hinge_probability=limits.hinge_probability)
