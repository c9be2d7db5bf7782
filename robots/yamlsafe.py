"""YAML for files a person or a client wrote: a key given twice is an error.

PyYAML keeps the last of two equal keys silently, which loses a slot of a body or a
variant of a grid without a word; this loader refuses it and says where.
"""

from __future__ import annotations

from typing import Any

import yaml


class RepeatedKey(ValueError):
    """A mapping names one key twice; ``line`` is 1-based."""

    def __init__(self, key: Any, line: int) -> None:
        super().__init__(f"key {key!r} given twice (line {line})")
        self.key = key
        self.line = line


class _UniqueKeyLoader(yaml.SafeLoader):
    """A safe loader whose mappings refuse repeated keys."""


def _construct_unique_mapping(loader: _UniqueKeyLoader, node: yaml.MappingNode) -> dict:
    loader.flatten_mapping(node)
    mapping: dict = {}
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=True)
        if key in mapping:
            raise RepeatedKey(key, key_node.start_mark.line + 1)
        mapping[key] = loader.construct_object(value_node, deep=True)
    return mapping


_UniqueKeyLoader.add_constructor(
    yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_unique_mapping
)


def load_unique_yaml(text: str) -> Any:
    """Parses YAML (or JSON) text.

    Raises:
        RepeatedKey: a mapping names a key twice.
        yaml.YAMLError: the text is not YAML.
    """
    return yaml.load(text, Loader=_UniqueKeyLoader)  # noqa: S506 - a safe loader
