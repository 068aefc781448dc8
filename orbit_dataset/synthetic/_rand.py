"""Named random streams of the synthetic world, on top of :mod:`orbit_dataset.rng`.

Every random choice of a synthetic world (layout, textures, trajectory wobble,
sensor noise) draws from its own stream ``(seed, "synthetic/<name>")`` of the
package's platform-independent generator, so adding a component never shifts
the numbers of another, and the same seed gives the same world on any
platform and NumPy release.
"""

from __future__ import annotations

import numpy as np

from ..rng import RandomStream


class Stream(RandomStream):
    """:class:`orbit_dataset.rng.RandomStream` ``(seed, "synthetic/" + name)`` with two extras."""

    def __init__(self, seed: int, name: str):
        super().__init__(seed, f"synthetic/{name}")

    def signs(self, size: int) -> np.ndarray:
        """(size,) float64 array of +1.0 / -1.0 with equal odds (one word each)."""
        return np.where(self.uniform(0.0, 1.0, int(size)) < 0.5, 1.0, -1.0)

    def bytes_u8(self, n: int) -> np.ndarray:
        """(n,) uniform uint8 values (the little-endian bytes of the raw words)."""
        words = self.raw((int(n) + 7) // 8).astype("<u8", copy=False)
        return words.view(np.uint8)[: int(n)]
