"""Canonical JSON and content hashes: the one way this package turns data into a digest.

Release fingerprints, render keys and render fingerprints are all SHA-256 digests of
:func:`canonical_json`. Keys are sorted, floats are written exactly (``repr``), NaN is
refused, numpy arrays are replaced by the SHA-256 of their little-endian float64 bytes,
numpy scalars by their Python value and tuples by lists.

Two layouts exist because the digests published so far were made with them and must
not change: ``compact=True`` (``","``/``":"`` separators, UTF-8 kept) is the release
fingerprint's; ``compact=False`` (json's default separators, ASCII escapes) is the
render key's. Pure Python + numpy.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np


def _default(o):
    if isinstance(o, np.ndarray):
        return hashlib.sha256(np.ascontiguousarray(o, dtype="<f8").tobytes()).hexdigest()
    if isinstance(o, (np.integer, np.floating, np.bool_)):
        return o.item()
    if isinstance(o, tuple):
        return list(o)
    raise TypeError(f"not JSON-able: {type(o).__name__}")


def canonical_json(obj, *, compact: bool = True) -> str:
    """``obj`` as canonical JSON text (see the module docstring for the two layouts)."""
    if compact:
        return json.dumps(obj, sort_keys=True, separators=(",", ":"), ensure_ascii=False, allow_nan=False,
                          default=_default)
    return json.dumps(obj, sort_keys=True, allow_nan=False, default=_default)


def canonical_hash(obj, *, compact: bool = True, tag: bytes = b"") -> str:
    """Hex SHA-256 of ``tag + canonical_json(obj, compact=compact)`` (UTF-8)."""
    return hashlib.sha256(tag + canonical_json(obj, compact=compact).encode()).hexdigest()


def sha256_file(path: str | os.PathLike, chunk: int = 1 << 20) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(Path(path), "rb") as fh:
        while block := fh.read(chunk):
            h.update(block)
    return h.hexdigest()
