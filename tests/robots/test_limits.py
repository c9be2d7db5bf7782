"""Bad input refused early and clearly: YAML that expands without end, bodies too large or
too deep for the simulator, servo options out of range."""

from __future__ import annotations

import math
import time

import pytest

from robots.body import (
    MAX_BODY_DEPTH,
    MAX_BODY_MODULES,
    MAX_BODY_MODULES_CEILING,
    BodyError,
    parse_body_yaml,
)
from robots.mjcf import SERVO_OPTION_RANGES, ServoParams
from robots.yamlsafe import (
    MAX_YAML_CHARS,
    MAX_YAML_DEPTH,
    MAX_YAML_NODES,
    YamlTooLarge,
    load_unique_yaml,
)


def billion_laughs(levels: int = 8, key: str = "description") -> str:
    """A body whose ``key`` is ``levels`` levels of aliases, nine apiece: 9^levels "lol"s
    in under 500 bytes."""
    lines = ["name: lol", f"{key}:", '  - &a0 [' + ", ".join(['"lol"'] * 9) + "]"]
    for i in range(1, levels):
        lines.append(f"  - &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]")
    lines.append("core: {front: {type: hinge}}")
    return "\n".join(lines) + "\n"


def test_the_billion_laughs_body_is_refused_fast_naming_the_line() -> None:
    text = billion_laughs()
    assert len(text) < 600
    t0 = time.perf_counter()
    with pytest.raises(BodyError) as info:
        parse_body_yaml(text)
    assert time.perf_counter() - t0 < 2.0
    assert info.value.path == "file"
    message = str(info.value)
    assert f"more than {MAX_YAML_NODES:,} nodes" in message and "aliases expanded" in message
    # the line of the alias that crossed the bound: one of the lists of aliases
    line = int(message.split("line ")[1].split(":")[0])
    assert text.splitlines()[line - 1].startswith("  - &a")


def test_the_loader_names_the_line_of_the_alias_that_expands_too_far() -> None:
    with pytest.raises(YamlTooLarge) as info:
        load_unique_yaml(billion_laughs(key="x"))
    assert info.value.line > 0 and "alias *a" in str(info.value)


def test_aliases_within_the_bound_still_load_and_share_a_leg() -> None:
    text = """
name: twins
core:
  left: &leg {type: hinge, rotation: 90, front: {type: brick}}
  right: *leg
"""
    body = parse_body_yaml(text)
    assert body.hinge_count == 2
    assert [m.path for m in body.modules] == [
        "core", "core.left", "core.left.front", "core.right", "core.right.front"]


def test_a_long_string_repeated_by_aliases_is_refused() -> None:
    text = "a: &s " + "x" * 1000 + "\nb: [" + ", ".join(["*s"] * 2000) + "]\n"
    with pytest.raises(YamlTooLarge, match="characters with its aliases expanded") as info:
        load_unique_yaml(text)
    assert info.value.line == 2


def test_an_alias_inside_its_own_anchor_is_refused() -> None:
    with pytest.raises(YamlTooLarge, match=r"line 1: alias \*x lies inside its own anchor"):
        load_unique_yaml("a: &x [1, *x]")


@pytest.mark.parametrize("depth", [MAX_YAML_DEPTH + 1, 5000, 50_000])
def test_deep_nesting_is_refused_without_a_recursion_error(depth: int) -> None:
    with pytest.raises(YamlTooLarge, match=f"nested deeper than {MAX_YAML_DEPTH} levels"):
        load_unique_yaml("[" * depth + "]" * depth)


def test_the_text_has_a_size_limit() -> None:
    text = "a: " + "x" * MAX_YAML_CHARS
    with pytest.raises(YamlTooLarge, match=f"at most {MAX_YAML_CHARS:,}"):
        load_unique_yaml(text)
    with pytest.raises(BodyError, match="characters; at most"):
        parse_body_yaml(text)


