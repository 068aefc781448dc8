"""Materials of the synthetic world: colour of every ray hit (deferred shading).

Given a frame's :class:`~orbit_dataset.synthetic.raycast.FrameHits`, each group
of pixels (sky, ground, water, boxes, ellipsoids, ego) is shaded on flat index
arrays: texture lookups at the hit point's surface coordinates with trilinear
mip-mapping (footprint = distance x pixel angle / sqrt(cos incidence)), Lambert
shading from a fixed sun, analytic anti-aliased marker discs and an animated
water surface. Colours are display values in [0, 1], planar: (3, n) arrays
(one contiguous plane per channel, which keeps per-pixel arithmetic fast).

Conventions: world axes x right, y down, z forward; ground y = 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from orbit_dataset.render.exact import det_sin
from orbit_dataset.synthetic.raycast import EGO, FIRST_OBJECT, GROUND, SKY, FrameHits
from orbit_dataset.synthetic.scene import CLOUD_HEIGHT_M, MARKER_RING, Ellipsoids, Scene
from orbit_dataset.synthetic.textures import MipTexture

AMBIENT = 0.5
DIFFUSE = 0.5
_HORIZON = np.array([0.80, 0.85, 0.92], np.float32)[:, None]
_ZENITH = np.array([0.33, 0.52, 0.85], np.float32)[:, None]
_OVERCAST = np.array([0.86, 0.87, 0.89], np.float32)[:, None]
_CLOUD = np.array([0.97, 0.97, 0.98], np.float32)[:, None]
_WATER_DEEP = np.array([0.04, 0.13, 0.16], np.float32)[:, None]
_F = np.float32


@dataclass
class Textures:
    """The mip-mapped textures one world samples (None where the world has no such surface)."""

    facade: MipTexture
    ground: MipTexture | None
    water: MipTexture | None
    clouds: MipTexture | None
    snow: MipTexture | None = None


def sky_colour(dy: np.ndarray, flat: bool) -> np.ndarray:
    """(3, n) sky colour for world ray y components (n,) (y down: -1 is the zenith)."""
    if flat:
        return np.repeat(_OVERCAST, dy.shape[0], axis=1)
    up = np.sqrt(np.clip(-dy, 0.0, 1.0))
    return _HORIZON + up * (_ZENITH - _HORIZON)


def _lambert(nx, ny, nz, sun) -> np.ndarray:
    s = sun.astype(np.float32)
    dot = nx * s[0] + ny * s[1] + nz * s[2]
    return _F(AMBIENT) + _F(DIFFUSE) * np.maximum(dot, _F(0.0))


def _marker(col, p, centre, radius, footprint) -> None:
    """Paint anti-aliased marker discs (white disc, black ring) into planar ``col`` (3, n) in place.

    ``p`` and ``centre`` are 3-tuples of (n,) coordinates, ``radius`` and ``footprint`` (n,) metres.
    Coverage of each edge is a 1-pixel linear ramp (box-filtered edge), symmetric about the
    true radius, so the disc's intensity centroid is its centre's image.
    """
    dist = np.square(p[0] - centre[0])
    dist += np.square(p[1] - centre[1])
    dist += np.square(p[2] - centre[2])
    near = dist < np.square(radius * _F(MARKER_RING) + footprint)
    if not near.any():
        return
    dist = np.sqrt(dist[near])
    rad, fp = radius[near], np.maximum(footprint[near], _F(1e-6))
    white = np.clip((rad - dist) / fp + _F(0.5), 0.0, 1.0)
    ring = np.clip((rad * _F(MARKER_RING) - dist) / fp + _F(0.5), 0.0, 1.0)
    col[:, near] = col[:, near] * (_F(1.0) - ring) + _F(0.95) * white


class Shader:
    """Shades :class:`FrameHits` of one world into planar RGB.

    Args:
        scene: the world's :class:`~orbit_dataset.synthetic.scene.Scene`.
        textures: its :class:`Textures`.
        pixel_angle: angular pitch of one pixel row, radians.
        ego_rgb: optional (3, H * W) float32 colour of the ego body (fixed in the rig frame).
        facade_contrast: optional share of their texture contrast that facades and props keep
            (``texture`` severity: 1 - 0.97 s); None leaves them as they are (legacy).
        water_speed: optional factor on the ripples' drift (``fluid`` severity: 2 s, so still water at 0);
            None leaves it at 1 (legacy).
    """

    def __init__(self, scene: Scene, textures: Textures, pixel_angle: float, ego_rgb: np.ndarray | None,
                 facade_contrast: float | None = None, water_speed: float | None = None):
        self.scene = scene
        self.facade_contrast = facade_contrast
        self.water_speed = water_speed
        if facade_contrast is not None:
            tex = textures.facade
            level0 = tex.atlas[2 : 2 + tex.size, 2 : 2 + tex.size].reshape(-1, tex.channels)
            self.facade_mean = (level0.mean(axis=0) / 255.0).astype(np.float32)[:, None]
        self.tex = textures
        self.pix = _F(pixel_angle)
        self.ego_rgb = ego_rgb
        b = scene.boxes
        # Per-component contiguous tables (``take`` on 1-D tables is the fast gather).
        self.box_lo_c = [np.ascontiguousarray(b.lo[:, k], np.float32) for k in range(3)]
        self.box_hi_c = [np.ascontiguousarray(b.hi[:, k], np.float32) for k in range(3)]
        self.box_off_c = [np.ascontiguousarray(b.tex_offset[:, k], np.float32) for k in range(2)]
        marker = np.where(np.isfinite(b.marker), b.marker, 1e6)
        self.box_marker_c = [np.ascontiguousarray(marker[:, k], np.float32) for k in range(3)]
        self.box_mrad = b.marker_radius.astype(np.float32)
        self.box_tint_c = [np.ascontiguousarray(b.tint[:, k], np.float32) for k in range(3)]
        # Lambert factor of the six face orientations: index 2 * axis + (1 if +normal else 0).
        normals = np.array([[-1, 0, 0], [1, 0, 0], [0, -1, 0], [0, 1, 0], [0, 0, -1], [0, 0, 1]], np.float32)
        sun = scene.sun.astype(np.float32)  # explicit multiply-adds, not a BLAS product
        lit = (normals[:, 0] * sun[0] + normals[:, 1] * sun[1]) + normals[:, 2] * sun[2]
        self.face_light = (AMBIENT + DIFFUSE * np.maximum(lit, 0)).astype(np.float32)
        self.ground_light = _F(AMBIENT + DIFFUSE * max(0.0, float(-scene.sun[1])))

    def shade(self, hits: FrameHits, ellipsoids: Ellipsoids, time_s: float) -> np.ndarray:
        """(3, H * W) float32 planar colours of one frame (before exposure and noise)."""
        prim = hits.prim.reshape(-1)
        out = np.empty((3, prim.shape[0]), np.float32)
        t = hits.t.reshape(-1)
        d = hits.dirs.reshape(3, -1)
        o = hits.origin.astype(np.float32)
        nb = len(self.scene.boxes)
        groups = [(SKY, SKY + 1), (GROUND, GROUND + 1), (FIRST_OBJECT, FIRST_OBJECT + nb), (FIRST_OBJECT + nb, None)]
        if self.ego_rgb is not None:
            groups.append((EGO, EGO + 1))
        for lo, hi in groups:
            # Boolean masks, not index arrays: NumPy compresses and scatters with them far faster.
            if hi == lo + 1:
                m = prim == lo
            elif hi is None:
                m = prim >= lo
            else:
                m = (prim >= lo) & (prim < hi)
            if not m.any():
                continue
            if lo == EGO:
                for c in range(3):
                    out[c][m] = self.ego_rgb[c][m]
                continue
            dx, dy, dz = d[0][m], d[1][m], d[2][m]
            if lo == SKY:
                col = self._sky(dx, dy, dz, o)
            else:
                ti = t[m]
                if lo == GROUND:
                    col = self._ground(ti, dx, dy, dz, o, time_s)
                elif hi is None:
                    col = self._ellipsoids(prim[m] - (FIRST_OBJECT + nb), ti, dx, dy, dz, o, ellipsoids)
                else:
                    col = self._boxes(prim[m] - FIRST_OBJECT, ti, dx, dy, dz, o)
            for c in range(3):
                out[c][m] = col[c]
        return out

    # ---------------------------------------------------------------- materials
    def _sky(self, dx, dy, dz, o) -> np.ndarray:
        col = sky_colour(dy, self.scene.flat_sky)
        if self.scene.flat_sky:
            return col
        up = np.maximum(-dy, _F(0.02))
        k = _F(CLOUD_HEIGHT_M) / up
        fp = k * self.pix
        fp /= np.sqrt(up)
        c = self.tex.clouds.sample(dx * k + o[0], dz * k + o[2], fp, trilinear=False)[0]
        cover = c - _F(0.5)
        cover *= _F(3.5)
        cover *= np.clip(up * _F(6.0) - _F(0.12), 0.0, 1.0)
        np.clip(cover, 0.0, 1.0, out=cover)
        col += cover * (_CLOUD - col)
        return col

    def _ground(self, t, dx, dy, dz, o, time_s) -> np.ndarray:
        px = t * dx
        px += o[0]
        pz = t * dz
        pz += o[2]
        fp = t * self.pix
        fp /= np.sqrt(np.maximum(dy, _F(0.02)))
        if self.scene.water_offset is None:
            return self._pavement(px, pz, fp)
        out = np.empty((3, t.shape[0]), np.float32)
        wet = px < self._road_x(pz) - _F(self.scene.water_offset)
        dry = ~wet
        if dry.any():
            out[:, dry] = self._pavement(px[dry], pz[dry], fp[dry])
        if wet.any():
            out[:, wet] = self._water(px[wet], pz[wet], fp[wet], dy[wet], time_s)
        return out

    def _road_x(self, pz) -> np.ndarray:
        """float32 street centreline x at (n,) positions z (same law as ``Road.x``), evaluated in
        float64 with :func:`~orbit_dataset.render.exact.det_sin` (NumPy's float32 ``sin`` differs
        between its SIMD levels): the same bits on every CPU."""
        rd = self.scene.road
        z = np.asarray(pz, np.float64)
        out = np.zeros_like(z)
        for a, lam, ph in zip(rd.amplitudes, rd.wavelengths, rd.phases):
            out += float(a) * det_sin(z * float(2 * np.pi / lam) + float(ph))
        return out.astype(np.float32)

    def _pavement(self, px, pz, fp) -> np.ndarray:
        tex = self.tex.snow if self.scene.snow else self.tex.ground
        col = tex.sample(px, pz, fp)
        col *= self.ground_light
        return col

    def _water(self, px, pz, fp, cos, time_s) -> np.ndarray:
        """Animated water: three ripple layers drifting at 1-2 m/s in different directions (so the
        pattern both flows and changes shape, unlike the static scene), Fresnel-weighted sky
        reflection, and sun glints where the layers peak together."""
        ts = _F(time_s) if self.water_speed is None else _F(time_s * self.water_speed)
        sample = self.tex.water.sample
        h1 = sample(px * _F(0.8) + ts * _F(0.9), pz * _F(0.8) - ts * _F(1.3), fp * _F(0.8))[0]
        h2 = sample(pz * _F(1.7) + ts * _F(1.2), px * _F(-1.7) + ts * _F(0.7), fp * _F(1.7))[0]
        h3 = sample(px * _F(3.1) - ts * _F(1.8), pz * _F(-3.1) + ts * _F(1.1), fp * _F(3.1))[0]
        h = (h1 + h2 + _F(0.6) * h3) * _F(1.0 / 2.6)
        grazing = _F(1.0) - np.clip(cos, 0.0, 1.0)
        fresnel = _F(0.05) + _F(0.9) * grazing**5
        refl = sky_colour(-(cos + _F(0.5) * (h - _F(0.5))), self.scene.flat_sky)
        col = _WATER_DEEP + fresnel * (refl - _WATER_DEEP)
        col *= _F(0.45) + _F(1.1) * h
        glint = np.clip((h1 * h2 * h3 - _F(0.16)) * _F(12.0), 0.0, 1.0)
        col += _F(0.9) * glint * (_F(0.4) + grazing)
        return col

    def _boxes(self, b, t, dx, dy, dz, o) -> np.ndarray:
        p = (t * dx + o[0], t * dy + o[1], t * dz + o[2])
        e, pos = [], []
        for k in range(3):
            a = np.abs(p[k] - self.box_lo_c[k].take(b))
            c = np.abs(p[k] - self.box_hi_c[k].take(b))
            e.append(np.minimum(a, c))
            pos.append(c < a)
        ax0 = (e[0] <= e[1]) & (e[0] <= e[2])
        ax1 = ~ax0 & (e[1] <= e[2])
        ax2 = ~(ax0 | ax1)
        side = np.where(ax0, pos[0], np.where(ax1, pos[1], pos[2]))
        code = ax1.astype(np.int8) * 2 + ax2.astype(np.int8) * 4 + side.astype(np.int8)
        light = self.face_light.take(code)
        s = np.where(ax0, p[2], p[0])
        v = np.where(ax1, p[2], p[1])
        cos = np.abs(np.where(ax0, dx, np.where(ax1, dy, dz)))
        fp = t * self.pix
        fp /= np.sqrt(np.maximum(cos, _F(0.02)))
        s += self.box_off_c[0].take(b)
        v += self.box_off_c[1].take(b)
        col = self.tex.facade.sample(s, v, fp)
        _marker(col, p, [m.take(b) for m in self.box_marker_c], self.box_mrad.take(b), fp)
        if self.facade_contrast is not None:  # texture severity: flatten towards the tile's mean colour
            col -= self.facade_mean
            col *= _F(self.facade_contrast)
            col += self.facade_mean
        for c in range(3):
            col[c] *= self.box_tint_c[c].take(b)
        col *= light
        return col

    def _ellipsoids(self, e, t, dx, dy, dz, o, ell: Ellipsoids) -> np.ndarray:
        p = (o[0] + t * dx, o[1] + t * dy, o[2] + t * dz)
        centre = ell.centre.astype(np.float32)
        inv_r2 = (1.0 / ell.radii.astype(np.float32) ** 2).astype(np.float32)
        n = [(p[k] - centre[:, k].take(e)) * inv_r2[:, k].take(e) for k in range(3)]
        norm = _F(1.0) / np.sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2])
        light = _lambert(n[0] * norm, n[1] * norm, n[2] * norm, self.scene.sun)
        colour = ell.colour.astype(np.float32)
        col = np.stack([colour[:, k].take(e) for k in range(3)])
        stripes = ell.stripes.astype(np.float32).take(e)
        if np.any(stripes > 0):
            band = (np.floor(p[1] * _F(1.0 / 0.09)).astype(np.int64) & 1).astype(np.float32)
            light = light * (_F(1.0) - stripes * band)
        col *= light
        return col


def ego_colour(rays: np.ndarray, ego_t: np.ndarray, ellipsoids_rig, paint: np.ndarray) -> np.ndarray:
    """(3, H * W) float32 colour of the ego car body (rig frame, static): paint with Lambert shading
    from above, a sky sheen towards grazing angles, dark panel seams and a yellow badge.

    Args:
        rays: (3, H, W) rig-frame unit rays; ego_t: (H, W) distances to the body (inf = miss);
        ellipsoids_rig: (centre, semi-axes) pairs of the body in the rig frame; paint: (3,) RGB.
    """
    h, w = ego_t.shape
    out = np.zeros((3, h * w), np.float32)
    hit = np.flatnonzero(np.isfinite(ego_t.reshape(-1)))
    if hit.size == 0:
        return out
    view = rays.reshape(3, -1)[:, hit]
    p = view * ego_t.reshape(-1)[hit]  # (3, n) rig-frame points
    best = np.full(p.shape[1], np.inf)
    normal = np.zeros_like(p)
    for c, r in ellipsoids_rig:
        c, r = np.asarray(c, np.float32)[:, None], np.asarray(r, np.float32)[:, None]
        q = (p - c) / r
        err = np.abs(np.sum(q * q, axis=0) - 1.0)
        sel = err < best
        best[sel] = err[sel]
        normal[:, sel] = (q / r)[:, sel]
    normal /= np.linalg.norm(normal, axis=0, keepdims=True)
    light_dir = np.array([0.2, -0.9, 0.4], np.float32)
    light_dir /= np.linalg.norm(light_dir)
    lit = (light_dir[0] * normal[0] + light_dir[1] * normal[1]) + light_dir[2] * normal[2]  # not BLAS
    lam = AMBIENT + DIFFUSE * np.maximum(lit, 0)
    col = paint.astype(np.float32)[:, None] * lam[None]
    sheen = np.clip(1.0 + np.sum(view * normal, axis=0), 0, 1) ** 3
    col += 0.35 * sheen[None] * (_HORIZON - col)
    seam = (np.abs(np.abs(p[0]) - 0.55) < 0.012) | (np.abs(p[2] - 2.2) < 0.012) | (np.abs(p[2] + 2.3) < 0.012)
    col[:, seam] *= 0.35
    badge = (p[0] ** 2 + (p[2] - 2.7) ** 2) < 0.09**2
    col[:, badge] = np.array([0.9, 0.85, 0.3], np.float32)[:, None]
    out[:, hit] = col
    return out
