"""Named random streams of the synthetic world, on top of :mod:`orbit_dataset.rng`.

Every random choice of a synthetic world (layout, textures, trajectory wobble,
sensor noise) draws from its own stream ``(seed, "synthetic/<name>")`` of the
package's platform-independent generator, so adding a component never shifts
the numbers of another, and the same seed gives the same world on any
platform and NumPy release.
"""

from __future__ import annotations

import math

import numpy as np

from orbit_dataset.rng import RandomStream

_TWO_POW_M53 = 2.0**-53


class Stream(RandomStream):
    """:class:`orbit_dataset.rng.RandomStream` ``(seed, "synthetic/" + name)`` with two extras."""

    _BLOCK = 4096

    def __init__(self, seed: int, name: str):
        super().__init__(seed, f"synthetic/{name}")
        self._buf = np.zeros(0, np.uint64)
        self._pos = 0

    def raw(self, n: int) -> np.ndarray:
        """The next ``n`` raw words, exactly as :meth:`RandomStream.raw` would give them, read ahead
        in blocks (thousands of scalar draws stay cheap)."""
        n = int(n)
        left = self._buf.shape[0] - self._pos
        if n > left:
            fresh = super().raw(max(n - left, self._BLOCK))
            self._buf = np.concatenate([self._buf[self._pos :], fresh])
            self._pos = 0
        out = self._buf[self._pos : self._pos + n]
        self._pos += n
        return out

    def uniform(self, low: float = 0.0, high: float = 1.0, size=None):
        """As :meth:`RandomStream.uniform` (same numbers); scalars skip NumPy for speed."""
        if size is not None:
            return super().uniform(low, high, size)
        low, high = float(low), float(high)
        return low + (high - low) * ((int(self.raw(1)[0]) >> 11) * _TWO_POW_M53)

    def integers(self, low: int, high: int, size=None):
        """As :meth:`RandomStream.integers` (same numbers); scalars skip NumPy for speed."""
        if size is not None:
            return super().integers(low, high, size)
        span = int(high) - int(low)
        u = (int(self.raw(1)[0]) >> 11) * _TWO_POW_M53
        return min(math.floor(u * span), span - 1) + int(low)

    def signs(self, size: int) -> np.ndarray:
        """(size,) float64 array of +1.0 / -1.0 with equal odds (one word each)."""
        return np.where(self.uniform(0.0, 1.0, int(size)) < 0.5, 1.0, -1.0)

    def bytes_u8(self, n: int) -> np.ndarray:
        """(n,) uniform uint8 values (the little-endian bytes of the raw words)."""
        words = self.raw((int(n) + 7) // 8).astype("<u8", copy=False)
        return words.view(np.uint8)[: int(n)]
