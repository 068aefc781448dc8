"""Vectorised ray casting of equirectangular frames against analytic primitives.

Every pixel's ray is fixed in the rig frame (precomputed once per frame size with
:func:`orbit_dataset.geometry.camera.rays_from_equirect_pixels`), rotated to the world by
``world_from_rig`` and intersected with the ground plane, axis-aligned boxes and
axis-aligned ellipsoids; the nearest hit wins (a depth buffer). Rays of an ego
object rigidly attached to the rig are intersected once, in the rig frame.

To stay fast, each box or ellipsoid is only tested on the pixels of a window
that provably contains its image: the latitude/longitude bounds of its
(bounding) box's projection, from points sampled along its 12 edges widened by
the sampling error (half the largest angle between neighbouring samples) and
1.5 pixels, with the poles handled (a box that a pole ray hits spans every
longitude), converted to pixel rows and columns, wrapping across the
180-degree meridian. ``cull=False`` tests every pixel (same result, for checks).

Conventions: rig and world axes x right, y down, z forward; rays are unit
vectors; ``t`` is the distance in metres from the rig centre along the ray.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from orbit_dataset.geometry.camera import (
    equirect_pixels_from_rays,
    lonlat_from_rays,
    pixel_grid,
    rays_from_equirect_pixels,
    rays_from_lonlat,
)

#: Primitive ids in the hit buffer.
SKY = -1
GROUND = 0
EGO = 1
FIRST_OBJECT = 2

#: Points sampled along each box edge for its window (the margin adapts to the spacing).
EDGE_SAMPLES = 8
_CORNER_BITS = np.array([[(c >> 2) & 1, (c >> 1) & 1, c & 1] for c in range(8)])
_BOX_EDGES = np.array([(a, b) for a in range(8) for b in range(a + 1, 8) if bin(a ^ b).count("1") == 1])

Window = tuple[int, int, int, int]  # r0, r1, c0, c1 (half-open)

#: Windows up to this many pixels are ray-cast together in one vectorised batch.
SMALL_WINDOW_PX = 6000


class EquirectGrid:
    """Rig-frame rays of every pixel of a W x H equirectangular frame, and angle -> pixel bounds.

    Attributes:
        rays: (3, H, W) float32 unit rays in the rig frame (x, y, z planes).
        pixel_angle: angular pitch of one row, radians.
    """

    def __init__(self, width: int, height: int):
        self.width, self.height = int(width), int(height)
        rays = rays_from_equirect_pixels(pixel_grid(self.width, self.height), self.width, self.height)
        self.rays = np.ascontiguousarray(np.moveaxis(rays, -1, 0).astype(np.float32))
        # Affine lon -> u and lat -> v maps, read off the geometry module (not restated here).
        probe = equirect_pixels_from_rays(rays_from_lonlat(np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 0.5])),
                                        self.width, self.height)
        self._u0, self._du = float(probe[0, 0]), float(probe[1, 0] - probe[0, 0])
        self._v0, self._dv = float(probe[0, 1]), float((probe[2, 1] - probe[0, 1]) / 0.5)
        self.pixel_angle = abs(1.0 / self._dv)

    def windows(self, lat_lo, lat_hi, lon_lo, lon_hi, full_lon) -> list[list[Window]]:
        """Pixel windows holding every pixel centre inside latitude/longitude boxes (+1 pixel each side).

        Args:
            lat_lo, lat_hi, lon_lo, lon_hi: (n,) radians, ``lon_lo <= lon_hi`` (may pass +-pi: wraps).
            full_lon: (n,) bool, take every column.

        Returns:
            per box, a list of 0-2 half-open windows (r0, r1, c0, c1); two when wrapping at +-180 deg.
        """
        va = self._v0 + self._dv * np.asarray(lat_hi, np.float64)
        vb = self._v0 + self._dv * np.asarray(lat_lo, np.float64)
        r0 = np.clip(np.floor(np.minimum(va, vb)), 0, self.height).astype(np.int64)
        r1 = np.clip(np.ceil(np.maximum(va, vb)) + 1, 0, self.height).astype(np.int64)
        ua = self._u0 + self._du * np.asarray(lon_lo, np.float64)
        ub = self._u0 + self._du * np.asarray(lon_hi, np.float64)
        c0 = np.floor(ua).astype(np.int64)
        span = np.ceil(ub).astype(np.int64) + 1 - c0
        w = self.width
        full = np.asarray(full_lon, bool) | (span >= w)
        start = np.where(full, 0, c0 % w)
        end = np.where(full, w, start + span)
        out = []
        for a, b, c, d in zip(r0.tolist(), r1.tolist(), start.tolist(), end.tolist()):
            if b <= a:
                out.append([])
            elif d <= w:
                out.append([(a, b, c, d)])
            else:
                out.append([(a, b, c, w), (a, b, 0, d - w)])
        return out


def _ray_box(o, d, lo, hi) -> np.ndarray:
    """(n,) whether the ray o + s d (s > 0) with one direction d (3,) meets each box (n, 3)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        t1, t2 = (lo - o) * inv, (hi - o) * inv
    tn = np.nanmax(np.minimum(t1, t2), axis=1)
    tf = np.nanmin(np.maximum(t1, t2), axis=1)
    return (tn <= tf) & (tf > 0)


