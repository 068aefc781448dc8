"""Sampling maps of perspective views into an equirectangular source (see :mod:`orbit_dataset.render`).

For every output pixel, the source coordinate its ray hits and the log2 of its
footprint (source pixels per output pixel). Rays of a pinhole camera are linear
in the pixel, so the maps are smooth except near a pole: they are computed
exactly on a coarse grid and bilinearly upsampled; the upsampling error of
each cell is estimated from the grid's own second differences (its curvature:
:func:`_coarse_error`, no extra rays). The grids of :data:`COARSE_STEPS` are
tried coarse first; one is kept if every cell is within
:data:`MAP_TOLERANCE_PX` output pixels, and on the finest, the cells that are
not, or that touch a pole's image, are computed exactly at every pixel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from orbit_dataset.geometry.camera import pixel_grid, rays_from_pinhole_pixels

#: Largest error (in output pixels) allowed for coarse-grid sampling maps: below what
#: feature detectors resolve (~0.1 px) and close to cv2.remap's own 1/32-pixel weights.
MAP_TOLERANCE_PX = 0.05

#: Coarse-grid steps (output pixels) tried for the sampling maps, coarse first.
COARSE_STEPS = (8, 4)


@dataclass
class SampleMaps:
    """Where each output pixel samples the level-0 source.

    ``map_x``, ``map_y``: float32 (h, w) source pixel coordinates (x wrapped
    into [-0.5, W - 0.5), sampled with wrap-around; y clamped to [0, H - 1]);
    ``lod``: float32 (h, w) log2 of the source pixels per output pixel;
    ``exact``: whether every pixel was computed exactly; ``n_exact``: how many
    pixels were (those of coarse cells near a pole or not accurate enough).
    """

    map_x: np.ndarray
    map_y: np.ndarray
    lod_min: float
    lod_max: float
    exact: bool
    _lod: object = None  # array, or a function computing it on first use
    coarse: tuple | None = None  # (step, x, y, lod) on the coarse grid, when the maps came only from it
    n_exact: int = 0  # pixels computed exactly (near a pole or where the grid is too coarse)

    @property
    def lod(self) -> np.ndarray:
        if callable(self._lod):
            self._lod = self._lod()
        return self._lod


def _atan2(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    """atan2(y, x) in (-pi, pi], accurate to ~1e-7 rad (float64) / ~5e-7 rad (float32).

    numpy's arctan2 is unvectorised on many builds (~30 ns per element);
    ``cv2.phase`` is fast but only good to ~2e-4 rad, so one Newton step against
    its own (cos, sin) corrects it: theta = theta0 + (y c - x s) / (x c + y s).
    """
    theta = cv2.phase(x, y).reshape(x.shape)
    c, s = cv2.polarToCart(None, theta)
    c, s = c.reshape(x.shape), s.reshape(x.shape)
    theta += (y * c - x * s) / (x * c + y * s)
    theta[theta > np.pi] -= 2.0 * np.pi
    return theta


def _lonlat_maps(rays: np.ndarray, yaw_c: float, src_w: int, src_h: int):
    """Source coordinates of unit rig rays (..., 3), x unwrapped about longitude ``yaw_c``.

    Returns (map_x, map_y, cos_lat), same dtype as ``rays``.
    """
    c, s = math.cos(yaw_c), math.sin(yaw_c)
    x, y, z = rays[..., 0], rays[..., 1], rays[..., 2]
    cos_lat = cv2.magnitude(x, z).reshape(x.shape)
    lon = _atan2(c * x - s * z, s * x + c * z)
    lat = _atan2(-y, cos_lat)
    map_x = lon * (src_w / (2.0 * np.pi)) + (yaw_c / (2.0 * np.pi) + 0.5) * src_w - 0.5
    map_y = lat * (-src_h / np.pi) + (0.5 * src_h - 0.5)
    return map_x, map_y, cos_lat


def _wrap_x(map_x: np.ndarray, src_w: int, lo: float | None = None, hi: float | None = None) -> np.ndarray:
    """Bring unwrapped x into [-0.5, W - 0.5) in place, so remap rarely takes its border path.

    ``lo``/``hi`` bound the values when known (from the coarse grid): a view that
    does not reach the seam is left untouched.
    """
    lo = float(map_x.min()) if lo is None else lo
    hi = float(map_x.max()) if hi is None else hi
    if hi >= src_w - 0.5:
        np.subtract(map_x, src_w, out=map_x, where=map_x >= src_w - 0.5)
    if lo < -0.5:
        np.add(map_x, src_w, out=map_x, where=map_x < -0.5)
    return map_x


class _Buffers:
    """Arrays reused from frame to frame. A fresh multi-megabyte array per frame costs
    page faults (glibc hands large blocks back to the kernel) that exceed the work."""

    def __init__(self):
        self._arrays: dict = {}

    def get(self, key, shape, dtype) -> np.ndarray:
        a = self._arrays.get(key)
        if a is None or a.shape != tuple(shape) or a.dtype != dtype:
            a = self._arrays[key] = np.empty(shape, dtype)
        return a


def _upsample(step, cx, cy, lod_grid, width, height, src_width, src_height,
              pool: _Buffers | None = None) -> SampleMaps:
    """Maps at every pixel from the coarse grid (samples every ``step`` px, one block of padding).

    With ``pool`` the maps live in its reused buffers (valid until the next call).
    """
    size = (cx.shape[1] * step, cx.shape[0] * step)
    crop = np.s_[step : step + height, step : step + width]

    def up(grid, key):  # a row-strided view: cv2 reads it without a copy
        dst = None if pool is None else pool.get(key, (size[1], size[0]), np.float32)
        return cv2.resize(grid.astype(np.float32), size, dst=dst, interpolation=cv2.INTER_LINEAR)[crop]

    # Clamping y on the grid is exact here: no pole is near the view.
    # Linear interpolation stays within the grid's range, so the grid bounds the map.
    map_x = _wrap_x(up(cx, "x"), src_width, float(cx.min()), float(cx.max()))
    maps = SampleMaps(map_x, up(np.clip(cy, 0, src_height - 1), "y"),
                      float(lod_grid.min()), float(lod_grid.max()), False, lambda: up(lod_grid, "lod"))
    maps.coarse = (step, cx, cy, lod_grid)
    return maps


def chroma_maps(maps: SampleMaps, width: int, height: int, src_width: int, src_height: int, factor: int = 2,
                pool: _Buffers | None = None):
    """Maps of a 4:2:0 chroma view derived from luma maps' coarse grid, or None.

    Chroma pixel j sits at luma coordinate 2j + 0.5 (output and source alike). The
    chroma view at 1/``factor`` of the luma grid's resolution (2: the same
    supersampling; 4: luma supersampled 2x, chroma not) then has its coarse grid
    at step s / factor on exactly the luma grid's points, with source coordinates
    (luma - 0.5) / 2: the same interpolation, no new trigonometry.
    """
    if maps.coarse is None or abs(maps.coarse[0] / factor - round(maps.coarse[0] / factor)) > 1e-9:
        return None
    step, cx, cy, lod_grid = maps.coarse
    return _upsample(round(step / factor), (cx - 0.5) / 2.0, (cy - 0.5) / 2.0, lod_grid + math.log2(factor / 2),
                     width, height, src_width, src_height, pool)


def _second_differences(a: np.ndarray, axis: int) -> np.ndarray:
    """a[i - 1] - 2 a[i] + a[i + 1] along ``axis`` at every node (the outermost nodes repeat their neighbour's)."""
    d = np.diff(a, 2, axis=axis)
    return np.concatenate([d.take([0], axis), d, d.take([-1], axis)], axis=axis)


def _cells(a: np.ndarray, op) -> np.ndarray:
    """``op`` (np.maximum, np.minimum) over the 4 corners of every cell of a node grid."""
    return op(op(a[:-1, :-1], a[1:, :-1]), op(a[:-1, 1:], a[1:, 1:]))


def _coarse_error(cx: np.ndarray, cy: np.ndarray) -> np.ndarray:
    """Estimated error (source pixels) of bilinear interpolation in each coarse cell.

    Bilinear interpolation is exact for 1, x, y and xy; what is left is the
    curvature: at a horizontal edge's midpoint the error is h^2 f_xx / 8, at a
    vertical one h^2 f_yy / 8, at the centre h^2 (f_xx + f_yy) / 8, and h^2 f_xx
    is the grid's own second difference. Each cell takes the largest of the three
    at its 4 corners (both coordinates together). The error is thus found without
    evaluating more rays; a map that is not smooth at the grid's scale (a jump
    across the longitude branch cut behind a pole) shows as a huge difference.
    """
    cx, cy = cx.astype(np.float32), cy.astype(np.float32)  # float32 is ample for an error estimate
    xx, yy, xv, yv = (_second_differences(a, axis) for axis in (1, 0) for a in (cx, cy))
    horizontal = xx * xx + yy * yy
    vertical = xv * xv + yv * yv
    xx += xv
    yy += yv
    centre = xx * xx + yy * yy
    np.maximum(horizontal, vertical, out=horizontal)
    np.maximum(horizontal, centre, out=horizontal)  # squared norms: one square root per cell, not three per node
    return np.sqrt(_cells(horizontal, np.maximum)) * np.float32(1.0 / 8.0)


class MapSampler:
    """Sampling maps for one camera (K, width, height), with reused buffers."""

    def __init__(self, K: np.ndarray, width: int, height: int, tolerance: float = MAP_TOLERANCE_PX,
                 steps: tuple[int, ...] = COARSE_STEPS):
        self.K, self.width, self.height, self.tolerance = K, width, height, tolerance
        self._grids = {}
        for step in steps:
            if width % step == 0 and height % step == 0:
                # Coarse samples at the centres of step x step blocks, one block of padding
                # around the image, so that cv2.resize(x step) lands exactly on pixel centres.
                gx = (np.arange(-1, width // step + 1) + 0.5) * step - 0.5
                gy = (np.arange(-1, height // step + 1) + 0.5) * step - 0.5
                corners = np.stack(np.meshgrid(gx, gy), axis=-1)
                self._grids[step] = rays_from_pinhole_pixels(corners, K).reshape(-1, 3), corners.shape[:2]
        self._full_rays = None
        self.pool = _Buffers()

    def _rho(self, cos_theta: np.ndarray, cos_lat: np.ndarray, src_h: int) -> np.ndarray:
        """Source pixels per output pixel (largest direction) for rays at angle theta off-axis."""
        return (src_h / np.pi) * (cos_theta / self.K[0, 0]) / np.maximum(cos_lat, 1e-6)

    def _pole_cells(self, R: np.ndarray, step: int, shape) -> list[tuple[int, int]]:
        """Coarse cells (row, col) next to a pole's image, which interpolation cannot represent."""
        cells = []
        for pole in ((0.0, -1.0, 0.0), (0.0, 1.0, 0.0)):
            p = R.T @ np.asarray(pole)
            if p[2] <= 1e-9:
                continue
            u = self.K[0, 0] * p[0] / p[2] + self.K[0, 2]
            v = self.K[1, 1] * p[1] / p[2] + self.K[1, 2]
            j, i = math.floor(u / step + 0.5), math.floor(v / step + 0.5)
            if -2 <= j <= shape[1] + 1 and -2 <= i <= shape[0] + 1:
                cells.append((i, j))
        return cells

    def maps(self, R: np.ndarray, src_width: int, src_height: int) -> SampleMaps:
        yaw_c = math.atan2(R[0, 2], R[2, 2])  # longitude of the optical axis
        if not self._grids:
            return self._exact(R, yaw_c, src_width, src_height, None)
        steps = list(self._grids)
        for k, step in enumerate(steps):
            rays, shape = self._grids[step]
            x, y, cos_lat = _lonlat_maps(rays @ R.T, yaw_c, src_width, src_height)
            rho = self._rho(rays[:, 2], cos_lat, src_height)
            cx, cy, crho = x.reshape(shape), y.reshape(shape), rho.reshape(shape)
            bad = _coarse_error(cx, cy) / np.maximum(_cells(crho, np.minimum), 1e-9) > self.tolerance
            poles = self._pole_cells(R, step, bad.shape)
            for i, j in poles:
                bad[max(i - 1, 0) : i + 2, max(j - 1, 0) : j + 2] = True
            # A coarser grid is kept only where it is accurate everywhere; otherwise the next,
            # finer one is tried, and the last one patches its inaccurate cells exactly.
            if not bad.any() or k == len(steps) - 1:
                break
        maps = _upsample(step, cx, cy, np.log2(crho), self.width, self.height, src_width, src_height, self.pool)
        if bad.any():
            # Cells where bilinear upsampling is not accurate enough (near a pole, or
            # across the longitude branch cut behind a pole): exact at each of their pixels.
            # Cell k covers pixels [(k - 0.5) step, (k + 0.5) step) of its axis.
            ci, cj = np.nonzero(bad)
            offsets = np.arange(step) - step // 2
            rows = np.clip(ci[:, None, None] * step + offsets[None, :, None], 0, self.height - 1)
            cols = np.clip(cj[:, None, None] * step + offsets[None, None, :], 0, self.width - 1)
            rows, cols = np.broadcast_arrays(rows, cols)
            self._exact(R, yaw_c, src_width, src_height, (rows.ravel(), cols.ravel()), maps)
        return maps

    def _exact(self, R, yaw_c, src_width, src_height, mask, maps: SampleMaps | None = None) -> SampleMaps:
        """Exact float32 maps at the pixels ``mask`` ((rows, cols) index arrays; all pixels if
        None), patched into ``maps``."""
        if self._full_rays is None:
            self._full_rays = rays_from_pinhole_pixels(pixel_grid(self.width, self.height), self.K).astype(np.float32)
        rays = self._full_rays if mask is None else self._full_rays[mask]
        mx, my, cos_lat = _lonlat_maps(rays @ R.T.astype(np.float32), yaw_c, src_width, src_height)
        lod = np.log2(self._rho(rays[..., 2], cos_lat, src_height)).astype(np.float32)
        np.clip(my, 0, src_height - 1, out=my)
        _wrap_x(mx, src_width)
        if maps is None:
            return SampleMaps(mx, my, float(lod.min()), float(lod.max()), True, lod, n_exact=mx.size)
        full_lod = maps.lod
        maps.map_x[mask], maps.map_y[mask], full_lod[mask] = mx, my, lod
        maps.lod_min, maps.lod_max = min(maps.lod_min, float(lod.min())), max(maps.lod_max, float(lod.max()))
        maps.coarse, maps.n_exact = None, int(mx.size)
        return maps
