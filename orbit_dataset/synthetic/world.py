"""Public API of the synthetic 360° world: frames, ground truth, scene points, video.

Conventions (:mod:`orbit_dataset.conventions`): poses are ``world_from_rig``
4x4 in metres; rig and world axes x right, y down, z forward (ground y = 0);
frames are equirectangular W x H RGB uint8 arrays (H, W, 3) whose pixel (u, v)
sees the rig ray :func:`orbit_dataset.geometry.camera.rays_from_equirect_pixels` gives;
frame ``i`` is at ``i / fps`` seconds.

Everything is deterministic: the same spec gives the same bytes on the same
machine (single-threaded NumPy arithmetic in a fixed order; OpenCV's remap is
per-pixel and thread-count independent).
"""

from __future__ import annotations

import functools
from collections.abc import Iterator
from dataclasses import dataclass

import cv2
import numpy as np

from orbit_dataset.errors import InvalidInputError
from orbit_dataset.synthetic._rand import Stream
from orbit_dataset.synthetic.raycast import EquirectGrid, FrameHits, cast, intersect_ego
from orbit_dataset.synthetic.scene import Ellipsoids, Scene, build_scene, ego_body
from orbit_dataset.synthetic.shading import Shader, Textures, ego_colour
from orbit_dataset.synthetic.spec import SyntheticWorldSpec, parse_synthetic_url
from orbit_dataset.synthetic.textures import MipTexture, facade_tile, ground_tile, noise_tile, snow_tile
from orbit_dataset.synthetic.trajectory import trajectory as _trajectory

#: Standard deviation of the sum of two independent uniform bytes (0..255 each).
_TRIANGULAR_STD = float(np.sqrt(2 * (256**2 - 1) / 12))

#: Radius (metres) of a street lamp's pool of light (``light`` severity; :meth:`SyntheticWorld.lamp_light`).
LAMP_RADIUS_M = 6.0
#: Intensity of a lamp: its pool is at full exposure out to where ``(R^2 / (d^2 + R^2))^2 = 1 / LAMP_POWER``.
LAMP_POWER = 2.0

#: Texel sizes (metres) of the tiles.
FACADE_TEXEL_M = 0.05
GROUND_TEXEL_M = 0.05


@functools.lru_cache(maxsize=16)
def _texture(seed: int, kind: str) -> MipTexture:
    if kind == "facade":
        return MipTexture(facade_tile(seed, 2048, FACADE_TEXEL_M), FACADE_TEXEL_M)
    if kind == "ground":
        return MipTexture(ground_tile(seed, 2048, GROUND_TEXEL_M), GROUND_TEXEL_M)
    if kind == "snow":
        return MipTexture(snow_tile(seed, 1024), 0.1)
    if kind == "water":
        return MipTexture(noise_tile(seed, "water", 512, [64, 16, 4], [1.0, 0.5, 0.25]), 0.05)
    if kind == "clouds":
        return MipTexture(noise_tile(seed, "clouds", 512, [128, 32, 8], [1.0, 0.5, 0.25]), 25.0)
    raise ValueError(kind)  # pragma: no cover - internal


