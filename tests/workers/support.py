"""Helpers the workers tests import."""

from __future__ import annotations


def plain_record(record) -> dict:
    """A trial record without its wall times, its checkpoint as hex: what must repeat."""
    d = record.to_dict()
    for key in ("wall_physics", "wall_controller", "wall_learner"):
        d.pop(key)
    d["checkpoint"] = record.checkpoint.hex()
    return d