def _rotated(v: np.ndarray, R: np.ndarray) -> np.ndarray:
    """(..., 3) vectors v -> R v as explicit multiply-adds (a BLAS product's rounding depends on the
    CPU kernel OpenBLAS picks); same dtype as ``v``."""
    r = np.asarray(R, dtype=v.dtype)
    return np.stack([(v[..., 0] * r[i, 0] + v[..., 1] * r[i, 1]) + v[..., 2] * r[i, 2] for i in range(3)], axis=-1)


def box_windows(grid: EquirectGrid, rig_from_world: np.ndarray, origin: np.ndarray, lo: np.ndarray,
                hi: np.ndarray) -> list[list[Window]]:
    """Pixel windows of (n, 3) axis-aligned boxes [lo, hi] (world metres), one list per box.

    A box that contains the rig centre gets the whole frame.
    """
    n = lo.shape[0]
    if n == 0:
        return []
    corners = np.where(_CORNER_BITS[None] == 0, lo[:, None], hi[:, None])  # (n, 8, 3)
    s = np.linspace(0.0, 1.0, EDGE_SAMPLES)[None, None, :, None]
    a, b = corners[:, _BOX_EDGES[:, 0]], corners[:, _BOX_EDGES[:, 1]]  # (n, 12, 3)
    rel = _rotated(a - origin, rig_from_world)[:, :, None] + s * _rotated(b - a, rig_from_world)[:, :, None]
    unit = rel / np.sqrt(np.sum(rel * rel, axis=-1, keepdims=True))
    cos_step = np.sum(unit[:, :, 1:] * unit[:, :, :-1], axis=-1).reshape(n, -1).min(axis=1)
    margin = np.arccos(np.clip(cos_step, -1.0, 1.0)) / 2 + 1.5 * grid.pixel_angle
    lon, lat = lonlat_from_rays(unit.reshape(n, -1, 3))
    up = -rig_from_world[1]  # world direction of the rig's -y axis (the image's north pole)
    north = _ray_box(origin, up, lo, hi)
    south = _ray_box(origin, -up, lo, hi)
    inside = np.all((origin >= lo) & (origin <= hi), axis=1)
    lon_s = np.sort(lon, axis=1)
    gaps = np.concatenate([np.diff(lon_s, axis=1), (lon_s[:, :1] + 2 * np.pi) - lon_s[:, -1:]], axis=1)
    g = np.argmax(gaps, axis=1)
    rows = np.arange(n)
    last = lon_s.shape[1] - 1
    wrap = g == last  # the largest gap straddles the +-180 meridian: the arc is [min, max]
    start = np.where(wrap, lon_s[:, 0], lon_s[rows, np.minimum(g + 1, last)])
    end = np.where(wrap, lon_s[:, -1], lon_s[rows, g] + 2 * np.pi)
    lat_lo = np.where(south | inside, -np.pi / 2, lat.min(axis=1) - margin)
    lat_hi = np.where(north | inside, np.pi / 2, lat.max(axis=1) + margin)
    ext = np.maximum(np.abs(lat_lo), np.abs(lat_hi))
    cap = math.radians(89.0)
    dlon = margin / np.cos(np.minimum(ext, cap))
    full = north | south | inside | (ext >= cap) | ((end - start) + 2 * dlon >= 2 * np.pi)
    return grid.windows(lat_lo, lat_hi, start - dlon, end + dlon, full)


@dataclass
class FrameHits:
    """Per-pixel result of casting one frame.

    Attributes:
        t: (H, W) float32 distance (metres) along the unit ray to the nearest hit, inf for sky.
        prim: (H, W) int32 primitive id: :data:`SKY`, :data:`GROUND`, :data:`EGO`, or
            ``FIRST_OBJECT + k`` for the k-th object (boxes first, then ellipsoids).
        dirs: (3, H, W) float32 unit ray directions in the world frame.
        origin: (3,) float64 rig centre in the world, metres.
    """

    t: np.ndarray
    prim: np.ndarray
    dirs: np.ndarray
    origin: np.ndarray

    def points(self) -> np.ndarray:
        """(H, W, 3) float64 world hit points (metres), NaN where the ray sees the sky."""
        t = np.where(np.isfinite(self.t), self.t, np.nan).astype(np.float64)
        return self.origin[None, None, :] + t[..., None] * np.moveaxis(self.dirs, 0, -1).astype(np.float64)