class SyntheticWorld:
    """One spec's world, with everything that does not change between frames precomputed.

    Use :func:`get_world` (cached) rather than constructing it directly.

    Attributes:
        spec: the :class:`SyntheticWorldSpec`.
        scene: its :class:`~orbit_dataset.synthetic.scene.Scene`.
        timestamps: (N,) seconds; world_from_rig: (N, 4, 4) metres (the exact ground truth).
    """

    def __init__(self, spec: SyntheticWorldSpec):
        self.spec = spec
        self.params = spec.resolved()
        self.scene: Scene = build_scene(spec)
        self.timestamps, self.world_from_rig = _trajectory(spec)
        self.grid = EquirectGrid(spec.width, spec.height)
        seed = spec.seed
        textures = Textures(
            facade=_texture(seed, "facade"),
            ground=None if self.scene.snow else _texture(seed, "ground"),
            water=_texture(seed, "water") if self.scene.water_offset is not None else None,
            clouds=None if self.scene.flat_sky else _texture(seed, "clouds"),
            snow=_texture(seed, "snow") if self.scene.snow else None,
        )
        if self.scene.ego:
            #: (centre, semi-axes) pairs of the car body in the rig frame (metres).
            self.ego_body = ego_body(self.params.ego_share, self.params.camera_height_m)
            self.ego_t = intersect_ego(self.grid.rays, self.ego_body)
            paint = Stream(seed, "ego/paint").uniform(0.1, 0.85, 3)
            ego_rgb = ego_colour(self.grid.rays, self.ego_t, self.ego_body, paint)
        else:
            self.ego_body, self.ego_t, ego_rgb = (), None, None
        p = self.params
        self.shader = Shader(
            self.scene, textures, self.grid.pixel_angle, ego_rgb,
            facade_contrast=None if p.texture_severity is None else 1.0 - 0.97 * p.texture_severity,
            water_speed=None if p.fluid_severity is None else 2.0 * p.fluid_severity,
        )

    def _check_index(self, i: int) -> int:
        if isinstance(i, bool) or not isinstance(i, (int, np.integer)) or not 0 <= i < self.spec.n_frames:
            raise InvalidInputError(
                f"frame index must be an integer in [0, {self.spec.n_frames}) for {self.spec.to_url()}; got {i!r}"
            )
        return int(i)

    def ellipsoids(self, i: int):
        """Centres, radii, colours of every ellipsoid at frame ``i``: pedestrians first, then balls."""
        peds = self.scene.pedestrians.at(float(self.timestamps[i]))
        balls = self.scene.balls
        return Ellipsoids(
            np.concatenate([peds.centre, balls.centre]), np.concatenate([peds.radii, balls.radii]),
            np.concatenate([peds.colour, balls.colour]), np.concatenate([peds.stripes, balls.stripes]),
        )

    def hits(self, i: int, cull: bool = True) -> FrameHits:
        """Per-pixel ray hits of frame ``i`` (:class:`~orbit_dataset.synthetic.raycast.FrameHits`)."""
        i = self._check_index(i)
        ell = self.ellipsoids(i)
        return cast(self.grid, self.world_from_rig[i], self.scene.boxes.lo, self.scene.boxes.hi, ell.centre,
                    ell.radii, self.ego_t, cull=cull)

    def render(self, i: int, return_hits: bool = False):
        """Frame ``i`` as (H, W, 3) RGB uint8 (and its :class:`FrameHits` if ``return_hits``)."""
        i = self._check_index(i)
        hits = self.hits(i)
        col = self.shader.shade(hits, self.ellipsoids(i), float(self.timestamps[i]))
        frame = self._expose(col, i, hits)
        return (frame, hits) if return_hits else frame

    def lamp_light(self, hits: FrameHits) -> np.ndarray:
        """(H * W,) float32 share in [0, 1] of full exposure that the street lamps give each pixel's
        hit point: ``min(1, P sum_k (R^2 / (d_k^2 + R^2))^2)`` with ``R`` = :data:`LAMP_RADIUS_M`, ``P`` =
        :data:`LAMP_POWER` and
        ``d_k`` the distance to lamp k (lamps within 45 m of the camera); 0 for the sky."""
        lamps = self.scene.lamps
        o = hits.origin
        near = lamps[np.sum((lamps - o) ** 2, axis=1) < 45.0**2].astype(np.float32)
        t = hits.t.reshape(-1)
        d = hits.dirs.reshape(3, -1)
        seen = np.isfinite(t)
        ts = np.where(seen, t, np.float32(0.0))
        pts = [ts * d[k] + np.float32(o[k]) for k in range(3)]
        pool = np.zeros(t.shape, np.float32)
        r2 = np.float32(LAMP_RADIUS_M**2)
        for lamp in near:
            dist2 = np.square(pts[0] - lamp[0])
            dist2 += np.square(pts[1] - lamp[1])
            dist2 += np.square(pts[2] - lamp[2])
            pool += np.square(r2 / (dist2 + r2))
        pool *= np.float32(LAMP_POWER)
        pool[~seen] = 0.0
        return np.minimum(pool, np.float32(1.0))

    def _expose(self, col: np.ndarray, i: int, hits: FrameHits | None = None) -> np.ndarray:
        """Planar (3, H * W) colours in [0, 1] -> (H, W, 3) uint8: contrast, gain, sensor noise, rounding.

        With a ``light`` severity, gain and contrast rise towards 1 inside the lamps' pools
        (:meth:`lamp_light`): value = 255 g (0.5 + c (col - 0.5)), g = gain + (1 - gain) pool,
        c = contrast + (1 - contrast) pool.
        """
        p = self.params
        if p.light_severity is not None and hits is not None and len(self.scene.lamps):
            pool = self.lamp_light(hits)
            g = np.float32(p.light_gain) + np.float32(1.0 - p.light_gain) * pool
            c = np.float32(p.contrast) + np.float32(1.0 - p.contrast) * pool
            scale = np.float32(255.0) * g * c
            offset = np.float32(255.0 * 0.5) * g * (np.float32(1.0) - c) + np.float32(0.5)
            col *= scale
            col += offset
        else:
            # value = 255 gain (0.5 + contrast (col - 0.5)) + 0.5 (the + 0.5 rounds on truncation), one affine op.
            scale = 255.0 * p.light_gain * p.contrast
            offset = 255.0 * p.light_gain * 0.5 * (1.0 - p.contrast) + 0.5
            col *= np.float32(scale)
            col += np.float32(offset)
        if p.noise_sigma > 0:
            n = col.size
            raw = Stream(self.spec.seed, f"sensor-noise/{i}").bytes_u8(2 * n)
            # Sum of two independent uniform bytes: triangular, mean 255, standard deviation 104.1.
            noise = raw[:n].astype(np.float32)
            noise += raw[n:]
            noise -= np.float32(255.0)
            noise *= np.float32(p.noise_sigma * 255.0 / _TRIANGULAR_STD)
            col += noise.reshape(col.shape)
        np.clip(col, 0.0, 255.0, out=col)
        h, w = self.spec.height, self.spec.width
        planes = [plane.astype(np.uint8).reshape(h, w) for plane in col]
        return cv2.merge(planes)


