"""Layout of a synthetic world: a winding street of analytic primitives, from the seed.

The scene (all in world metres; x right, y down, z forward, ground y = 0):

* **ground**: the plane y = 0, paved (staggered slabs, cracks, stains, paint);
  snow with the ``texture`` tag; with the ``fluid`` tag a canal of animated
  water fills the left side from 2 m left of the centreline outwards (its bank
  follows the street, :meth:`Scene.is_water`).
* **buildings**: axis-aligned boxes lining both sides of the street, 7-10.5 m
  from its centreline, with textured façades (stone, brick, plaster, windows,
  shop signs, posters). Each carries one **marker**, a white disc with a black
  ring, on its street-facing wall at a known centre (:attr:`Scene.markers`).
  With ``fluid`` the left row stands across the canal, 34-46 m away (with a severity s,
  6 + 40 s m plus 0-12 m); with ``texture`` (no severity) only the right row remains (a
  snowfield and a flat sky fill the other half); with a ``texture`` severity both rows stand
  on the snow, their facades flattened by the shader.
* **props**: crates, kiosks and poles (boxes, some with markers) and balls
  (spheres) 4-5.5 m from the centreline.
* **pedestrians** (``crowd``): people made of three ellipsoids (legs, striped
  torso, head) walking along the street in both directions, each with its own
  lane, speed and gait; they never come closer than 1.5 m to the camera path
  (with ``fluid`` they all walk on the right).
* **sky**: horizon-to-zenith gradient with clouds on a layer 1.5 km up; flat
  overcast with ``texture``. A fixed sun direction gives Lambert shading.
* **ego** (``ego``): a car body rigidly attached to the rig (bonnet ahead and
  below, boot behind), described in the rig frame (:data:`EGO_ELLIPSOIDS_RIG`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from orbit_dataset.synthetic._rand import Stream
from orbit_dataset.synthetic.raycast import EquirectGrid, intersect_ego
from orbit_dataset.synthetic.spec import CROWD_LANES_M, SyntheticWorldSpec
from orbit_dataset.synthetic.trajectory import Road, camera_path, road, timestamps

#: Ego vehicle body in the rig frame (x right, y down, z forward), metres:
#: (centre, semi-axes) of the bonnet and of the boot. The camera (origin) is outside both.
EGO_ELLIPSOIDS_RIG = (
    ((0.0, 1.15, 1.35), (0.95, 0.55, 1.9)),
    ((0.0, 1.2, -1.7), (0.95, 0.55, 1.3)),
)

#: Scale range of the ego body (about the ground point below the camera) that :func:`ego_body` searches:
#: 1 is :data:`EGO_ELLIPSOIDS_RIG` (about 18% of the view); above 1.45 the camera would be inside the bonnet.
EGO_SCALE_RANGE = (0.3, 1.42)


def ego_share(ellipsoids_rig, width: int = 256) -> float:
    """Share of the full 360° view (solid angle) that an ego body covers, on a ``width`` x ``width / 2``
    equirectangular grid of ray directions weighted by cos(latitude)."""
    grid = EquirectGrid(width, width // 2)
    lat = (np.arange(width // 2) + 0.5) / (width // 2) * math.pi - math.pi / 2
    weight = np.repeat(np.cos(lat)[:, None], width, axis=1)
    hit = np.isfinite(intersect_ego(grid.rays, ellipsoids_rig))
    return float(np.sum(weight * hit) / np.sum(weight))


def ego_body(share: float | None, camera_height_m: float):
    """The ego car body (rig frame, (centre, semi-axes) pairs) covering ``share`` of the view.

    ``None``: :data:`EGO_ELLIPSOIDS_RIG` as it is (legacy). Otherwise the body is scaled by ``k``
    about the ground point below the camera, ``(0, camera_height_m, 0)``, with ``k`` found by
    bisection in :data:`EGO_SCALE_RANGE` so that :func:`ego_share` equals ``share`` (a larger body
    seen from the same camera covers more of the view, monotonically).
    """
    if share is None:
        return EGO_ELLIPSOIDS_RIG
    ground = np.array([0.0, camera_height_m, 0.0])

    def scaled(k):
        return tuple((tuple(ground + k * (np.array(c) - ground)), tuple(k * np.array(r))) for c, r in EGO_ELLIPSOIDS_RIG)

    lo, hi = EGO_SCALE_RANGE
    for _ in range(20):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ego_share(scaled(mid)) < share else (lo, mid)
    return scaled(0.5 * (lo + hi))


#: Radius of the white marker disc and outer radius of its black ring, as fractions of
#: the marker radius.
MARKER_RING = 1.8

#: With ``fluid``, the water starts this far (metres) left of the street centreline.
WATER_OFFSET_M = 2.0

#: Height of the cloud layer above the camera, metres.
CLOUD_HEIGHT_M = 1500.0

#: Street lamps of a ``light`` severity: spacing along the street (alternating sides), lateral
#: offset from the centreline and height above the ground, metres.
LAMP_SPACING_M = 20.0
LAMP_LATERAL_M = 4.8
LAMP_HEIGHT_M = 5.0


@dataclass(frozen=True)
class Boxes:
    """Axis-aligned boxes. Arrays have one row per box.

    Attributes:
        lo, hi: (n, 3) corners (min and max), metres.
        tint: (n, 3) colour multiplier of the façade texture.
        tex_offset: (n, 2) offset (metres) into the façade tile.
        marker: (n, 3) marker centre on the box surface (NaN if none).
        marker_radius: (n,) marker disc radius, metres (0 if none).
        is_building: (n,) bool.
    """

    lo: np.ndarray
    hi: np.ndarray
    tint: np.ndarray
    tex_offset: np.ndarray
    marker: np.ndarray
    marker_radius: np.ndarray
    is_building: np.ndarray

    def __len__(self) -> int:
        return self.lo.shape[0]


@dataclass(frozen=True)
class Ellipsoids:
    """Axis-aligned ellipsoids (spheres when the semi-axes are equal).

    Attributes:
        centre: (n, 3) metres; radii: (n, 3) semi-axes, metres;
        colour: (n, 3) RGB albedo in [0, 1]; stripes: (n,) contrast of horizontal stripes (0 = plain).
    """

    centre: np.ndarray
    radii: np.ndarray
    colour: np.ndarray
    stripes: np.ndarray

    def __len__(self) -> int:
        return self.centre.shape[0]


@dataclass(frozen=True)
class Pedestrians:
    """People walking along the street; :meth:`at` gives their ellipsoids at a time.

    Attributes (one row per person): lateral (n,) offset from the centreline (m);
    z0 (n,) start position; velocity (n,) along z (m/s, signed); phase (n,) gait phase;
    step_hz (n,) step frequency; colours (n, 3, 3) legs, torso, head albedo.
    """

    road: Road
    lateral: np.ndarray
    z0: np.ndarray
    velocity: np.ndarray
    phase: np.ndarray
    step_hz: np.ndarray
    colours: np.ndarray

    def __len__(self) -> int:
        return self.lateral.shape[0]

    #: Legs, torso, head: (height of the centre above the ground, semi-axes x, y, z).
    PARTS = ((0.45, 0.17, 0.45, 0.13), (1.18, 0.27, 0.38, 0.17), (1.67, 0.11, 0.13, 0.11))

    def at(self, time_s: float) -> Ellipsoids:
        """Ellipsoids of every person at ``time_s``: rows 3k, 3k+1, 3k+2 = legs, torso, head of person k."""
        n = len(self)
        if n == 0:
            return Ellipsoids(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))
        z = self.z0 + self.velocity * time_s
        x = self.road.x(z) + self.lateral
        bob = 0.035 * np.abs(np.sin(np.pi * self.step_hz * time_s + self.phase))
        centre = np.zeros((n, 3, 3))
        radii = np.zeros((n, 3, 3))
        for j, (hgt, rx, ry, rz) in enumerate(self.PARTS):
            centre[:, j] = np.stack([x, -(hgt + (bob if j else 0.3 * bob)), z], axis=-1)
            radii[:, j] = (rx, ry, rz)
        stripes = np.tile(np.array([0.0, 0.45, 0.0]), n)
        return Ellipsoids(centre.reshape(-1, 3), radii.reshape(-1, 3), self.colours.reshape(-1, 3), stripes)

    def bounding_spheres(self, time_s: float) -> tuple[np.ndarray, float]:
        """((n, 3) centres, radius) of spheres enclosing each whole person at ``time_s``."""
        z = self.z0 + self.velocity * time_s
        x = self.road.x(z) + self.lateral
        return np.stack([x, np.full_like(x, -0.95), z], axis=-1), 0.98


@dataclass(frozen=True)
class Scene:
    """Everything static (and the pedestrians' motion law) of one synthetic world."""

    road: Road
    z_range: tuple[float, float]
    boxes: Boxes
    balls: Ellipsoids
    pedestrians: Pedestrians
    water_offset: float | None
    snow: bool
    flat_sky: bool
    sun: np.ndarray
    ego: bool
    #: (k, 3) world positions of the street lamps (metres); empty unless ``light`` has a severity.
    lamps: np.ndarray = None

    def is_water(self, x, z) -> np.ndarray:
        """Whether ground points (x, z) (metres, any shape) are water: ``x < road.x(z) - water_offset``."""
        if self.water_offset is None:
            return np.zeros(np.shape(x), bool)
        return np.asarray(x) < self.road.x(z) - self.water_offset

    @property
    def markers(self) -> np.ndarray:
        """(m, 3) world centres (metres) of every marker disc."""
        ok = self.boxes.marker_radius > 0
        return self.boxes.marker[ok]

    @property
    def marker_radii(self) -> np.ndarray:
        """(m,) radii (metres) of the marker discs, in the order of :attr:`markers`."""
        return self.boxes.marker_radius[self.boxes.marker_radius > 0]

    @property
    def box_corners(self) -> np.ndarray:
        """(8 n, 3) corners of every box (buildings and props), metres."""
        lo, hi = self.boxes.lo, self.boxes.hi
        sel = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)])
        corners = np.where(sel[None, :, :] == 0, lo[:, None, :], hi[:, None, :])
        return corners.reshape(-1, 3)


