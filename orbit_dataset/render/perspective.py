"""Equirectangular -> perspective re-projection (the pixels of every ORBIT clip).

Conventions (declared in :mod:`orbit_dataset.conventions`):
    * the output camera has intrinsics K (pixel centres at integer coordinates)
      and orientation ``rig_from_view`` inside the 360 rig (x right, y down, z forward);
    * the source is an equirectangular image of the whole sphere, any W x H (2:1, stretched
      to 16:9, odd sizes), pixel (u, v) -> lon = 2 pi ((u + 0.5) / W - 0.5),
      lat = pi (0.5 - (v + 0.5) / H).

How a view is rendered
----------------------
1. *Sampling maps*: for every output pixel, the source coordinate its ray hits.
   Rays of a pinhole camera are linear in the pixel, so the maps are smooth
   except near a pole. They are computed exactly (float64) on a coarse grid
   every 8 output pixels and bilinearly upsampled; the upsampling error of each
   cell is estimated from the grid's second differences
   (:mod:`orbit_dataset.render.maps`). If any cell exceeds :data:`MAP_TOLERANCE_PX`
   output pixels, a grid every 4 output pixels is tried, and its cells that still
   exceed it, or that touch a pole's image, are computed exactly at every pixel.
2. *Seam*: longitude is unwrapped relative to the view's own optical axis, and
   ``cv2.remap`` samples with ``BORDER_WRAP``, so a view across lon = +-180 deg
   reads the left and right image edges as neighbours (no black or duplicated
   column). The vertical coordinate is clamped to the first/last row centre
   (at the poles every pixel of a row is the same point up to half a row).
3. *Anti-aliasing*: when a view minifies the source (a 120 deg view at 640 px
   reads about 3.3 source pixels per output pixel at its centre, 7-15 near a
   pole) plain bilinear sampling aliases. The view is rendered supersampled,
   1.5x per axis when its centre footprint, at the steepest latitude the clip looks
   at, is at most :data:`LIGHT_SUPERSAMPLE_MAX_RHO` source pixels, else 2x (the
   factor is fixed per clip), and filtered down (a 2 x 2 box at 2x, a centred
   two-tap filter at 1.5x: :func:`_shrink`). Each supersample picks its level of a
   Gaussian mip chain (``cv2.pyrDown`` with horizontal wrap, built lazily once per
   source frame, only in the rows views read, and shared by every clip) from its
   own footprint ``rho = max((W / 2 pi) / cos(lat), H / pi) (cos theta / f)`` (source pixels
   per sample: the larger of the two axes' sampling; ``(H / pi) (cos theta / f) / cos(lat)``
   for 2:1), and blends the two nearest levels (trilinear mip-mapping), each level
   alone within :data:`LOD_PURE` of it ("brilinear": a footprint that barely
   crosses a level boundary needs one level). Each level is sampled only inside
   the rectangles (bands of rows) where its blend weight is non-zero. Magnified
   views (rho <= 1) use level 0 only: bilinear, as sharp as the source. Chroma
   (:class:`YUV420Projector`) is mip-mapped at its own size.
4. Determinism across machines: the maps come from IEEE basic operations only
   (:mod:`orbit_dataset.render.exact`), are rounded once per mip level to 1/32 pixel into
   OpenCV's fixed-point maps and sampled by ``cv2.remap``'s integer bilinear path; the mip
   chain is integer ``pyrDown``, the shrink integer area / ``INTER_LINEAR_EXACT`` resizing, and
   the blend of two levels an integer lerp. The same inputs give the same bytes whatever
   SIMD level OpenCV and NumPy dispatch to (docs/renderer.md, "Bytes independent of the CPU").
"""

from __future__ import annotations

import math
import numbers

import cv2
import numpy as np