def test_a_description_must_be_text() -> None:
    with pytest.raises(BodyError, match="'description' must be text"):
        parse_body_yaml("description: [1, 2]\ncore: {front: {type: hinge}}\n")
    body = parse_body_yaml("description: 2024\ncore: {front: {type: hinge}}\n")
    assert body.description == "2024"


def comb(spine: int, arm: int) -> str:
    """A body of ``1 + spine * (1 + 2 * arm)`` modules (+1 hinge): a spine of bricks out
    of the core's front, each with an arm of ``arm`` bricks to its left and right."""
    def chain(n: int) -> str:
        text = "{type: brick}"
        for _ in range(n - 1):
            text = f"{{type: brick, front: {text}}}"
        return text

    arms = f", left: {chain(arm)}, right: {chain(arm)}" if arm else ""
    spec = f"{{type: brick{arms}}}"
    for _ in range(spine - 1):
        spec = f"{{type: brick{arms}, front: {spec}}}"
    return f"name: comb\ncore:\n  back: {{type: hinge}}\n  front: {spec}\n"


def modules_of(spine: int, arm: int) -> int:
    return 2 + spine * (1 + 2 * arm)


def test_the_module_cap_is_checked_while_parsing() -> None:
    # 2 + 51 * 5 = 257 modules: one past the cap; 2 + 2 * 127 = 256 fit.
    assert modules_of(51, 2) == MAX_BODY_MODULES + 1
    assert modules_of(2, 63) == MAX_BODY_MODULES
    with pytest.raises(BodyError, match=f"at most {MAX_BODY_MODULES}"):
        parse_body_yaml(comb(51, 2))
    assert len(parse_body_yaml(comb(2, 63)).modules) == MAX_BODY_MODULES
    # a caller may allow more, up to the ceiling
    assert len(parse_body_yaml(comb(51, 2), max_modules=300).modules) == 257
    with pytest.raises(ValueError, match="max_modules"):
        parse_body_yaml(comb(1, 0), max_modules=MAX_BODY_MODULES_CEILING + 1)


def test_a_body_of_5000_modules_is_refused_before_the_simulator_sees_it() -> None:
    text = comb(100, 25)  # 5,102 modules, 27 deep
    assert modules_of(100, 25) > 5000 and len(text) < MAX_YAML_CHARS
    t0 = time.perf_counter()
    with pytest.raises(BodyError, match=f"more than {MAX_BODY_MODULES} modules"):
        parse_body_yaml(text)
    assert time.perf_counter() - t0 < 5.0


def chain_body(depth: int) -> str:
    text = "{type: hinge}"
    for _ in range(depth - 1):
        text = f"{{type: brick, front: {text}}}"
    return f"core:\n  front: {text}\n"


def test_the_depth_cap_is_checked_while_parsing() -> None:
    assert parse_body_yaml(chain_body(MAX_BODY_DEPTH)).hinge_count == 1
    with pytest.raises(BodyError) as info:
        parse_body_yaml(chain_body(MAX_BODY_DEPTH + 1))
    assert f"at most {MAX_BODY_DEPTH} deep" in str(info.value)
    assert "more)" in info.value.path  # the long path elided


@pytest.mark.parametrize("depth", [1000, 5000])
def test_a_deep_body_is_refused_without_a_recursion_error(depth: int) -> None:
    with pytest.raises(BodyError, match="nested deeper than"):
        parse_body_yaml(chain_body(depth))


@pytest.mark.parametrize("key", sorted(SERVO_OPTION_RANGES))
def test_servo_options_have_finite_ranges(key: str) -> None:
    model = {"kp": "position", "p": "revolve"}[key]
    lo, hi = SERVO_OPTION_RANGES[key]
    assert math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi
    ServoParams.from_options(model, {key: lo})
    ServoParams.from_options(model, {key: hi})
    for bad in (hi * 1.01, lo / 2, 0, -1, math.inf, float("1e999"), math.nan, True, "3"):
        with pytest.raises(ValueError, match=rf"servo_options.{key} must be a number in "):
            ServoParams.from_options(model, {key: bad})
