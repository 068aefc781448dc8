"""The one place where orbit-dataset's geometric conventions are declared.

Every other module imports these constants and helpers instead of restating
them; ``docs/conventions.md`` quotes :data:`CONVENTIONS` verbatim (a test keeps the
two in sync).

Frames and naming
-----------------
A transform named ``a_from_b`` maps coordinates in frame *b* to frame *a*:
``x_a = a_from_b @ x_b``. Transforms compose by matching names:
``c_from_a = c_from_b @ b_from_a``.
"""

from __future__ import annotations

import math

import numpy as np

#: The text quoted in docs/conventions.md.
CONVENTIONS = """\
- Poses are `world_from_camera`: a 4x4 matrix [R | t; 0 0 0 1] that maps a point
  in camera coordinates to world coordinates, x_world = R @ x_cam + t. The camera
  centre in the world is t. Transforms are named `a_from_b` and compose as
  `c_from_a = c_from_b @ b_from_a`.
- Units: metres for translations, seconds for time, degrees for every angle a
  user types or reads in metadata (yaw, pitch, roll, HFOV); radians inside the
  metrics (RPE-r is built from angles in radians, as eq. 3's acos gives them).
- Camera axes (OpenCV / COLMAP): +x right, +y down, +z forward (the viewing
  direction). The 360 rig frame uses the same axes: +z is the centre of the
  equirectangular image (longitude 0), +x is longitude +90 deg, -y is up (the
  north pole).
- Intrinsics K = [[f, 0, cx], [0, f, cy], [0, 0, 1]] with square pixels,
  f = (W / 2) / tan(HFOV / 2). Pixel centres sit at integer coordinates: the
  centre of the top-left pixel is (0, 0) and the image spans [-0.5, W - 0.5], so
  cx = (W - 1) / 2 and cy = (H - 1) / 2.
- Equirectangular images are W x H stored pixels of the whole sphere, whatever
  their ratio: longitude spans the stored width and latitude the stored height
  (2:1 has square sampling, W / (2 pi) = H / pi pixels per radian; a sphere
  stretched to 16:9 such as 1920 x 1080, or 640 x 322 with a non-square sample
  aspect, is the same mapping with other sampling rates; the sample aspect ratio
  a container declares is ignored). Pixel (u, v) (integer = pixel
  centre) has longitude lon = 2*pi * ((u + 0.5) / W - 0.5) in [-pi, pi) and
  latitude lat = pi * (0.5 - (v + 0.5) / H) in (-pi/2, pi/2), positive up.
  Its unit ray in the rig frame is
  d = (cos(lat) sin(lon), -sin(lat), cos(lat) cos(lon)).
  Longitude grows to the right of the image; column u = W/2 - 0.5 (between the
  two middle columns) is lon = 0; the left and right image edges are lon = -180
  and +180 deg, the same meridian.
- A perspective view cut from a rig frame is `rig_from_view`, built from yaw,
  pitch and roll in degrees as the intrinsic rotation sequence Y-X-Z:
  rig_from_view = Ry(yaw) @ Rx(pitch) @ Rz(roll) (scipy:
  Rotation.from_euler("YXZ", [yaw, pitch, roll], degrees=True)).
  yaw > 0 turns right (towards +x, its optical axis points at lon = yaw),
  pitch > 0 looks up (the optical axis is at lat = pitch), roll > 0 turns the
  camera clockwise about its optical axis as seen from behind it (the image
  content turns counter-clockwise). yaw = pitch = roll = 0 is the identity.
- A view's pose is world_from_camera = world_from_rig @ rig_from_view
  (rig_from_view as a 4x4 with zero translation: all views share the rig centre).
- Quaternions are scalar-last (x, y, z, w), as in scipy and the TUM format, with
  w >= 0. COLMAP files store (w, x, y, z) and are converted on read and write.
- COLMAP: cam_from_world = inverse(world_from_camera); COLMAP puts pixel centres
  at +0.5 (top-left pixel centre is (0.5, 0.5)), so cx_colmap = cx + 0.5 and
  cy_colmap = cy + 0.5.
- OpenGL / nerfstudio / Blender cameras use +x right, +y up, +z backward:
  world_from_camera_gl = world_from_camera @ diag(1, -1, -1, 1). nerfstudio's
  transforms.json takes COLMAP's principal point (pixel centres at +0.5).
"""

