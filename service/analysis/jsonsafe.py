"""Turn analysis results into plain JSON values.

Endpoints return these results directly, and JSON has no NaN or infinity: every
non-finite float becomes ``None`` so ``json.dumps(..., allow_nan=False)`` always works.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np


def json_safe(value: Any) -> Any:
    """Recursively convert dataclasses, numpy values and containers to JSON-safe values."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        to_dict = getattr(value, "to_dict", None)
        if callable(to_dict):
            return to_dict()
        return fields_dict(value)
    if isinstance(value, Mapping):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return [json_safe(v) for v in value.tolist()]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        f = float(value)
        return f if math.isfinite(f) else None
    return value


def finite_or_none(value: float | None) -> float | None:
    """A float for JSON, or None where the value is missing or not finite."""
    if value is None:
        return None
    f = float(value)
    return f if math.isfinite(f) else None


def fields_dict(obj: Any) -> dict[str, Any]:
    """A dataclass's fields as a JSON-safe dict (the body of every ``to_dict``)."""
    return {f.name: json_safe(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