from orbit_dataset.errors import InvalidInputError
from orbit_dataset.geometry.camera import (
    check_intrinsics,
    intrinsics_from_hfov,
    lonlat_from_rays,
    scale_intrinsics,
)
from orbit_dataset.geometry.rotations import check_rotation
from orbit_dataset.render.exact import (
    blend_u8,
    blend_weights,
    det_log2_scalar,
    fixed_maps,
    remap_fixed,
    shrink_float,
)
from orbit_dataset.render.maps import COARSE_STEPS, MAP_TOLERANCE_PX, MapSampler, SampleMaps, chroma_maps
from orbit_dataset.render.source import EquirectSource

#: Level-of-detail bias: level = log2(rho) - LOD_BIAS, rho in source pixels per
#: (super)sample. Chosen so that 120 deg views of noise, zone-plate and photo
#: panoramas match a 4x4-supersampled reference best (42-51 dB; see
#: benchmarks/render.py); it also keeps most views on one mip level.
LOD_BIAS = 1.0

#: Fraction of each mip level's lod range, on either side of the level, where it is used
#: alone (0 = plain trilinear). Between two levels the blend then runs over the middle
#: ``1 - 2 * LOD_PURE`` of the range instead of all of it ("brilinear" filtering): a view
#: whose footprint barely crosses a level boundary needs one level, not two.
LOD_PURE = 0.25

#: Supersampling factor per axis of anti-aliased rendering (the most it uses).
SUPERSAMPLE = 2

#: The lighter factor, used when the footprint at the view centre is at most
#: :data:`LIGHT_SUPERSAMPLE_MAX_RHO` source pixels per output pixel, counted at the
#: steepest latitude the clip's optical axis reaches: ``rho = (H / pi) / f / cos(lat)``
#: (e.g. 90 deg HFOV at 640 px from a 3840-wide source looking up to 35 deg, 75 deg up to
#: 51 deg, 60 deg up to 62 deg). It costs 2.25 instead of 4 samples per output pixel. On the
#: worst-case pattern of benchmarks/render.py (blurred noise) 1.5x scores 38.5-46 dB against
#: a 4x4-supersampled reference within that rule and 2x 41-51 dB; past it 1.5x falls below
#: the 38 dB goal (37.9 dB at 90 deg looking 45 deg up, 35.8 at 60 deg up), so such clips
#: take 2x (tests/test_render.py checks both sides).
LIGHT_SUPERSAMPLE = 1.5
LIGHT_SUPERSAMPLE_MAX_RHO = 2.35