def _face_marker(rs: Stream, lo, hi, side: int, radius: float, y_range) -> np.ndarray:
    """Marker centre on the street-facing wall (x = lo_x for side +1, hi_x for side -1)."""
    span = hi[2] - lo[2]
    margin = MARKER_RING * radius + 0.3
    if span < 2 * margin:
        return np.full(3, np.nan)
    z = rs.uniform(lo[2] + margin, hi[2] - margin)
    top = min(y_range[1], (hi[1] - lo[1]) - margin)
    if top <= y_range[0]:
        return np.full(3, np.nan)
    y = -rs.uniform(y_range[0], top)
    x = lo[0] if side > 0 else hi[0]
    return np.array([x, y, z])


def build_scene(spec: SyntheticWorldSpec) -> Scene:
    """Lay out ``spec``'s world (deterministic from ``spec.seed``; see the module docstring)."""
    rd = road(spec)
    path = camera_path(spec)
    cam_z = path.z(timestamps(spec))
    z0, z1 = float(cam_z.min()) - 50.0, float(cam_z.max()) + 90.0
    fluid, snow = spec.has("fluid"), spec.has("texture")
    water_offset = WATER_OFFSET_M if fluid else None

    lo, hi, tint, off, marker, mrad, is_bld = [], [], [], [], [], [], []

    def add_box(b_lo, b_hi, t, o, m, r, bld):
        lo.append(b_lo), hi.append(b_hi), tint.append(t), off.append(o), marker.append(m), mrad.append(r)
        is_bld.append(bld)

    # Legacy texture: buildings on one side only; with a texture severity both rows stand and the
    # severity flattens their contrast instead (the shader).
    sides = (+1,) if snow and spec.texture_severity is None else (+1, -1)
    for side in sides:
        rs = Stream(spec.seed, f"scene/buildings/{side}")
        z = z0
        while z < z1:
            length = rs.uniform(6.0, 16.0)
            zz = np.linspace(z, z + length, 9)
            xs = rd.x(zz)
            depth, height = rs.uniform(6.0, 14.0), rs.uniform(4.0, 18.0)
            if side > 0:
                x_front = float(xs.max()) + rs.uniform(7.0, 10.5)
                b_lo, b_hi = (x_front, -height, z), (x_front + depth, 0.0, z + length)
            else:
                if fluid and spec.fluid_severity is not None:  # the far bank: 4 + 40 s m of water, plus 0-12 m
                    gap = WATER_OFFSET_M + 4.0 + 40.0 * spec.fluid_severity + rs.uniform(0.0, 12.0)
                else:
                    gap = WATER_OFFSET_M + rs.uniform(30.0, 42.0) if fluid else rs.uniform(7.0, 10.5)
                x_front = float(xs.min()) - gap
                b_lo, b_hi = (x_front - depth, -height, z), (x_front, 0.0, z + length)
            b_lo, b_hi = np.array(b_lo), np.array(b_hi)
            t = np.clip(rs.uniform(0.75, 1.2, 3) * rs.uniform(0.85, 1.1), 0.5, 1.3)
            o = np.array([rs.uniform(0.0, 100.0), rs.uniform(height + 0.5, 101.0)])
            radius = 0.3
            add_box(b_lo, b_hi, t, o, _face_marker(rs, b_lo, b_hi, side, radius, (1.2, 4.5)), radius, True)
            z += length + (rs.uniform(2.5, 6.0) if rs.uniform() < 0.35 else 0.25)

    balls_c, balls_r, balls_col = [], [], []
    for side in sides:
        if side < 0 and fluid:
            continue
        rs = Stream(spec.seed, f"scene/props/{side}")
        z = z0 + rs.uniform(0.0, 4.0)
        while z < z1:
            kind = rs.uniform()
            lateral = rs.uniform(4.2, 5.5)
            xc = float(rd.x(z)) + side * lateral
            if kind < 0.35:  # crate / cabinet
                sx, sy, sz = rs.uniform(0.5, 1.2), rs.uniform(0.5, 1.3), rs.uniform(0.5, 1.4)
            elif kind < 0.6:  # kiosk / bus shelter block
                sx, sy, sz = rs.uniform(1.2, 2.2), rs.uniform(2.0, 2.7), rs.uniform(1.5, 3.0)
            elif kind < 0.8:  # pole / bollard
                sx = sz = rs.uniform(0.12, 0.25)
                sy = rs.uniform(1.0, 4.0)
            else:  # ball
                r = rs.uniform(0.3, 0.7)
                balls_c.append((xc + side * r, -r, z))
                balls_r.append((r, r, r))
                balls_col.append(rs.uniform(0.15, 0.95, 3))
                z += rs.uniform(3.0, 7.0)
                continue
            inner = xc if side > 0 else xc - sx
            b_lo, b_hi = np.array([inner, -sy, z - sz / 2]), np.array([inner + sx, 0.0, z + sz / 2])
            t = rs.uniform(0.6, 1.3, 3)
            o = np.array([rs.uniform(0.0, 100.0), rs.uniform(sy + 0.5, 101.0)])
            radius = 0.15 if (sz > 1.0 and sy > 1.0) else 0.0
            m = _face_marker(rs, b_lo, b_hi, side, radius, (0.5, 1.8)) if radius else np.full(3, np.nan)
            if not np.all(np.isfinite(m)):
                radius = 0.0
            add_box(b_lo, b_hi, t, o, m, radius, False)
            z += rs.uniform(3.0, 7.0)

    mr = np.array(mrad, dtype=np.float64)
    mk = np.array(marker, dtype=np.float64)
    mr[~np.all(np.isfinite(mk), axis=1)] = 0.0
    boxes = Boxes(np.array(lo), np.array(hi), np.array(tint), np.array(off), mk, mr, np.array(is_bld))
    balls = Ellipsoids(np.array(balls_c).reshape(-1, 3), np.array(balls_r).reshape(-1, 3),
                       np.array(balls_col).reshape(-1, 3), np.zeros(len(balls_c)))

    n_ped = spec.resolved().n_pedestrians
    ps = Stream(spec.seed, "scene/pedestrians")
    crowd_s = spec.crowd_severity
    lanes = (1.5, 3.5) if crowd_s is None else CROWD_LANES_M
    lateral = ps.signs(n_ped) * ps.uniform(*lanes, n_ped)
    if fluid:  # the left side is the canal: everybody walks on the right
        lateral = np.abs(lateral)
    walk = (0.8, 1.8) if crowd_s is None else (0.6 * (1.0 + crowd_s), 1.2 * (1.0 + crowd_s))
    velocity = ps.signs(n_ped) * ps.uniform(*walk, n_ped)
    zc0, zc1 = float(cam_z.min()), float(cam_z.max())
    pz0 = ps.uniform(zc0 - 15.0, zc1 + 35.0, n_ped)
    colours = np.stack([ps.uniform(0.05, 0.45, (n_ped, 3)), ps.uniform(0.1, 0.95, (n_ped, 3)),
                        np.array([0.85, 0.65, 0.5]) * ps.uniform(0.45, 1.05, (n_ped, 1))], axis=1)
    peds = Pedestrians(rd, lateral, pz0, velocity, ps.uniform(0, 2 * math.pi, n_ped), ps.uniform(1.6, 2.2, n_ped),
                       colours)

    ss = Stream(spec.seed, "scene/sun")
    el, az = math.radians(ss.uniform(30.0, 60.0)), ss.uniform(0.0, 2 * math.pi)
    sun = np.array([math.cos(el) * math.sin(az), -math.sin(el), math.cos(el) * math.cos(az)])
    lamps = np.zeros((0, 3))
    if spec.light_severity is not None:
        zk = np.arange(math.floor(z0 / LAMP_SPACING_M), math.ceil(z1 / LAMP_SPACING_M) + 1) * LAMP_SPACING_M
        side = np.where(np.arange(zk.size) % 2 == 0, 1.0, -1.0)
        if len(sides) == 1:  # one building row (the right): the lamps stand in front of it
            side[:] = 1.0
        lamps = np.stack([rd.x(zk) + side * LAMP_LATERAL_M, np.full(zk.size, -LAMP_HEIGHT_M), zk], axis=-1)
    return Scene(rd, (z0, z1), boxes, balls, peds, water_offset, snow, snow, sun, spec.has("ego"), lamps)
