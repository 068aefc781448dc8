"""One equirectangular source frame and its Gaussian mip chain, shared by every clip's renderer.

Conventions (declared in :mod:`orbit_dataset.conventions`): any W x H (2:1, the sphere
stretched to 16:9, odd sizes), pixel (u, v) -> lon = 2 pi ((u + 0.5) / W - 0.5),
lat = pi (0.5 - (v + 0.5) / H). Mip level k is
``cv2.pyrDown`` applied k times with horizontal wrap-around (columns 0 and W - 1
are neighbours); level pixel j sits at level-0 coordinate 2**k * j.
"""

from __future__ import annotations

import cv2
import numpy as np

from orbit_dataset.errors import InvalidInputError

#: Smallest mip level width; coarser levels are not built.
MIN_LEVEL_WIDTH = 16


class EquirectSource:
    """One equirectangular frame with its lazily built mip chain.

    Build it once per decoded source frame and pass it to every clip's renderer:
    the mip levels are computed on first use and shared.

    Args:
        image: uint8 (H, W) single plane or (H, W, C) image of the whole sphere, any W x H with
            W, H >= 2 (longitude spans the width, latitude the height, whatever their ratio).
    """

    def __init__(self, image: np.ndarray):
        img = np.asarray(image)
        if img.dtype != np.uint8:
            raise InvalidInputError(f"equirectangular image must be uint8; got {img.dtype}")
        if img.ndim not in (2, 3) or (img.ndim == 3 and img.shape[2] not in (1, 3, 4)):
            raise InvalidInputError(f"equirectangular image must be (H, W) or (H, W, 3); got shape {img.shape}")
        h, w = img.shape[:2]
        if w < 2 or h < 2:
            raise InvalidInputError(
                f"equirectangular image must be at least 2x2 pixels; got {w}x{h}. A cubemap or "
                "equi-angular cubemap (EAC) layout must be converted to equirectangular first"
            )
        self._levels = [np.ascontiguousarray(img)]
        self._valid: list[tuple[int, int]] = [(0, h)]  # rows of each level computed so far
        self._rgba: dict[int, np.ndarray] = {}

    @property
    def width(self) -> int:
        return self._levels[0].shape[1]

    @property
    def height(self) -> int:
        return self._levels[0].shape[0]

    @property
    def max_level(self) -> int:
        """Index of the coarsest level that can be built."""
        w, level = self.width, 0
        while w % 2 == 0 and w // 2 >= MIN_LEVEL_WIDTH and self.height % (2 ** (level + 1)) == 0:
            w //= 2
            level += 1
        return level

    def level(self, index: int, rows: tuple[int, int] | None = None) -> np.ndarray:
        """Mip level ``index`` (0 = the frame itself), W / 2**index wide.

        Level pixel j sits at level-0 coordinate 2**index * j (``cv2.pyrDown``
        keeps even samples), so level coordinates are level-0 coordinates / 2**index.

        ``rows`` (r0, r1): only rows r0 <= r < r1 of the level need to be valid (the
        others may not be computed yet); default all. A view reads a band of rows, and
        pyrDown of a whole 4K frame costs more than the view: rows are computed as they
        are first asked for, with the same values as a pyrDown of the whole frame.
        """
        if not 0 <= index <= self.max_level:
            raise InvalidInputError(f"mip level must be in [0, {self.max_level}]; got {index}")
        h = self.height >> index
        r0, r1 = (0, h) if rows is None else (max(0, int(rows[0])), min(h, int(rows[1])))
        if r1 > r0:
            self._ensure(index, r0, r1)
        return self._levels[index]

    def _ensure(self, index: int, r0: int, r1: int) -> None:
        """Compute rows [r0, r1) of level ``index`` (>= 1) that are not yet (the valid rows stay
        one interval: the gap to the new ones is filled too)."""
        if index == 0:
            return
        if len(self._levels) <= index:
            self._ensure(index - 1, 0, 0)  # allocates the finer levels first, computes nothing
            prev = self._levels[index - 1]
            self._levels.append(np.empty((prev.shape[0] // 2, prev.shape[1] // 2) + prev.shape[2:], prev.dtype))
            self._valid.append((0, 0))
        if r1 <= r0:
            return
        a, b = self._valid[index]
        if a < b and a <= r0 and r1 <= b:
            return
        lo, hi = (r0, r1) if a >= b else (min(r0, a), max(r1, b))
        missing = [(lo, hi)] if a >= b else [(lo, a), (b, hi)]
        out, h_prev = self._levels[index], self._levels[index - 1].shape[0]
        for p0, p1 in missing:
            if p1 <= p0:
                continue
            # Output row k of pyrDown reads input rows 2k - 2 .. 2k + 2: two spare output rows on
            # each side keep the slice's own borders (reflected) out of the rows kept; at the
            # frame's top and bottom the slice ends where the frame does, as in a whole pyrDown.
            s0, s1 = max(0, 2 * p0 - 4), min(h_prev, 2 * p1 + 4)
            self._ensure(index - 1, s0, s1)
            down = _pyr_down_wrapped(self._levels[index - 1][s0:s1])
            out[p0:p1] = down[p0 - s0 // 2 : p1 - s0 // 2]
        self._valid[index] = (lo, hi)


    def rgba(self, index: int) -> np.ndarray:
        """Level ``index`` of a 3-channel source with a fourth (zero) channel, built on first use.

        OpenCV remaps 4-channel images about 20 % faster than 3-channel ones (with
        the same values in the first three), which pays off for supersampled views.
        """
        if index not in self._rgba:
            self._rgba[index] = cv2.cvtColor(self.level(index), cv2.COLOR_RGB2RGBA)
        return self._rgba[index]


def _pyr_down_wrapped(prev: np.ndarray) -> np.ndarray:
    """``cv2.pyrDown`` with horizontal wrap-around (columns 0 and W - 1 are neighbours).

    Equal to pyrDown of the image wrap-padded by 2 columns, without copying the
    frame: only the first and last output columns read across the seam, so they
    are recomputed from a 16-column strip (the last 8 columns, then the first 8).
    """
    w = prev.shape[1]
    down = cv2.pyrDown(prev)
    if w >= 16:
        strip = cv2.pyrDown(np.concatenate([prev[:, w - 8 :], prev[:, :8]], axis=1))
        down[:, 0], down[:, -1] = strip[:, 4], strip[:, 3]
        return down
    padded = cv2.copyMakeBorder(prev, 0, 0, 2, 2, cv2.BORDER_WRAP)
    return np.ascontiguousarray(cv2.pyrDown(padded)[:, 1 : 1 + w // 2])