def _ellipsoid_coeffs(o, c, r) -> np.ndarray:
    """(..., 7) float32 scalars (1/rx, 1/ry, 1/rz, bx, by, bz, cc) of the ray quadratic of
    ellipsoids with (..., 3) centres c and semi-axes r, seen from o (3,)."""
    c, r = np.asarray(c, np.float64), np.asarray(r, np.float64)
    oc = (np.asarray(o, np.float64) - c) / r
    inv = 1.0 / r
    cc = np.sum(oc * oc, axis=-1, keepdims=True) - 1.0
    return np.concatenate([inv, oc * inv, cc], axis=-1).astype(np.float32)


def _ellipsoid_t(dx, dy, dz, k) -> np.ndarray:
    """Distance to the near side of an ellipsoid along unit rays (NaN = miss); origin outside it.

    ``k`` from :func:`_ellipsoid_coeffs`: with q = d / r and o' = (o - c) / r, solve
    |o' + t q|^2 = 1: t = (-b - sqrt(b^2 - a cc)) / a, a = q.q, b = o'.q.
    """
    ix, iy, iz, bx, by, bz, cc = k
    qx = dx * ix
    qy = dy * iy
    qz = dz * iz
    a = qx * qx
    qy *= qy
    a += qy
    qz *= qz
    a += qz
    b = dx * bx
    qx = dy * by
    b += qx
    qx = dz * bz
    b += qx
    disc = b * b
    a_cc = a * cc
    disc -= a_cc
    np.sqrt(disc, out=disc)
    disc += b
    disc /= a
    np.negative(disc, out=disc)
    return disc


def intersect_ego(rays: np.ndarray, ellipsoids_rig) -> np.ndarray:
    """(H, W) float32 distances from the rig centre to an ego body given in the rig frame (inf = miss).

    Args:
        rays: (3, H, W) rig-frame unit rays.
        ellipsoids_rig: iterable of (centre (3,), semi-axes (3,)) in the rig frame, metres.
    """
    t = np.full(rays.shape[1:], np.inf, np.float32)
    with np.errstate(invalid="ignore"):
        for c, r in ellipsoids_rig:
            k = _ellipsoid_coeffs(np.zeros(3), c, r)
            te = _ellipsoid_t(rays[0], rays[1], rays[2], [np.float32(v) for v in k])
            np.minimum(t, np.where(te > 0, te, np.inf), out=t)
    return t