@functools.lru_cache(maxsize=4)
def get_world(spec: SyntheticWorldSpec) -> SyntheticWorld:
    """The (cached) :class:`SyntheticWorld` of ``spec``."""
    if not isinstance(spec, SyntheticWorldSpec):
        raise InvalidInputError(f"expected a SyntheticWorldSpec; got {type(spec).__name__}")
    return SyntheticWorld(spec)


def _spec(spec) -> SyntheticWorldSpec:
    if isinstance(spec, str):
        return parse_synthetic_url(spec)
    if not isinstance(spec, SyntheticWorldSpec):
        raise InvalidInputError(f"expected a SyntheticWorldSpec or a synthetic:// URL; got {type(spec).__name__}")
    return spec


def render_frame(spec: SyntheticWorldSpec | str, i: int, return_hits: bool = False):
    """Frame ``i`` of ``spec`` (or of a ``synthetic://`` URL): (H, W, 3) RGB uint8, equirectangular.

    With ``return_hits``, also the ray caster's per-pixel buffers
    (:class:`~orbit_dataset.synthetic.raycast.FrameHits`: distances, primitive ids, world ray
    directions; ``.points()`` gives the (H, W, 3) world hit points in metres).
    """
    return get_world(_spec(spec)).render(i, return_hits=return_hits)


def iter_frames(spec: SyntheticWorldSpec | str, start: int = 0, stop: int | None = None) -> Iterator[np.ndarray]:
    """Yield frames ``start .. stop - 1`` (default: all) as (H, W, 3) RGB uint8 arrays."""
    world = get_world(_spec(spec))
    stop = world.spec.n_frames if stop is None else stop
    for i in range(start, stop):
        yield world.render(i)


def trajectory(spec: SyntheticWorldSpec | str) -> tuple[np.ndarray, np.ndarray]:
    """Exact ground truth: (timestamps (N,) seconds, world_from_rig (N, 4, 4) metres)."""
    return _trajectory(_spec(spec))