#: The one projection a source is rendered from: the whole sphere, longitude across the stored
#: width and latitude down the stored height (any W x H; see :data:`CONVENTIONS`).
EQUIRECTANGULAR = "equirectangular"


def equirect_pixels_per_radian(width: int, height: int) -> tuple[float, float]:
    """Sampling rates of a W x H equirectangular image: (pixels per radian of longitude
    ``W / (2 pi)``, pixels per radian of latitude ``H / pi``); equal only for W = 2H.

    Along a parallel at latitude ``lat`` one radian of arc spans ``W / (2 pi cos(lat))`` pixels."""
    return width / (2.0 * math.pi), height / math.pi


#: Intrinsic Euler sequence for (yaw, pitch, roll), as scipy spells it.
EULER_SEQUENCE = "YXZ"

#: Quaternion component order used everywhere in the package.
QUATERNION_ORDER = ("x", "y", "z", "w")

#: Pixel-centre offset of K relative to COLMAP's (COLMAP = ours + 0.5).
COLMAP_PIXEL_OFFSET = 0.5

#: Change of camera axes OpenCV (x right, y down, z forward) <-> OpenGL
#: (x right, y up, z backward). It is its own inverse.
CV_FROM_GL = np.diag([1.0, -1.0, -1.0, 1.0])
GL_FROM_CV = CV_FROM_GL

#: Orientation inside the rig of the four 120-degree "cube faces" that the
#: paper uses for rig SfM, as (yaw, pitch, roll) in degrees.
CUBE_FACES: dict[str, tuple[float, float, float]] = {
    "front": (0.0, 0.0, 0.0),
    "right": (90.0, 0.0, 0.0),
    "back": (180.0, 0.0, 0.0),
    "left": (270.0, 0.0, 0.0),
}

#: Horizontal field of view of the paper's rig cube faces, in degrees.
CUBE_FACE_HFOV_DEG = 120.0

#: What to tell someone whose "rotation" has determinant -1 (a reflection): the fix, in the
#: terms of the conventions above.
REFLECTION_ADVICE = (
    "a reflection, not a rotation, most likely one flipped axis (a left-handed world or another "
    "camera axis convention, e.g. OpenGL's without the diag(1, -1, -1, 1) flip); give right-handed "
    "world_from_camera poses with OpenCV camera axes (x right, y down, z forward), as "
    "orbit_dataset.conventions declares"
)


def world_from_camera_gl(world_from_camera: np.ndarray) -> np.ndarray:
    """Convert OpenCV-axes poses to OpenGL/nerfstudio camera axes.

    Args:
        world_from_camera: (..., 4, 4) poses, OpenCV camera axes.

    Returns:
        (..., 4, 4) poses whose camera axes are x right, y up, z backward.
    """
    return np.asarray(world_from_camera, dtype=np.float64) @ CV_FROM_GL


def world_from_camera_cv(world_from_camera_gl_: np.ndarray) -> np.ndarray:
    """Inverse of :func:`world_from_camera_gl` (OpenGL axes -> OpenCV axes)."""
    return np.asarray(world_from_camera_gl_, dtype=np.float64) @ GL_FROM_CV


def colmap_principal_point(cx: float, cy: float) -> tuple[float, float]:
    """Principal point in COLMAP's pixel convention (centres at +0.5)."""
    return cx + COLMAP_PIXEL_OFFSET, cy + COLMAP_PIXEL_OFFSET


def quaternion_wxyz_from_xyzw(q: np.ndarray) -> np.ndarray:
    """Reorder (..., 4) quaternions from (x, y, z, w) to COLMAP's (w, x, y, z)."""
    q = np.asarray(q, dtype=np.float64)
    return np.concatenate([q[..., 3:4], q[..., :3]], axis=-1)


def quaternion_xyzw_from_wxyz(q: np.ndarray) -> np.ndarray:
    """Reorder (..., 4) quaternions from COLMAP's (w, x, y, z) to (x, y, z, w)."""
    q = np.asarray(q, dtype=np.float64)
    return np.concatenate([q[..., 1:4], q[..., 0:1]], axis=-1)
