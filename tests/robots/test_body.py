"""Body files: the six bodies' counts, and validation that names the offending module."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from robots.body import MAX_HINGES, BodyError, builtin_body_names, load_body, parse_body_yaml

EXPECTED = {
    # name: (hinges, neighbour pairs, weights)
    "spider": (8, 10, 18),
    "gecko": (6, 7, 13),
    "snake": (8, 7, 15),
    "babyA": (8, 8, 16),
    "babyB": (10, 12, 22),
    "6677": (10, 9, 19),
}


def test_the_six_thesis_bodies_ship() -> None:
    assert builtin_body_names() == list(EXPECTED)


@pytest.mark.parametrize("name", EXPECTED)
def test_counts_match_the_file_comment(name: str) -> None:
    body = load_body(name)
    hinges, pairs, weights = EXPECTED[name]
    assert (body.hinge_count, len(body.neighbour_pairs), body.weight_count) == (
        hinges, pairs, weights)
    text = (Path(__file__).parents[2] / "robots" / "bodies" / f"{name}.yaml").read_text()
    comment = re.search(r"(\d+) hinges, (\d+) neighbour pairs, (\d+) CPG weights, ([\d.]+) kg",
                        text)
    assert comment, "the file states its counts in its first comment"
    assert tuple(int(x) for x in comment.groups()[:3]) == (hinges, pairs, weights)
    assert float(comment.group(4)) == pytest.approx(body.mass, abs=5e-4)


def test_spider_topology_is_the_thesis_figure_6() -> None:
    spider = load_body("spider")
    assert spider.mass == pytest.approx(0.250 + 4 * (2 * 0.069 + 2 * 0.030))
    cells = [h.cell for h in spider.hinges]
    assert sorted(cells) == sorted(
        [(1, 0), (3, 0), (0, 1), (0, 3), (-1, 0), (-3, 0), (0, -1), (0, -3)])
    for a, b in spider.neighbour_pairs:
        (xa, ya), (xb, yb) = cells[a], cells[b]
        assert abs(xa - xb) + abs(ya - yb) == 2
    # every hinge pair at distance 2 is listed, and no other
    all_pairs = {(a, b) for a in range(8) for b in range(a + 1, 8)
                 if abs(cells[a][0] - cells[b][0]) + abs(cells[a][1] - cells[b][1]) == 2}
    assert set(spider.neighbour_pairs) == all_pairs


def test_6677_is_a_documented_reconstruction() -> None:
    body = load_body("6677")
    assert 8 <= body.hinge_count <= 10
    assert "reconstruction" in body.description.lower()


def test_any_valid_file_works(tmp_path: Path) -> None:
    path = tmp_path / "tiny.yaml"
    path.write_text("name: tiny\ncore:\n  front: {type: hinge, front: {type: brick}}\n")
    body = load_body(str(path))
    assert (body.name, body.hinge_count, body.weight_count) == ("tiny", 1, 1)


BAD = {
    "unknown type": ("core:\n  front: {type: wheel}\n", "core.front", "unknown module type"),
    "unknown slot": ("core:\n  front: {type: hinge, left: {type: brick}}\n", "core.front",
                     "unknown slot 'left'"),
    "reused slot": ("core:\n  front: {type: hinge}\n  front: {type: hinge}\n", "file",
                    "given twice"),
    "overlap": (
        "core:\n"
        "  front: {type: brick, left: {type: brick, right: {type: hinge}}}\n"
        "  left: {type: brick, right: {type: brick}}\n",
        "core.left.right", "two modules on lattice cell (1, 1)"),
    "no hinge": ("core:\n  front: {type: brick}\n", "core", "no hinge"),
    "malformed": ("core: [front\n", "file", "malformed YAML"),
    "not a mapping": ("- 1\n- 2\n", "file", "mapping"),
    "missing type": ("core:\n  back: {rotation: 90}\n", "core.back", "missing 'type'"),
    "bad rotation": ("core:\n  back: {type: hinge, rotation: 45}\n", "core.back",
                     "multiple of 90"),
    "second core": ("core:\n  back: {type: core}\n", "core.back", "exactly one core"),
    "out of plane": ("core:\n  back: {type: brick, rotation: 90, left: {type: hinge}}\n",
                     "core.back.left", "out of the lattice plane"),
}


@pytest.mark.parametrize("case", BAD)
def test_invalid_bodies_raise_a_typed_error_naming_the_module(case: str) -> None:
    text, path, problem = BAD[case]
    with pytest.raises(BodyError) as info:
        parse_body_yaml(text)
    assert info.value.path == path
    assert problem in str(info.value)


def test_more_than_64_hinges_is_refused() -> None:
    # a chain of 65 hinges out of the front (65 deep, within the depth cap)
    chain = "{type: hinge}"
    for _ in range(MAX_HINGES):
        chain = f"{{type: hinge, front: {chain}}}"
    with pytest.raises(BodyError, match="at most 64"):
        parse_body_yaml(f"core:\n  front: {chain}\n")


def test_unknown_builtin_name_is_not_found() -> None:
    with pytest.raises(FileNotFoundError, match="no body named 'dragon'"):
        load_body("dragon")
