"""The bounded YAML loader for files a person wrote (grid files, body files), for the
clients: :mod:`robots.yamlsafe` through the service layer (api/ does not import robots/),
and nothing more, so that reading a grid file imports PyYAML and no physics.
"""

from __future__ import annotations

from robots.yamlsafe import MAX_YAML_CHARS, RepeatedKey, YamlTooLarge, load_unique_yaml

__all__ = ["MAX_YAML_CHARS", "RepeatedKey", "YamlTooLarge", "load_unique_yaml"]
