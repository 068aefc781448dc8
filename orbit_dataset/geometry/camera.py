"""Camera geometry: intrinsics, pixel <-> ray maps, view poses, rig cube faces.

Pure numpy; conventions from :mod:`orbit_dataset.conventions`:
    * camera and rig axes: +x right, +y down, +z forward;
    * K has square pixels and pixel centres at integer coordinates
      (top-left pixel centre = (0, 0)), so cx = (W - 1) / 2, cy = (H - 1) / 2;
    * equirectangular pixel (u, v) -> lon = 2 pi ((u + 0.5) / W - 0.5),
      lat = pi (0.5 - (v + 0.5) / H); ray = (cos lat sin lon, -sin lat, cos lat cos lon);
    * ``world_from_camera = world_from_rig @ rig_from_view``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from orbit_dataset.conventions import CUBE_FACE_HFOV_DEG, CUBE_FACES
from orbit_dataset.errors import ConventionError, InvalidInputError
from orbit_dataset.geometry.rotations import check_pose, check_rotation, make_pose, rotation_from_ypr

#: Range of horizontal fields of view the renderer supports, degrees.
MIN_HFOV_DEG = 1.0
MAX_HFOV_DEG = 179.0


def _check_size(width, height, what: str = "image") -> tuple[int, int]:
    if int(width) != width or int(height) != height or width <= 0 or height <= 0:
        raise InvalidInputError(f"{what} size must be positive integers; got {width}x{height}")
    return int(width), int(height)


def intrinsics_from_hfov(width: int, height: int, hfov_deg: float) -> np.ndarray:
    """Pinhole intrinsics with square pixels from image size and horizontal FOV.

    Args:
        width, height: image size in pixels.
        hfov_deg: horizontal field of view in degrees, in (0, 180).

    Returns:
        (3, 3) K with f = (W / 2) / tan(HFOV / 2), cx = (W - 1) / 2, cy = (H - 1) / 2
        (pixel centres at integer coordinates; add 0.5 for COLMAP).
    """
    width, height = _check_size(width, height)
    if not (MIN_HFOV_DEG <= float(hfov_deg) <= MAX_HFOV_DEG):
        raise InvalidInputError(
            f"hfov_deg must lie in [{MIN_HFOV_DEG}, {MAX_HFOV_DEG}] degrees; got {hfov_deg!r}"
        )
    f = (width / 2.0) / math.tan(math.radians(hfov_deg) / 2.0)
    return np.array([[f, 0.0, (width - 1) / 2.0], [0.0, f, (height - 1) / 2.0], [0.0, 0.0, 1.0]])


def scale_intrinsics(K: np.ndarray, factor: float) -> np.ndarray:
    """Intrinsics of the same camera imaged at ``factor`` times the resolution.

    With pixel centres at integer coordinates, a pixel coordinate maps as
    u' = (u + 0.5) * factor - 0.5, so f' = f * factor and c' = (c + 0.5) * factor - 0.5.
    ``factor = 0.5`` gives the chroma plane of a 4:2:0 image (centre-sited chroma);
    ``factor = 4`` the 4x4 supersampling grid.
    """
    k = check_intrinsics(K).copy()
    if not factor > 0:
        raise InvalidInputError(f"scale factor must be > 0; got {factor!r}")
    k[0, 0] *= factor
    k[1, 1] *= factor
    k[0, 2] = (k[0, 2] + 0.5) * factor - 0.5
    k[1, 2] = (k[1, 2] + 0.5) * factor - 0.5
    return k


def hfov_from_intrinsics(K: np.ndarray, width: int) -> float:
    """Horizontal field of view in degrees of a K with square pixels."""
    return math.degrees(2.0 * math.atan((width / 2.0) / float(np.asarray(K)[0, 0])))


def vfov_from_intrinsics(K: np.ndarray, height: int) -> float:
    """Vertical field of view in degrees of a K with square pixels."""
    return math.degrees(2.0 * math.atan((height / 2.0) / float(np.asarray(K)[1, 1])))


def check_intrinsics(K, name: str = "K") -> np.ndarray:
    """Return K as float64 (3, 3) after checking it is a valid pinhole matrix."""
    k = np.asarray(K, dtype=np.float64)
    if k.shape != (3, 3) or not np.all(np.isfinite(k)):
        raise ConventionError(f"{name} must be a finite 3x3 matrix; got shape {k.shape}")
    if k[0, 0] <= 0 or k[1, 1] <= 0 or np.any(k[2] != [0.0, 0.0, 1.0]) or k[1, 0] != 0 or k[0, 1] != 0:
        raise ConventionError(f"{name} must be [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0; got {k.tolist()}")
    return k


def pixel_grid(width: int, height: int, dtype=np.float64) -> np.ndarray:
    """(H, W, 2) array of pixel-centre coordinates (u, v) = (column, row)."""
    width, height = _check_size(width, height)
    u, v = np.meshgrid(np.arange(width, dtype=dtype), np.arange(height, dtype=dtype))
    return np.stack([u, v], axis=-1)


def rays_from_pinhole_pixels(uv: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Unit rays in camera coordinates through pixels.

    Args:
        uv: (..., 2) pixel coordinates (integer = pixel centre).
        K: (3, 3) intrinsics.

    Returns:
        (..., 3) unit vectors, z > 0.
    """
    k = check_intrinsics(K)
    uv = np.asarray(uv, dtype=np.float64)
    x = (uv[..., 0] - k[0, 2]) / k[0, 0]
    y = (uv[..., 1] - k[1, 2]) / k[1, 1]
    rays = np.stack([x, y, np.ones_like(x)], axis=-1)
    return rays / np.linalg.norm(rays, axis=-1, keepdims=True)