class _Sampler(MapSampler):
    """Sampling maps and mip-mapped sampling for one camera (K, width, height)."""

    def sample(self, src: "EquirectSource", maps: SampleMaps, bias: float | None = None, shrink: int = 1) -> np.ndarray:
        """Sample ``src`` at ``maps``.

        ``bias`` None: bilinear from level 0. Otherwise trilinear mip-mapping at
        level ``lod - bias``: each needed level is sampled bilinearly, filtered
        down by ``shrink`` (the supersampling factor), and the levels are blended
        with weights filtered the same way. The filter is linear, so this
        equals blending first and shrinking after, up to the variation of the
        smooth weights inside one ``shrink`` x ``shrink`` block, at a quarter of the cost.
        """
        return self.sample_many([src], maps, bias, shrink)[0]

    def sample_many(self, srcs, maps: SampleMaps, bias: float | None = None, shrink: int = 1) -> list[np.ndarray]:
        """:meth:`sample` of several same-size sources (e.g. the U and V planes) at the same
        maps: the levels, rectangles and blend weights are worked out once."""
        if bias is None:
            return [_sample(src.level(0), maps.map_x, maps.map_y, 0) for src in srcs]
        top = float(srcs[0].max_level)
        lo = int(math.floor(_narrow(min(max(maps.lod_min - bias, 0.0), top))))
        hi = int(math.ceil(_narrow(min(max(maps.lod_max - bias, 0.0), top))))
        h, w = _shrunk(maps.map_x.shape, shrink)
        whole = [(0, h, 0, w)]
        if hi == lo:  # one level everywhere: fresh arrays, they are what the caller gets
            return [self._level_image(src, maps, lo, shrink, whole, None) for src in srcs]
        lod = np.clip(maps.lod - np.float32(bias), 0.0, top)
        small_lod = _narrow(lod if shrink == 1 else shrink_float(lod, shrink))
        # The grid's bounds include its padding outside the view: the pixels' own are tighter
        # (a level no pixel needs is not built).
        lo, hi = int(math.floor(float(small_lod.min()))), int(math.ceil(float(small_lod.max())))
        if hi == lo:
            return [self._level_image(src, maps, lo, shrink, whole, None) for src in srcs]
        outs: list = [None] * len(srcs)
        for level in range(lo, hi + 1):
            # Sequential lerp: a pixel at lod = level - 1 + f ends as (1 - f) L[level-1] + f L[level].
            # L[level] reaches the result only where level - 1 < lod < level + 1 (the integer
            # blend gives a weight-0 term exactly nothing): it is sampled in those rectangles only.
            need = None
            if level > lo:
                need = small_lod > np.float32(level - 1)
            if level < hi:
                below = small_lod < np.float32(level + 1)
                need = below if need is None else need & below
            rects = _rectangles(need, h, w, _alignment(shrink))
            if level > lo:
                wt = blend_weights(np.clip(small_lod - np.float32(level - 1), 0.0, 1.0))
            for k, src in enumerate(srcs):
                image = self._level_image(src, maps, level, shrink, rects, f"level{level - lo}:{k}")
                outs[k] = image if level == lo else blend_u8(outs[k], image, wt)
        return outs

    def _level_image(self, src: "EquirectSource", maps: SampleMaps, level: int, shrink: int, rects, key):
        """Mip level ``level`` sampled at ``maps`` and filtered down by ``shrink``, inside the
        output rectangles ``rects`` ((r0, r1, c0, c1)); elsewhere the pixels are left as they are
        (in the reused buffer ``key``; a fresh array when ``key`` is None)."""
        img = src.level(level, _source_rows(maps.map_y, rects, shrink, level) if level else None)
        h, w = _shrunk(maps.map_x.shape, shrink)
        shape = (h, w) + img.shape[2:]
        out = np.empty(shape, img.dtype) if key is None else self.pool.get(key, shape, img.dtype)
        for r0, r1, c0, c1 in rects:
            block = np.s_[round(r0 * shrink) : round(r1 * shrink), round(c0 * shrink) : round(c1 * shrink)]
            if shrink == 1:
                _sample(img, maps.map_x[block], maps.map_y[block], level, out[r0:r1, c0:c1], self.pool)
                continue
            mx, my = maps.map_x[block], maps.map_y[block]
            if img.ndim == 3 and img.shape[2] == 3:  # 4 channels remap faster; the 4th is dropped
                big = _sample(src.rgba(level), mx, my, level, self.pool.get("big4", mx.shape + (4,), img.dtype),
                              self.pool)
                out[r0:r1, c0:c1] = _shrink(big, shrink)[..., :3]
            else:
                big = _sample(img, mx, my, level, self.pool.get("big", mx.shape + img.shape[2:], img.dtype), self.pool)
                _shrink(big, shrink, out[r0:r1, c0:c1])
        return out


def _narrow(lod):
    """The level-of-detail with each level used alone within :data:`LOD_PURE` of it (continuous,
    non-decreasing; integers stay integers). Works on floats and float32 arrays."""
    if not LOD_PURE:
        return lod
    if isinstance(lod, float):
        k = math.floor(lod)
        return k + min(max((lod - k - LOD_PURE) / (1.0 - 2.0 * LOD_PURE), 0.0), 1.0)
    k = np.floor(lod)
    f = lod - k
    f -= np.float32(LOD_PURE)
    f *= np.float32(1.0 / (1.0 - 2.0 * LOD_PURE))
    np.clip(f, 0.0, 1.0, out=f)
    f += k
    return f


#: Rows per band when a mip level is sampled only where it is needed.
BAND_ROWS = 64