def scene_points(spec: SyntheticWorldSpec | str) -> np.ndarray:
    """(M, 3) world centres (metres) of the scene's marker discs (white disc, black ring).

    Every marker lies on a flat, street-facing box face; :attr:`Scene.markers` and
    :attr:`Scene.box_corners` of ``get_world(spec).scene`` give more known points.
    """
    return get_world(_spec(spec)).scene.markers.copy()


@dataclass(frozen=True)
class LocatedPoints:
    """Where the renderer's own ray hits see given world points in one frame.

    Attributes:
        uv: (M, 2) sub-pixel equirectangular coordinates (integer = pixel centre) at which the
            interpolated hit-point buffer equals the point (NaN if not found).
        residual_m: (M,) distance (metres) between the point and the interpolated hit point there.
        visible: (M,) bool: the point is the first surface hit along that ray, on a smooth patch.
    """

    uv: np.ndarray
    residual_m: np.ndarray
    visible: np.ndarray


def locate_scene_points(spec: SyntheticWorldSpec | str, i: int, points: np.ndarray) -> LocatedPoints:
    """Find world points in frame ``i`` from the renderer's own buffers, not from the projection formula.

    For each (M, 3) point X: the pixel whose world ray (the ray caster's direction buffer) points
    closest to X, then sub-pixel refinement: the hit-point buffer P(u, v) around that pixel is
    modelled to second order from its 3 x 3 neighbourhood (central differences) and
    ``P(u + du, v + dv) = X`` is solved by Gauss-Newton; this is repeated from the nearest pixel
    while the solution leaves the centre pixel. A point counts as visible when the model reaches
    it to within 2% of the pixel footprint on a patch of one primitive (so it is the first hit).
    """
    world = get_world(_spec(spec))
    hits = world.hits(i)
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    h, w = world.spec.height, world.spec.width
    hp = hits.points()
    dirs = hits.dirs.reshape(3, -1).astype(np.float64)
    uv = np.full((len(pts), 2), np.nan)
    res = np.full(len(pts), np.inf)
    vis = np.zeros(len(pts), bool)
    for m, x in enumerate(pts):
        rel = x - hits.origin
        k = int(np.argmax((rel / np.linalg.norm(rel)) @ dirs))
        r, c = divmod(k, w)
        for _ in range(4):
            if not 1 <= r < h - 1:
                break
            cols = [(c - 1) % w, c, (c + 1) % w]
            patch = hp[r - 1 : r + 2][:, cols]  # (3, 3, 3): rows v-1..v+1, columns u-1..u+1
            if not np.all(np.isfinite(patch)) or np.unique(hits.prim[r - 1 : r + 2][:, cols]).size != 1:
                break
            p0 = patch[1, 1]
            ju, jv = (patch[1, 2] - patch[1, 0]) / 2, (patch[2, 1] - patch[0, 1]) / 2
            huu = patch[1, 2] - 2 * p0 + patch[1, 0]
            hvv = patch[2, 1] - 2 * p0 + patch[0, 1]
            huv = (patch[2, 2] - patch[2, 0] - patch[0, 2] + patch[0, 0]) / 4
            delta = np.linalg.lstsq(np.stack([ju, jv], axis=1), x - p0, rcond=None)[0]
            for _ in range(5):
                du, dv = delta
                model = p0 + ju * du + jv * dv + 0.5 * huu * du * du + 0.5 * hvv * dv * dv + huv * du * dv
                jac = np.stack([ju + huu * du + huv * dv, jv + hvv * dv + huv * du], axis=1)
                delta = delta - np.linalg.lstsq(jac, model - x, rcond=None)[0]
            if np.all(np.abs(delta) <= 0.5):
                du, dv = delta
                model = p0 + ju * du + jv * dv + 0.5 * huu * du * du + 0.5 * hvv * dv * dv + huv * du * dv
                uv[m] = (c + du, r + dv)
                res[m] = float(np.linalg.norm(model - x))
                footprint = float(np.linalg.norm(ju) + np.linalg.norm(jv))
                vis[m] = res[m] < 0.02 * footprint + 1e-4
                break
            c = int(round(c + delta[0])) % w
            r = int(round(r + delta[1]))
    return LocatedPoints(uv, res, vis)
