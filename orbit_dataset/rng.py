"""Deterministic, platform-independent random streams.

NumPy promises that a *bit generator* keeps its raw stream, but not that
``Generator`` methods (``normal``, ``standard_t``, ``choice``, ...) keep theirs
across releases. Everything random in orbit-dataset is therefore derived from
raw 64-bit words through the transforms documented here, so (seed, name) gives
the same numbers on any platform and any NumPy / SciPy release (up to the last
bit of ``log``/``sqrt`` in the C library, which trajectory hashes absorb; see
:func:`orbit_dataset.views.sampler.trajectory_hash`).

Streams
-------
:func:`stream` ``(seed, name)`` opens an independent stream. Its key is the first
16 bytes of ``SHA-256("orbit-dataset/rng/v1\\0<seed in decimal>\\0<name>")``
read as two little-endian uint64 words; the bit generator is NumPy's
``Philox`` (Philox4x64-10, a counter-based generator) with that key and the
counter set to zero. Every component of a sampler draws from its own named
stream, so adding a component or changing how many numbers one component draws
never shifts the numbers of another.

Transforms (each draw consumes raw words in order, one call after another)
-------------------------------------------------------------------------
* ``uniform(low, high)``: ``u = (w >> 11) * 2**-53`` in [0, 1) (53 bits, one word
  per number), then ``low + (high - low) * u``.
* ``normal(mean, std)``: inverse CDF, ``mean + std * ndtri(u')`` with
  ``u' = ((w >> 11) + 0.5) * 2**-53`` in (0, 1), one word per number;
  ``scipy.special.ndtri`` is the Cephes rational approximation.
* ``student_t(df, scale)`` for integer ``df``: ``scale * Z / sqrt(V / df)`` with
  ``V = Z_1**2 + ... + Z_df**2``; for ``size = m`` the m numerators Z are drawn
  first, then the m x df chi-square normals in row-major order (``df + 1``
  words per number). This is exactly Student's t, built from our own normals.
* ``integers(low, high)``: ``low + floor(u * (high - low))`` (bias <= 2**-53 per value).
* ``choice(options, p)``: one uniform u; the first index i with
  ``u < cumsum(p)[i] / sum(p)`` (the last index if rounding leaves none).
* ``sign()``: ``+1`` if ``u < 0.5`` else ``-1``.
"""

from __future__ import annotations

import hashlib
import math
import numbers
from collections.abc import Sequence

import numpy as np
from scipy.special import ndtri

from orbit_dataset.errors import InvalidInputError

#: Version of the key derivation and transforms above; part of every stream key.
RNG_VERSION = 1

#: Human-readable name of the construction (recorded in clip metadata).
RNG_ALGORITHM = "philox4x64-10, key = sha256('orbit-dataset/rng/v1', seed, name)[:16]"

_KEY_PREFIX = b"orbit-dataset/rng/v%d\x00" % RNG_VERSION
_TWO_POW_M53 = 2.0**-53
MAX_SEED = 2**64 - 1


def check_seed(seed) -> int:
    """Return ``seed`` as an int after checking it is an integer in [0, 2**64)."""
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, numbers.Integral):
        raise InvalidInputError(f"seed must be a non-negative integer; got {seed!r} ({type(seed).__name__})")
    seed = int(seed)
    if not 0 <= seed <= MAX_SEED:
        raise InvalidInputError(f"seed must lie in [0, 2**64 - 1]; got {seed}")
    return seed


def stream_key(seed: int, name: str) -> np.ndarray:
    """The (2,) uint64 Philox key of stream ``(seed, name)`` (see the module docstring)."""
    seed = check_seed(seed)
    if not isinstance(name, str) or not name:
        raise InvalidInputError(f"stream name must be a non-empty string; got {name!r}")
    digest = hashlib.sha256(_KEY_PREFIX + str(seed).encode("ascii") + b"\x00" + name.encode("utf-8")).digest()
    return np.array(
        [int.from_bytes(digest[0:8], "little"), int.from_bytes(digest[8:16], "little")], dtype=np.uint64
    )


def _check_size(size) -> tuple[int, ...] | None:
    if size is None:
        return None
    shape = (size,) if isinstance(size, numbers.Integral) else tuple(size)
    if any((not isinstance(s, numbers.Integral)) or s < 0 for s in shape):
        raise InvalidInputError(f"size must be None, a non-negative int or a tuple of them; got {size!r}")
    return tuple(int(s) for s in shape)


def _out(values: np.ndarray, shape):
    return float(values[0]) if shape is None else values.reshape(shape)


