"""Every random stream of an experiment, derived from its seed.

A stream is ``numpy.random.SeedSequence([seed, stream_id, *index])``: the LHS design,
each trial's acquisition search, each trial's actuator noise and the IMC
initialisation each get their own generator. Nothing uses a global RNG, and a stream
for trial ``n`` depends only on ``(seed, n)``, which is what makes resuming exact.
"""

from __future__ import annotations

import zlib

import numpy as np

STREAMS = ("lhs", "learner", "random", "noise", "imc_init", "local")


def stream_id(stream: str) -> int:
    """A stable 32-bit id of a stream name (CRC-32)."""
    if stream not in STREAMS:
        raise ValueError(f"unknown random stream {stream!r}; known: {STREAMS}")
    return zlib.crc32(stream.encode())


def seed_sequence(seed: int, stream: str, *index: int) -> np.random.SeedSequence:
    """The seed sequence of ``stream`` (optionally one ``index``, e.g. a trial number)."""
    if seed < 0:
        raise ValueError(f"seed must be >= 0, got {seed}")
    return np.random.SeedSequence([int(seed), stream_id(stream), *map(int, index)])


def generator(seed: int, stream: str, *index: int) -> np.random.Generator:
    """A fresh PCG64 generator for ``stream``."""
    return np.random.Generator(np.random.PCG64(seed_sequence(seed, stream, *index)))


def int_seed(seed: int, stream: str, *index: int) -> int:
    """A 63-bit integer seed for libraries that take one (torch's Sobol, the simulator)."""
    return int(seed_sequence(seed, stream, *index).generate_state(1, np.uint64)[0] >> 1)
