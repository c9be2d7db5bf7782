"""Exact, deterministic serialisation of a controller's state between trials.

Layout: ``b"NURSCK1\\n"``, a 4-byte little-endian header length, a JSON header
(format, metadata, and for every array its name, dtype, shape and byte range) and the
arrays' raw bytes, all zlib-compressed after the magic. No pickle, no timestamps: the
same state always gives the same bytes, and float64 values survive bit for bit.
"""

from __future__ import annotations

import json
import struct
import zlib
from typing import Any

import numpy as np

MAGIC = b"NURSCK1\n"
_DTYPES = {"float64", "int64"}


class CheckpointError(ValueError):
    """A checkpoint that cannot be read or does not fit the experiment."""


def encode(meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> bytes:
    """Serialise metadata and arrays.

    Args:
        meta: JSON-able metadata.
        arrays: name -> float64 or int64 array.

    Returns:
        The checkpoint bytes.
    """
    entries = []
    blobs = []
    offset = 0
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        if a.dtype.name not in _DTYPES:
            raise CheckpointError(f"array {name!r} has dtype {a.dtype}, need float64/int64")
        raw = a.astype(a.dtype.newbyteorder("<"), copy=False).tobytes()
        entries.append({"name": name, "dtype": a.dtype.name, "shape": list(a.shape),
                        "offset": offset, "nbytes": len(raw)})
        blobs.append(raw)
        offset += len(raw)
    header = json.dumps({"meta": meta, "arrays": entries}, sort_keys=True).encode()
    body = struct.pack("<I", len(header)) + header + b"".join(blobs)
    return MAGIC + zlib.compress(body, 6)


def decode(data: bytes) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Inverse of :func:`encode`.

    Raises:
        CheckpointError: not a checkpoint, or corrupt.
    """
    if not isinstance(data, bytes | bytearray | memoryview) or bytes(data[:8]) != MAGIC:
        raise CheckpointError("not a nursery checkpoint (bad magic)")
    try:
        body = zlib.decompress(bytes(data[8:]))
        (hlen,) = struct.unpack("<I", body[:4])
        header = json.loads(body[4 : 4 + hlen])
        blob = body[4 + hlen :]
        arrays = {}
        for e in header["arrays"]:
            raw = blob[e["offset"] : e["offset"] + e["nbytes"]]
            dt = np.dtype(e["dtype"]).newbyteorder("<")
            arrays[e["name"]] = np.frombuffer(raw, dtype=dt).reshape(e["shape"]).astype(
                e["dtype"]
            )
    except (zlib.error, struct.error, KeyError, ValueError, TypeError) as exc:
        raise CheckpointError(f"corrupt checkpoint: {exc}") from None
    return header["meta"], arrays