def pinhole_pixels_from_rays(rays: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Project (..., 3) camera-frame directions or points to (..., 2) pixels.

    Points with z <= 0 (behind the camera) give NaN.
    """
    k = check_intrinsics(K)
    rays = np.asarray(rays, dtype=np.float64)
    z = rays[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        safe = np.where(z > 0, z, np.nan)
        u = k[0, 0] * rays[..., 0] / safe + k[0, 2]
        v = k[1, 1] * rays[..., 1] / safe + k[1, 2]
    return np.stack([u, v], axis=-1)


def rays_from_lonlat(lon: np.ndarray, lat: np.ndarray) -> np.ndarray:
    """Longitude/latitude in radians -> (..., 3) unit rays in the rig frame."""
    lon = np.asarray(lon, dtype=np.float64)
    lat = np.asarray(lat, dtype=np.float64)
    c = np.cos(lat)
    return np.stack([c * np.sin(lon), -np.sin(lat), c * np.cos(lon)], axis=-1)


def lonlat_from_rays(rays: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(..., 3) rig-frame directions (any length > 0) -> (lon in [-pi, pi], lat in [-pi/2, pi/2])."""
    rays = np.asarray(rays, dtype=np.float64)
    norm = np.linalg.norm(rays, axis=-1)
    lon = np.arctan2(rays[..., 0], rays[..., 2])
    lat = np.arcsin(np.clip(-rays[..., 1] / norm, -1.0, 1.0))
    return lon, lat


def rays_from_equirect_pixels(uv: np.ndarray, width: int, height: int) -> np.ndarray:
    """(..., 2) equirectangular pixel coordinates -> (..., 3) unit rays in the rig frame."""
    width, height = _check_size(width, height, "equirectangular image")
    uv = np.asarray(uv, dtype=np.float64)
    lon = 2.0 * np.pi * ((uv[..., 0] + 0.5) / width - 0.5)
    lat = np.pi * (0.5 - (uv[..., 1] + 0.5) / height)
    return rays_from_lonlat(lon, lat)


def equirect_pixels_from_rays(rays: np.ndarray, width: int, height: int) -> np.ndarray:
    """(..., 3) rig-frame directions -> (..., 2) equirectangular pixel coordinates.

    u lies in [-0.5, W - 0.5] (both ends are the 180-degree meridian), v in [-0.5, H - 0.5].
    """
    width, height = _check_size(width, height, "equirectangular image")
    lon, lat = lonlat_from_rays(rays)
    u = (lon / (2.0 * np.pi) + 0.5) * width - 0.5
    v = (0.5 - lat / np.pi) * height - 0.5
    return np.stack([u, v], axis=-1)


def view_rotation(yaw: float, pitch: float, roll: float) -> np.ndarray:
    """``rig_from_view`` (3, 3) of a view at (yaw, pitch, roll) degrees inside the rig."""
    return rotation_from_ypr(yaw, pitch, roll)


def world_from_camera(world_from_rig: np.ndarray, rig_from_view: np.ndarray) -> np.ndarray:
    """Pose of a perspective view cut from a rig frame.

    Args:
        world_from_rig: (..., 4, 4) rig poses (the 360 camera).
        rig_from_view: (..., 3, 3) view rotations, broadcastable against the rig poses.

    Returns:
        (..., 4, 4) ``world_from_camera = world_from_rig @ rig_from_view`` (the view
        shares the rig's centre).
    """
    wr = check_pose(world_from_rig, "world_from_rig")
    rv = check_rotation(rig_from_view, "rig_from_view")
    return wr @ make_pose(rv)


@dataclass(frozen=True)
class CubeFace:
    """One of the paper's four overlapping 120-degree rig cameras."""

    name: str
    yaw_deg: float
    pitch_deg: float
    roll_deg: float
    hfov_deg: float = CUBE_FACE_HFOV_DEG

    @property
    def rig_from_view(self) -> np.ndarray:
        """(3, 3) rotation of the face inside the rig."""
        return rotation_from_ypr(self.yaw_deg, self.pitch_deg, self.roll_deg)

    def intrinsics(self, size: int) -> np.ndarray:
        """K of a square ``size`` x ``size`` face image."""
        return intrinsics_from_hfov(size, size, self.hfov_deg)


def cube_faces(hfov_deg: float = CUBE_FACE_HFOV_DEG) -> list[CubeFace]:
    """The front, right, back and left faces (yaw 0, 90, 180, 270 degrees) used for rig SfM."""
    return [CubeFace(name, *ypr, hfov_deg=hfov_deg) for name, ypr in CUBE_FACES.items()]


def minification(src_width: int, out_width: int, hfov_deg: float) -> float:
    """Source pixels per output pixel at the centre of a view (``W_src tan(HFOV/2) / (pi W_out)``)."""
    return src_width * math.tan(math.radians(hfov_deg) / 2.0) / (math.pi * out_width)