def cast(grid: EquirectGrid, world_from_rig: np.ndarray, boxes_lo: np.ndarray, boxes_hi: np.ndarray,
         ell_centre: np.ndarray, ell_radii: np.ndarray, ego_t: np.ndarray | None = None,
         cull: bool = True) -> FrameHits:
    """Nearest hits of every pixel of one frame.

    Args:
        grid: the frame's :class:`EquirectGrid`.
        world_from_rig: (4, 4) rig pose, metres.
        boxes_lo, boxes_hi: (nb, 3) world boxes; ids ``FIRST_OBJECT + k``.
        ell_centre, ell_radii: (ne, 3) world ellipsoids; ids ``FIRST_OBJECT + nb + k``.
        ego_t: optional (H, W) rig-frame distances of the ego body (:func:`intersect_ego`).
        cull: test only each primitive's window (True) or every pixel (False); same result.

    Returns:
        :class:`FrameHits` (the ground is the plane y = 0, seen from above).
    """
    pose = np.asarray(world_from_rig, dtype=np.float64)
    rot, origin = pose[:3, :3], pose[:3, 3].copy()
    h, w = grid.height, grid.width
    r, g = rot.astype(np.float32), grid.rays  # world directions, explicit multiply-adds (no einsum/BLAS)
    dirs = np.stack([(r[i, 0] * g[0] + r[i, 1] * g[1]) + r[i, 2] * g[2] for i in range(3)])
    dx, dy, dz = dirs
    t = np.full((h, w), np.inf, np.float32) if ego_t is None else ego_t.copy()
    prim = np.full((h, w), SKY, np.int32)
    if ego_t is not None:
        np.copyto(prim, EGO, where=np.isfinite(ego_t))
    rig_from_world = rot.T
    full = [(0, h, 0, w)]
    nb, ne = boxes_lo.shape[0], ell_centre.shape[0]
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = np.float32(1.0) / dirs
        if origin[1] < 0:  # ground plane y = 0, the rig above it
            tg = np.float32(-origin[1]) * inv[1]
            hit = dy > 0
            hit &= tg < t
            np.copyto(t, tg, where=hit)
            np.copyto(prim, GROUND, where=hit)
        wins = box_windows(grid, rig_from_world, origin, boxes_lo, boxes_hi) if cull else [full] * nb
        rel_lo = (boxes_lo - origin).astype(np.float32)
        rel_hi = (boxes_hi - origin).astype(np.float32)
        ix_, iy_, iz_ = inv
        for k in range(nb):
            lx, ly, lz = rel_lo[k]
            hx, hy, hz = rel_hi[k]
            for r0, r1, c0, c1 in wins[k]:
                ix, iy, iz = ix_[r0:r1, c0:c1], iy_[r0:r1, c0:c1], iz_[r0:r1, c0:c1]
                t1, t2 = lx * ix, hx * ix
                tn = np.minimum(t1, t2)
                tf = np.maximum(t1, t2, out=t1)
                t1, t2 = ly * iy, hy * iy
                np.maximum(tn, np.minimum(t1, t2), out=tn)
                np.minimum(tf, np.maximum(t1, t2, out=t1), out=tf)
                t1, t2 = lz * iz, hz * iz
                np.maximum(tn, np.minimum(t1, t2), out=tn)
                np.minimum(tf, np.maximum(t1, t2, out=t1), out=tf)
                tw = t[r0:r1, c0:c1]
                hit = tn <= tf
                hit &= tn > 0
                hit &= tn < tw
                np.copyto(tw, tn, where=hit)
                np.copyto(prim[r0:r1, c0:c1], FIRST_OBJECT + k, where=hit)
        if ne:
            # Windows of the ellipsoids' bounding boxes: tighter than bounding spheres for people.
            ewins = box_windows(grid, rig_from_world, origin, ell_centre - ell_radii, ell_centre + ell_radii) \
                if cull else [full] * ne
            coeffs = _ellipsoid_coeffs(origin, ell_centre, ell_radii)  # (ne, 7)
            coeff_rows = coeffs.tolist()
            small = []  # (r0, r1, c0, c1, i): tested together in one vectorised batch
            for i in range(ne):
                for r0, r1, c0, c1 in ewins[i]:
                    if (r1 - r0) * (c1 - c0) <= SMALL_WINDOW_PX:
                        small.append((r0, r1, c0, c1, i))
                        continue
                    te = _ellipsoid_t(dx[r0:r1, c0:c1], dy[r0:r1, c0:c1], dz[r0:r1, c0:c1],
                                     [np.float32(v) for v in coeff_rows[i]])
                    tw = t[r0:r1, c0:c1]
                    hit = te > 0
                    hit &= te < tw
                    np.copyto(tw, te, where=hit)
                    np.copyto(prim[r0:r1, c0:c1], FIRST_OBJECT + nb + i, where=hit)
            if small:
                _cast_ellipsoid_batch(np.array(small, np.int64), coeffs, dirs, t, prim, FIRST_OBJECT + nb)
    return FrameHits(t, prim, dirs, origin)


def _cast_ellipsoid_batch(wins: np.ndarray, coeffs, dirs, t, prim, first_id: int) -> None:
    """Test many small windows (m, 5) = (r0, r1, c0, c1, ellipsoid) at once; update t, prim in place.

    ``coeffs``: (ne, 7) from :func:`_ellipsoid_coeffs`.

    Every (pixel, ellipsoid) pair of every window is one element of a flat batch; a pixel's nearest
    hit is kept (ties: the lower ellipsoid index), deterministically.
    """
    h, w = t.shape
    r0, r1, c0, c1, ell = wins.T
    wid = c1 - c0
    sizes = (r1 - r0) * wid
    win_of = np.repeat(np.arange(len(wins)), sizes)
    local = np.arange(win_of.shape[0]) - (np.cumsum(sizes) - sizes)[win_of]
    wid_p = wid[win_of]
    pix = (r0[win_of] + local // wid_p) * w + (c0[win_of] + local % wid_p)
    e = ell[win_of]
    k = [np.ascontiguousarray(coeffs[:, j]).take(e) for j in range(7)]
    d = dirs.reshape(3, -1)
    te = _ellipsoid_t(d[0].take(pix), d[1].take(pix), d[2].take(pix), k)
    tflat = t.reshape(-1)
    hit = te > 0
    hit &= te < tflat.take(pix)
    if not hit.any():
        return
    pix, te, e = pix[hit], te[hit], e[hit]
    order = np.lexsort((e, te, pix))  # by pixel, then distance, then ellipsoid index
    pix, te, e = pix[order], te[order], e[order]
    first = np.ones(pix.shape[0], bool)
    first[1:] = pix[1:] != pix[:-1]
    pix, te, e = pix[first], te[first], e[first]
    tflat[pix] = te
    prim.reshape(-1)[pix] = (first_id + e).astype(np.int32)