def _source_rows(map_y: np.ndarray, rects, shrink, level: int) -> tuple[int, int]:
    """Rows (r0, r1) of mip level ``level`` that bilinear sampling at ``map_y`` (level-0
    coordinates) reads inside the output rectangles ``rects``."""
    lo, hi = math.inf, -math.inf
    for r0, r1, c0, c1 in rects:
        block = map_y[round(r0 * shrink) : round(r1 * shrink), round(c0 * shrink) : round(c1 * shrink)]
        if block.size:
            bmin, bmax, _, _ = cv2.minMaxLoc(block)
            lo, hi = min(lo, bmin), max(hi, bmax)
    if lo > hi:
        return 0, 0
    scale = 1.0 / (1 << level)
    return int(math.floor(lo * scale)), int(math.floor(hi * scale)) + 2


def _shrink(img: np.ndarray, shrink, dst: np.ndarray | None = None) -> np.ndarray:
    """``img`` filtered down by the supersampling factor ``shrink``, into ``dst`` when given.

    2: the 2 x 2 box (``cv2.resize(..., INTER_AREA)``: integer (a + b + c + d + 2) >> 2 for uint8).
    1.5: ``cv2.resize(..., INTER_LINEAR_EXACT)`` (OpenCV's bit-exact fixed-point path), which
    weights supersamples 3k, 3k + 1, 3k + 2 as (3/4, 1/4) and (1/4, 3/4) per axis: a two-tap
    filter centred on each output pixel.
    A box of 1.5 supersamples (2/3, 1/3) is off-centre by 1/12 of one: against the
    4x4-supersampled reference it scored 0.3-2.5 dB lower on the pannellum photo and
    0.4-2.8 dB lower on blurred noise at 60-75 deg HFOV, about the same (-0.2 to +0.4 dB)
    on blurred noise at 90 deg (OpenCV's area resize is also 25x slower at 1.5).
    Samples 3k..3k+2 are read for outputs 2k, 2k + 1 only, so a block that starts and
    ends on a multiple of 3 gives the same pixels alone as inside the whole image.
    """
    h, w = _shrunk(img.shape, shrink)
    flag = cv2.INTER_AREA if float(shrink).is_integer() else cv2.INTER_LINEAR_EXACT
    out = cv2.resize(img, (w, h), dst=dst, interpolation=flag)
    return out if dst is None else _into(out, dst)


def _shrunk(shape, shrink) -> tuple[int, int]:
    """(h, w) of an image of ``shape`` (h, w, ...) filtered down by ``shrink``."""
    return round(shape[0] / shrink), round(shape[1] / shrink)


def _alignment(shrink) -> int:
    """1 for an integer factor, else 2 (1.5x): rectangle bounds that are multiples of it
    fall on whole supersampled pixels."""
    return 1 if float(shrink).is_integer() else 2


