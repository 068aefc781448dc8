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

Every coordinate is computed from IEEE basic operations only (:mod:`orbit_dataset.render.exact`:
no libm, no ``cv2.phase``, no BLAS product, no OpenCV float resize), so the maps have the
same bits on every CPU and dispatch level; the sampler rounds them once to 1/32 pixel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from orbit_dataset.conventions import equirect_pixels_per_radian
from orbit_dataset.render.exact import det_atan2, det_log2, det_log2_scalar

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


def _pinhole_rays(u: np.ndarray, v: np.ndarray, K: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit camera rays (x, y, z) float64 through pixels (u, v) (integer = pixel centre), basic ops only."""
    x = (np.asarray(u, np.float64) - float(K[0, 2])) / float(K[0, 0])
    y = (np.asarray(v, np.float64) - float(K[1, 2])) / float(K[1, 1])
    n = np.sqrt((x * x + y * y) + 1.0)
    return x / n, y / n, 1.0 / n


def _rotate(rays, R: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """R @ ray for each ray of the (x, y, z) arrays, as explicit multiply-adds (no BLAS, whose
    kernel, and so whose rounding, depends on the CPU)."""
    x, y, z = rays
    r = [[float(R[i, j]) for j in range(3)] for i in range(3)]
    return tuple((r[i][0] * x + r[i][1] * y) + r[i][2] * z for i in range(3))


def _axis_yaw(R: np.ndarray) -> tuple[float, float, float]:
    """(yaw, cos yaw, sin yaw) of the optical axis (R's third column) about the vertical, from basic ops."""
    s, c = float(R[0, 2]), float(R[2, 2])
    n = math.sqrt(s * s + c * c)  # sqrt is exactly rounded everywhere
    if n == 0.0:
        return 0.0, 1.0, 0.0
    return float(det_atan2(s, c)), c / n, s / n


def _lonlat_maps(rays, yaw, src_w: int, src_h: int):
    """Source coordinates of unit rig rays ((x, y, z) float64 arrays), x unwrapped about the
    longitude of ``yaw`` = (yaw, cos, sin) (:func:`_axis_yaw`).

    Returns (map_x, map_y, cos_lat), float64.
    """
    yaw_c, c, s = yaw
    x, y, z = rays
    cos_lat = np.sqrt(x * x + z * z)
    lon = det_atan2(c * x - s * z, s * x + c * z)
    lat = det_atan2(-y, cos_lat)
    map_x = lon * (src_w / (2.0 * math.pi)) + ((yaw_c / (2.0 * math.pi) + 0.5) * src_w - 0.5)
    map_y = lat * (-src_h / math.pi) + (0.5 * src_h - 0.5)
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
    def up(grid, key):
        dst = None if pool is None else pool.get(key, (height, width), np.float32)
        return _upsample_grid(grid, step, width, height, dst)

    # Clamping y on the grid is exact here: no pole is near the view.
    # Linear interpolation stays within the grid's range, so the grid bounds the map.
    map_x = _wrap_x(up(cx, "x"), src_width, float(cx.min()), float(cx.max()))
    maps = SampleMaps(map_x, up(np.clip(cy, 0, src_height - 1), "y"),
                      float(lod_grid.min()), float(lod_grid.max()), False, lambda: up(lod_grid, "lod"))
    maps.coarse = (step, cx, cy, lod_grid)
    return maps


def _axis_weights(step: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Left node and fraction of each of ``n`` output pixels along one axis, for nodes at padded
    coordinates (k + 0.5) step - 0.5 (one block of padding): pixel j sits at node coordinate
    (j + step + 0.5) / step - 0.5 (what ``cv2.resize(..., INTER_LINEAR)`` by ``step`` did)."""
    t = (np.arange(n, dtype=np.float64) + (step + 0.5)) / step - 0.5
    i0 = np.floor(t).astype(np.intp)
    return i0, (t - i0).astype(np.float32)


def _lerp_axis0(g: np.ndarray, step: int, n: int, out: np.ndarray) -> np.ndarray:
    """``out`` (n, ...) = ``g`` (nodes, ...) linearly interpolated along axis 0 at the pixels of
    :func:`_axis_weights`, as ``left + (right - left) * f`` (basic operations, fixed order).

    For an even ``step`` every whole cell has the same fractions (m + 0.5) / step, so the
    pixels of cells 1 .. n / step - 1 are one broadcast over (cells, step, ...) straight into
    ``out`` (contiguous along the last axis: fast); the two half cells at the edges and an odd
    step take the gather."""
    d = g[1:] - g[:-1]  # right - left of each cell, once per cell
    if step % 2 or n % step or n < 2 * step:
        i0, f = _axis_weights(step, n)
        f = f.reshape((-1,) + (1,) * (g.ndim - 1))
        np.multiply(d[i0], f, out=out)
        out += g[i0]
        return out
    f = ((np.arange(step) + 0.5) / step).astype(np.float32)
    cells, off = n // step, step // 2
    mid = out[step - off : cells * step - off]
    mid.shape = (cells - 1, step) + g.shape[1:]  # a view of out (raises rather than copy)
    fb = f.reshape((1, step) + (1,) * (g.ndim - 1))
    np.multiply(d[1:cells, None], fb, out=mid)
    mid += g[1:cells, None]
    for rows, k, fs in ((np.s_[: step - off], 0, f[off:]), (np.s_[cells * step - off :], cells, f[:off])):
        fs = fs.reshape((-1,) + (1,) * (g.ndim - 1))
        np.multiply(d[k], fs, out=out[rows])
        out[rows] += g[k]
    return out


def _upsample_grid(grid: np.ndarray, step: int, width: int, height: int, dst=None) -> np.ndarray:
    """Bilinear upsampling of a coarse node grid (one block of padding) to (height, width)
    float32, in NumPy basic operations with a fixed order (OpenCV's float resize rounds
    differently per SIMD level): along x on the coarse rows first (small), then along y into
    the output, ``left + (right - left) * f`` each time. No temporary of the output's size
    (page faults of fresh arrays cost more than the arithmetic)."""
    g = np.asarray(grid, dtype=np.float32)
    cols = _lerp_axis0(g.T, step, width, np.empty((width, g.shape[0]), np.float32)).T  # (ny, width)
    cols = np.ascontiguousarray(cols)
    out = np.empty((height, width), np.float32) if dst is None else dst
    return _lerp_axis0(cols, step, height, out)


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
    return _upsample(round(step / factor), (cx - 0.5) / 2.0, (cy - 0.5) / 2.0, lod_grid + det_log2_scalar(factor / 2),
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
                u, v = np.meshgrid(gx, gy)
                self._grids[step] = tuple(r.ravel() for r in _pinhole_rays(u, v, K)), u.shape
        self.pool = _Buffers()

    def _rho(self, cos_theta: np.ndarray, cos_lat: np.ndarray, src_w: int, src_h: int) -> np.ndarray:
        """Source pixels per output pixel (largest direction) for rays at angle theta off-axis.

        An output pixel spans at most ``cos(theta) / f`` radians of arc in any direction; along
        the parallel one radian is ``W / (2 pi cos(lat))`` source pixels, along the meridian
        ``H / pi`` (:func:`orbit_dataset.conventions.equirect_pixels_per_radian`): the footprint
        is the larger of the two. For W = 2H the parallel's is never smaller (cos(lat) <= 1),
        bit for bit ``(H / pi) (cos theta / f) / cos(lat)``.
        """
        per_lon, per_lat = equirect_pixels_per_radian(src_w, src_h)
        arc = cos_theta / self.K[0, 0]
        along = per_lon * arc / np.maximum(cos_lat, 1e-6)
        if src_w == 2 * src_h:  # square sampling: the parallel's footprint is the larger
            return along
        return np.maximum(along, per_lat * arc)

    def _pole_cells(self, R: np.ndarray, step: int, shape) -> list[tuple[int, int]]:
        """Coarse cells (row, col) next to a pole's image, which interpolation cannot represent."""
        cells = []
        for pole in ((0.0, -1.0, 0.0), (0.0, 1.0, 0.0)):
            p = [pole[1] * float(R[1, k]) for k in range(3)]  # R.T @ pole, exactly
            if p[2] <= 1e-9:
                continue
            u = self.K[0, 0] * p[0] / p[2] + self.K[0, 2]
            v = self.K[1, 1] * p[1] / p[2] + self.K[1, 2]
            j, i = math.floor(u / step + 0.5), math.floor(v / step + 0.5)
            if -2 <= j <= shape[1] + 1 and -2 <= i <= shape[0] + 1:
                cells.append((i, j))
        return cells

    def maps(self, R: np.ndarray, src_width: int, src_height: int) -> SampleMaps:
        yaw = _axis_yaw(R)  # longitude of the optical axis
        if not self._grids:
            return self._exact(R, yaw, src_width, src_height, None)
        steps = list(self._grids)
        for k, step in enumerate(steps):
            rays, shape = self._grids[step]
            x, y, cos_lat = _lonlat_maps(_rotate(rays, R), yaw, src_width, src_height)
            rho = self._rho(rays[2], cos_lat, src_width, src_height)
            cx, cy, crho = x.reshape(shape), y.reshape(shape), rho.reshape(shape)
            bad = _coarse_error(cx, cy) / np.maximum(_cells(crho, np.minimum), 1e-9) > self.tolerance
            poles = self._pole_cells(R, step, bad.shape)
            for i, j in poles:
                bad[max(i - 1, 0) : i + 2, max(j - 1, 0) : j + 2] = True
            # A coarser grid is kept only where it is accurate everywhere; otherwise the next,
            # finer one is tried, and the last one patches its inaccurate cells exactly.
            if not bad.any() or k == len(steps) - 1:
                break
        maps = _upsample(step, cx, cy, det_log2(crho), self.width, self.height, src_width, src_height, self.pool)
        if bad.any():
            # Cells where bilinear upsampling is not accurate enough (near a pole, or
            # across the longitude branch cut behind a pole): exact at each of their pixels.
            # Cell k covers pixels [(k - 0.5) step, (k + 0.5) step) of its axis.
            ci, cj = np.nonzero(bad)
            offsets = np.arange(step) - step // 2
            rows = np.clip(ci[:, None, None] * step + offsets[None, :, None], 0, self.height - 1)
            cols = np.clip(cj[:, None, None] * step + offsets[None, None, :], 0, self.width - 1)
            rows, cols = np.broadcast_arrays(rows, cols)
            self._exact(R, yaw, src_width, src_height, (rows.ravel(), cols.ravel()), maps)
        return maps

    def _exact(self, R, yaw, src_width, src_height, mask, maps: SampleMaps | None = None) -> SampleMaps:
        """Exact maps (float64 rounded to float32) at the pixels ``mask`` ((rows, cols) index arrays;
        all pixels if None), patched into ``maps``."""
        if mask is None:
            v, u = np.mgrid[0 : self.height, 0 : self.width]
        else:
            v, u = mask
        rays = _pinhole_rays(u, v, self.K)
        mx, my, cos_lat = _lonlat_maps(_rotate(rays, R), yaw, src_width, src_height)
        lod = det_log2(self._rho(rays[2], cos_lat, src_width, src_height)).astype(np.float32)
        mx, my = mx.astype(np.float32), np.clip(my, 0, src_height - 1).astype(np.float32)
        _wrap_x(mx, src_width)
        if maps is None:
            return SampleMaps(mx, my, float(lod.min()), float(lod.max()), True, lod, n_exact=mx.size)
        full_lod = maps.lod
        maps.map_x[mask], maps.map_y[mask], full_lod[mask] = mx, my, lod
        maps.lod_min, maps.lod_max = min(maps.lod_min, float(lod.min())), max(maps.lod_max, float(lod.max()))
        maps.coarse, maps.n_exact = None, int(mx.size)
        return maps
