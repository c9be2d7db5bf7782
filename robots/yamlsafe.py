"""YAML for files a person or a client wrote: a key given twice is an error, and the
document is bounded.

PyYAML keeps the last of two equal keys silently, which loses a slot of a body or a
variant of a grid without a word; this loader refuses it and says where.

Aliases (``*name``) repeat what an anchor (``&name``) names without repeating its text,
so a few hundred bytes can stand for billions of values ("billion laughs"): the parsed
data shares them, but whatever walks it (a validator, ``str``, a JSON response) expands
them all. The loader therefore counts the document as it would be written out without
aliases and refuses it, naming the alias's line, once that passes
:data:`MAX_YAML_NODES` nodes or :data:`MAX_YAML_SCALAR_CHARS` characters of scalars.
It also refuses text longer than :data:`MAX_YAML_CHARS`, nesting deeper than
:data:`MAX_YAML_DEPTH` (before the recursive composer could run out of stack) and an
alias inside its own anchor (a document that never ends).
"""

from __future__ import annotations

from typing import Any

import yaml

MAX_YAML_CHARS = 200_000
"""The longest text the loader parses, in characters (as ``BodyCreate.yaml``)."""
MAX_YAML_NODES = 100_000
"""The most nodes (mappings, sequences, scalars; keys count) a document may expand to."""
MAX_YAML_SCALAR_CHARS = 1_000_000
"""The most characters its scalars may add up to, aliases expanded."""
MAX_YAML_DEPTH = 160
"""The deepest nesting of mappings and sequences."""


class RepeatedKey(ValueError):
    """A mapping names one key twice; ``line`` is 1-based."""

    def __init__(self, key: Any, line: int) -> None:
        super().__init__(f"key {key!r} given twice (line {line})")
        self.key = key
        self.line = line


class YamlTooLarge(yaml.YAMLError, ValueError):
    """The text is too long, too deeply nested, or its aliases expand too far.

    A :class:`yaml.YAMLError` (every reader of bad YAML handles it) and a ValueError.

    Attributes:
        line: the 1-based line at fault (0 for the text's length).
        problem: what is wrong, in words.
    """

    def __init__(self, line: int, problem: str) -> None:
        super().__init__(f"line {line}: {problem}" if line else problem)
        self.line = line
        self.problem = problem


def _construct_unique_mapping(loader: yaml.SafeLoader, node: yaml.MappingNode) -> dict:
    loader.flatten_mapping(node)
    mapping: dict = {}
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=True)
        if key in mapping:
            raise RepeatedKey(key, key_node.start_mark.line + 1)
        mapping[key] = loader.construct_object(value_node, deep=True)
    return mapping


class _BoundedLoader(yaml.SafeLoader):
    """A safe loader whose mappings refuse repeated keys and whose composer counts the
    document's expanded size and depth as it builds the node graph."""

    max_nodes = MAX_YAML_NODES
    max_scalar_chars = MAX_YAML_SCALAR_CHARS
    max_depth = MAX_YAML_DEPTH

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._depth = 0
        self._nodes = 0
        self._chars = 0
        self._open_anchors: set[str] = set()
        self._sizes: dict[int, tuple[int, int]] = {}

    def compose_node(self, parent: Any, index: Any) -> Any:
        event = self.peek_event()
        line = event.start_mark.line + 1
        if isinstance(event, yaml.AliasEvent):
            if event.anchor in self._open_anchors:
                raise YamlTooLarge(line, f"alias *{event.anchor} lies inside its own anchor "
                                         "(a document without end)")
            node = super().compose_node(parent, index)
            nodes, chars = self._expanded(node)
            self._count(nodes, chars, line, f"alias *{event.anchor}")
            return node
        collection = isinstance(event, yaml.CollectionStartEvent)
        if collection:
            self._depth += 1
            if self._depth > self.max_depth:
                raise YamlTooLarge(line, f"nested deeper than {self.max_depth} levels")
        anchor = getattr(event, "anchor", None)
        if collection and anchor is not None:
            self._open_anchors.add(anchor)
        if isinstance(event, yaml.ScalarEvent):
            self._count(1, len(event.value), line, "this value")
        else:
            self._count(1, 0, line, "this node")
        try:
            return super().compose_node(parent, index)
        finally:
            if collection:
                self._depth -= 1
                self._open_anchors.discard(anchor)

    def _count(self, nodes: int, chars: int, line: int, what: str) -> None:
        self._nodes += nodes
        self._chars += chars
        if self._nodes > self.max_nodes:
            raise YamlTooLarge(line, f"{what} makes the document more than {self.max_nodes:,} "
                                     "nodes with its aliases expanded")
        if self._chars > self.max_scalar_chars:
            raise YamlTooLarge(line, f"{what} makes the document's values more than "
                                     f"{self.max_scalar_chars:,} characters with its aliases "
                                     "expanded")

    def _expanded(self, root: yaml.Node) -> tuple[int, int]:
        """``(nodes, scalar characters)`` of a complete node written out without aliases;
        shared nodes are sized once (no recursion, linear in the graph)."""
        sizes = self._sizes
        stack: list[tuple[yaml.Node, bool]] = [(root, False)]
        while stack:
            node, children_done = stack.pop()
            if id(node) in sizes:
                continue
            if isinstance(node, yaml.ScalarNode):
                sizes[id(node)] = (1, len(node.value))
                continue
            children = _children(node)
            if not children_done:
                stack.append((node, True))
                stack.extend((c, False) for c in children if id(c) not in sizes)
                continue
            nodes, chars = 1, 0
            for c in children:
                n, k = sizes[id(c)]
                nodes += n
                chars += k
            sizes[id(node)] = (nodes, chars)
        return sizes[id(root)]


def _children(node: yaml.Node) -> list[yaml.Node]:
    if isinstance(node, yaml.MappingNode):
        return [n for pair in node.value for n in pair]
    return list(node.value)


_BoundedLoader.add_constructor(
    yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_unique_mapping
)


def load_unique_yaml(text: str, *, max_chars: int = MAX_YAML_CHARS) -> Any:
    """Parses YAML (or JSON) text of at most ``max_chars`` characters.

    Raises:
        RepeatedKey: a mapping names a key twice.
        YamlTooLarge: the text is longer than ``max_chars``, nests deeper than
            :data:`MAX_YAML_DEPTH`, or its aliases expand it past :data:`MAX_YAML_NODES`
            nodes or :data:`MAX_YAML_SCALAR_CHARS` characters (or into itself).
        yaml.YAMLError: the text is not YAML.
    """
    if not isinstance(text, str):
        raise TypeError(f"YAML text must be a str, got {type(text).__name__}")
    if len(text) > max_chars:
        raise YamlTooLarge(0, f"the text is {len(text):,} characters; at most {max_chars:,}")
    loader = _BoundedLoader(text)
    try:
        return loader.get_single_data()
    finally:
        loader.dispose()