class RandomStream:
    """One named, deterministic random stream (see the module docstring).

    Args:
        seed: integer in [0, 2**64).
        name: stream name, e.g. ``"base/pitch"``; different names give independent streams.

    Every method with ``size=None`` returns a Python ``float`` (or ``int``),
    otherwise a float64 (int64) array of that shape.
    """

    def __init__(self, seed: int, name: str):
        self.seed = check_seed(seed)
        self.name = name
        self._bits = np.random.Philox(key=stream_key(self.seed, name), counter=np.zeros(4, dtype=np.uint64))
        self.words_used = 0

    def __repr__(self) -> str:
        return f"RandomStream(seed={self.seed}, name={self.name!r}, words_used={self.words_used})"

    def raw(self, n: int) -> np.ndarray:
        """The next ``n`` raw 64-bit words, (n,) uint64."""
        n = int(n)
        if n < 0:
            raise InvalidInputError(f"number of raw words must be >= 0; got {n}")
        self.words_used += n
        return np.asarray(self._bits.random_raw(n), dtype=np.uint64)

    def _unit(self, n: int, open_interval: bool = False) -> np.ndarray:
        mantissa = (self.raw(n) >> np.uint64(11)).astype(np.float64)  # exact: < 2**53
        if open_interval:
            mantissa += 0.5
        return mantissa * _TWO_POW_M53

    def uniform(self, low: float = 0.0, high: float = 1.0, size=None):
        """Uniform on [low, high): ``low + (high - low) * ((w >> 11) * 2**-53)``."""
        shape = _check_size(size)
        low, high = float(low), float(high)
        if not (math.isfinite(low) and math.isfinite(high) and low <= high):
            raise InvalidInputError(f"uniform needs finite low <= high; got low={low}, high={high}")
        u = self._unit(1 if shape is None else math.prod(shape))
        return _out(low + (high - low) * u, shape)

    def normal(self, mean: float = 0.0, std: float = 1.0, size=None):
        """Gaussian ``mean + std * ndtri(((w >> 11) + 0.5) * 2**-53)`` (``std`` is the standard deviation)."""
        shape = _check_size(size)
        if not (math.isfinite(mean) and math.isfinite(std) and std >= 0):
            raise InvalidInputError(f"normal needs finite mean and std >= 0; got mean={mean}, std={std}")
        z = ndtri(self._unit(1 if shape is None else math.prod(shape), open_interval=True))
        return _out(float(mean) + float(std) * z, shape)

    def student_t(self, df: int, scale: float = 1.0, size=None):
        """Student's t with integer ``df`` degrees of freedom times ``scale``: ``scale * Z / sqrt(chi2_df / df)``."""
        shape = _check_size(size)
        if isinstance(df, bool) or not isinstance(df, numbers.Integral) or df < 1:
            raise InvalidInputError(f"student_t needs an integer df >= 1 (non-integer df is not supported); got {df!r}")
        if not (math.isfinite(scale) and scale >= 0):
            raise InvalidInputError(f"student_t needs a finite scale >= 0; got {scale}")
        m = 1 if shape is None else math.prod(shape)
        z = self.normal(size=m)
        zz = self.normal(size=(m, int(df)))
        chi2 = zz[:, 0] ** 2
        for k in range(1, int(df)):  # fixed left-to-right order: bit-exact, unlike a SIMD reduction
            chi2 = chi2 + zz[:, k] ** 2
        return _out(float(scale) * z / np.sqrt(chi2 / int(df)), shape)

    def integers(self, low: int, high: int, size=None):
        """Integers uniform on [low, high): ``low + floor(u * (high - low))``."""
        shape = _check_size(size)
        if int(high) <= int(low):
            raise InvalidInputError(f"integers needs low < high; got low={low}, high={high}")
        u = self._unit(1 if shape is None else math.prod(shape))
        k = np.minimum(np.floor(u * (int(high) - int(low))).astype(np.int64), int(high) - int(low) - 1) + int(low)
        return int(k[0]) if shape is None else k.reshape(shape)

    def choice(self, options: Sequence, p: Sequence[float] | None = None):
        """One element of ``options``, with probabilities ``p`` (default equal); one word."""
        options = list(options)
        if not options:
            raise InvalidInputError("choice needs at least one option")
        weights = np.ones(len(options)) if p is None else np.asarray(p, dtype=np.float64)
        if weights.shape != (len(options),) or not np.all(np.isfinite(weights)) or np.any(weights < 0) \
                or weights.sum() <= 0:
            raise InvalidInputError(
                f"choice probabilities must be {len(options)} finite non-negative numbers with a positive sum; got {p!r}"
            )
        u = float(self._unit(1)[0])
        cdf = np.cumsum(weights) / weights.sum()
        idx = int(np.searchsorted(cdf, u, side="right"))
        return options[min(idx, len(options) - 1)]

    def sign(self) -> int:
        """+1 or -1 with equal probability (one word)."""
        return 1 if float(self._unit(1)[0]) < 0.5 else -1


def stream(seed: int, name: str) -> RandomStream:
    """Open the deterministic stream ``(seed, name)``; see :class:`RandomStream`."""
    return RandomStream(seed, name)