def _rectangles(mask: np.ndarray | None, h: int, w: int, align: int = 1) -> list[tuple[int, int, int, int]]:
    """Rectangles (r0, r1, c0, c1) covering the True pixels of the (h, w) ``mask`` (None:
    all of it), one per band of :data:`BAND_ROWS` rows, tight around the band's pixels up to
    bounds that are multiples of ``align`` (h and w are)."""
    if mask is None:
        return [(0, h, 0, w)]
    rects = []
    for r in range(0, h, BAND_ROWS):
        band = mask[r : r + BAND_ROWS]
        cols = np.flatnonzero(band.any(axis=0))
        if cols.size == 0:
            continue
        rows = np.flatnonzero(band[:, cols[0] : cols[-1] + 1].any(axis=1))
        r0, r1 = r + int(rows[0]), r + int(rows[-1]) + 1
        c0, c1 = int(cols[0]), int(cols[-1]) + 1
        rects.append((r0 - r0 % align, min(h, -(-r1 // align) * align),
                      c0 - c0 % align, min(w, -(-c1 // align) * align)))
    return rects


class Projector:
    """Renders perspective views with fixed intrinsics from equirectangular frames.

    Args:
        K: (3, 3) intrinsics of the output view (pixel centres at integer coordinates).
        width, height: output size in pixels.
        antialias: when the view minifies the source, render at :data:`LIGHT_SUPERSAMPLE`
            (a centre footprint up to :data:`LIGHT_SUPERSAMPLE_MAX_RHO` source pixels at
            ``max_latitude_deg``, and an even size) or :data:`SUPERSAMPLE` times the size with
            trilinear mip-mapping and filter down (default); otherwise, and for views that
            magnify everywhere, plain bilinear.
        max_latitude_deg: the largest |latitude| (degrees) the optical axis of the views to be
            rendered reaches: looking up or down widens the footprint by 1 / cos(latitude).
            For a clip pass :func:`max_axis_latitude_deg` of its whole trajectory: the
            supersampling factor then depends only on K, the size, the source size and this,
            so every frame of the clip uses the same one (the builder does). None (default):
            each view's own latitude, as good for every view but a clip that crosses the
            threshold switches factor between frames.

    The projector precomputes the view's rays once; :meth:`render` then costs one
    sampling-map evaluation and one ``cv2.remap`` per mip level used.
    """

    def __init__(self, K: np.ndarray, width: int, height: int, antialias: bool = True,
                 max_latitude_deg: float | None = None):
        self.K = check_intrinsics(K)
        if int(width) != width or int(height) != height or width < 2 or height < 2:
            raise InvalidInputError(f"output size must be integers >= 2; got {width}x{height}")
        if max_latitude_deg is not None and (isinstance(max_latitude_deg, bool)
                                             or not isinstance(max_latitude_deg, numbers.Real)
                                             or not 0.0 <= max_latitude_deg <= 90.0):
            raise InvalidInputError(f"max_latitude_deg must be None or a number in [0, 90]; got {max_latitude_deg!r} "
                                    "(the largest |latitude| of the views' optical axis, e.g. "
                                    "max_axis_latitude_deg(rotations))")
        self.width, self.height = int(width), int(height)
        self.antialias = bool(antialias)
        self.max_latitude_deg = None if max_latitude_deg is None else float(max_latitude_deg)
        self._direct = _Sampler(self.K, self.width, self.height)
        self._supers: dict[float, _Sampler] = {}  # by factor, built on first use

    def supersample_factor(self, src_height: int, rig_from_view: np.ndarray | None = None,
                           src_width: int | None = None) -> float | None:
        """The supersampling factor anti-aliased views from a source ``src_width`` x ``src_height``
        (default width: 2 x the height) use (None without anti-aliasing). The footprint at the view
        centre, at latitude ``max_latitude_deg`` (None: that of ``rig_from_view``'s axis; the horizon
        if no view is given), is ``rho = max((W / 2 pi) / cos(lat), H / pi) / f`` source pixels per
        output pixel (``(H / pi) / f / cos(lat)`` for 2:1)."""
        if not self.antialias:
            return None
        lat = self.max_latitude_deg
        if lat is None:
            lat = 0.0 if rig_from_view is None else max_axis_latitude_deg(rig_from_view)
        width = 2 * int(src_height) if src_width is None else int(src_width)
        rho = float(self._direct._rho(1.0, math.cos(math.radians(lat)), width, src_height))
        even = self.width % 2 == 0 and self.height % 2 == 0
        return LIGHT_SUPERSAMPLE if even and rho <= LIGHT_SUPERSAMPLE_MAX_RHO else float(SUPERSAMPLE)

    def _super(self, ss: float) -> "_Sampler":
        if ss not in self._supers:
            # Same tolerance in output pixels as the direct sampler, and grid steps of the same
            # size in its own pixels (1/ss of the spacing in output pixels), tried coarse first.
            self._supers[ss] = _Sampler(scale_intrinsics(self.K, ss), round(self.width * ss), round(self.height * ss),
                                        tolerance=MAP_TOLERANCE_PX * ss,
                                        steps=tuple(round(ss * s) for s in COARSE_STEPS))
        return self._supers[ss]

    @classmethod
    def from_hfov(cls, width: int, height: int, hfov_deg: float, antialias: bool = True,
                  max_latitude_deg: float | None = None) -> "Projector":
        """Projector for a square-pixel view of horizontal field of view ``hfov_deg``."""
        return cls(intrinsics_from_hfov(width, height, hfov_deg), width, height, antialias, max_latitude_deg)

    def maps(self, rig_from_view: np.ndarray, src_width: int, src_height: int) -> SampleMaps:
        """Sampling maps of the view at output resolution (``lod`` = log2 of source px per output px)."""
        m = self._direct.maps(check_rotation(rig_from_view, "rig_from_view"), src_width, src_height)
        # The sampler reuses its buffers from call to call: hand out copies.
        out = SampleMaps(m.map_x.copy(), m.map_y.copy(), m.lod_min, m.lod_max, m.exact, m.lod.copy(), n_exact=m.n_exact)
        out.coarse = m.coarse
        return out

    def render(self, source, rig_from_view: np.ndarray) -> np.ndarray:
        """Render the view ``rig_from_view`` of ``source``.

        Args:
            source: :class:`EquirectSource` (preferred: shares mip levels) or uint8 array.
            rig_from_view: (3, 3) rotation of the view inside the rig.

        Returns:
            uint8 (height, width[, C]) image, same channels as the source.
        """
        return self.render_many([source], rig_from_view)[0]

    def render_many(self, sources, rig_from_view: np.ndarray) -> list[np.ndarray]:
        """Render the same view of several same-size sources (e.g. the U and V planes), sharing the maps."""
        srcs = [s if isinstance(s, EquirectSource) else EquirectSource(s) for s in sources]
        if any(s.width != srcs[0].width for s in srcs):
            raise InvalidInputError("render_many needs sources of one size")
        plan = self.plan(check_rotation(rig_from_view, "rig_from_view"), srcs[0].width, srcs[0].height)
        return [self.execute(plan, s) for s in srcs]

    def plan(self, R: np.ndarray, src_width: int, src_height: int) -> tuple[float | None, SampleMaps]:
        """(supersampling factor or None, maps) for rendering view R from a source of the given size."""
        ss = self.supersample_factor(src_height, R, src_width)
        if ss is not None:
            maps = self._super(ss).maps(R, src_width, src_height)
            if maps.lod_max + det_log2_scalar(ss) > 0.0:  # minifies somewhere
                return ss, maps
        return None, self._direct.maps(R, src_width, src_height)

    def execute(self, plan: tuple[float | None, SampleMaps], source: "EquirectSource") -> np.ndarray:
        ss, maps = plan
        if ss is not None:
            return self._super(ss).sample(source, maps, LOD_BIAS, shrink=ss)
        return self._direct.sample(source, maps)


def _sample(image: np.ndarray, map_x: np.ndarray, map_y: np.ndarray, level: int, dst=None, pool=None) -> np.ndarray:
    """Bilinear ``cv2.remap`` of mip level ``level`` at level-0 coordinates (x wraps around), into ``dst``.

    The coordinates are scaled to the level (a power of 2: exact) and only then rounded to
    1/32 of a level pixel (:func:`~orbit_dataset.render.exact.fixed_maps`): each level is
    quantized from the float maps, never by shifting level-0 fixed-point maps (which would
    truncate, a mean 0.77 px error at level 1). The interpolation is OpenCV's integer path.
    With ``pool`` (a :class:`~orbit_dataset.render.maps._Buffers`) the scaled and fixed-point
    maps live in reused buffers (fresh multi-megabyte arrays per frame cost page faults).
    """
    shape = map_x.shape
    if level:  # numpy, not cv2.multiply: cv2 takes a (<= 4, 1) array for a scalar; a power of 2 is exact
        scale = np.float32(1.0 / (1 << level))
        sx = np.empty(shape, np.float32) if pool is None else pool.get("scaled_x", shape, np.float32)
        sy = np.empty(shape, np.float32) if pool is None else pool.get("scaled_y", shape, np.float32)
        map_x = np.multiply(map_x, scale, out=sx)
        map_y = np.minimum(np.multiply(map_y, scale, out=sy), np.float32(image.shape[0] - 1), out=sy)
    if pool is None:
        m1, m2 = fixed_maps(map_x, map_y)
    else:
        m1, m2 = fixed_maps(map_x, map_y, pool.get("m1", shape + (2,), np.int16), pool.get("m2", shape, np.uint16))
    out = remap_fixed(image, m1, m2, dst)
    return out if dst is None else _into(out, dst)


def _into(result: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """``dst`` holding ``result`` (what cv2 returned for ``dst=``; it writes into a strided view
    in place, and would hand back a new array if it could not)."""
    if result is not dst and not np.shares_memory(result, dst):
        dst[...] = result
    return dst


def render_perspective(
    equirect, rig_from_view: np.ndarray, K: np.ndarray, width: int, height: int, antialias: bool = True
) -> np.ndarray:
    """Render one perspective view of an equirectangular image.

    Args:
        equirect: uint8 (H, W, 3) RGB (or (H, W) plane) of the whole sphere (any W x H), or an
            :class:`EquirectSource`.
        rig_from_view: (3, 3) rotation of the view inside the rig
            (e.g. ``rotation_from_ypr(yaw, pitch, roll)``).
        K: (3, 3) output intrinsics, pixel centres at integer coordinates.
        width, height: output size.
        antialias: mip-mapped sampling against aliasing when minifying.

    Returns:
        uint8 (height, width, 3) (or (height, width)) image.

    For many frames of one view size build a :class:`Projector` once instead.
    """
    return Projector(K, width, height, antialias).render(equirect, rig_from_view)


def max_axis_latitude_deg(rig_from_view: np.ndarray) -> float:
    """Largest |latitude| in degrees of the optical axis (the view's +z) over (..., 3, 3) rotations:
    what :class:`Projector`'s ``max_latitude_deg`` wants for a clip."""
    R = check_rotation(rig_from_view, "rig_from_view")
    _, lat = lonlat_from_rays(R[..., :, 2])
    return float(min(90.0, np.degrees(np.abs(lat)).max(initial=0.0)))


class YUV420Projector:
    """Renders 4:2:0 planes directly (no RGB conversion of the 4K source).

    Chroma is treated as centre-sited: a (W/2, H/2) chroma plane is itself an
    equirectangular image with the standard mapping, and the output chroma plane
    is the view with intrinsics ``scale_intrinsics(K, 0.5)``. With anti-aliasing
    the luma is supersampled and the chroma mip-mapped at its own size (chroma
    aliasing is far less visible, and this halves the cost). Output width and
    height must be even. ``antialias`` and ``max_latitude_deg`` as in :class:`Projector`
    (for a clip: ``max_axis_latitude_deg`` of its rotations, one factor for all frames).
    """

    def __init__(self, K: np.ndarray, width: int, height: int, antialias: bool = True,
                 max_latitude_deg: float | None = None):
        if width % 2 or height % 2:
            raise InvalidInputError(f"4:2:0 output needs an even size; got {width}x{height}")
        self.luma = Projector(K, width, height, antialias, max_latitude_deg)
        self.chroma = Projector(scale_intrinsics(K, 0.5), width // 2, height // 2, antialias, max_latitude_deg)

    def render(self, planes, rig_from_view: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Render (Y, U, V) planes (uint8 arrays or :class:`EquirectSource`) -> (Y, U, V) of the view."""
        y, u, v = (p if isinstance(p, EquirectSource) else EquirectSource(p) for p in planes)
        R = check_rotation(rig_from_view, "rig_from_view")
        ss, maps = self.luma.plan(R, y.width, y.height)
        # Chroma is never supersampled (trilinear mip-mapping at its own size when the
        # luma is); its maps come from the luma grid when possible (the usual case).
        chroma = self.chroma._direct
        # (an odd-sized source has chroma planes of ceil(W / 2) x ceil(H / 2), not half the luma:
        # its chroma maps are the chroma plane's own)
        exact_half = 2 * u.width == y.width and 2 * u.height == y.height
        half = (chroma_maps(maps, chroma.width, chroma.height, u.width, u.height, 2 * (ss or 1), chroma.pool)
                if exact_half else None)
        if half is None:
            half = chroma.maps(R, u.width, u.height)
        bias = LOD_BIAS if ss else None
        return (self.luma.execute((ss, maps), y), *chroma.sample_many([u, v], half, bias))

