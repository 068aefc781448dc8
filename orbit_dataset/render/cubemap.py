"""Equi-angular cubemap (EAC 3x2, YouTube's layout) <-> equirectangular, as cv2.remap maps.

YouTube serves most 360° videos as an *equi-angular cubemap* in a 3 x 2 layout
unless the equirectangular projection is asked for. A source that arrives in
that layout is converted to the 2:1 equirectangular frames the renderer reads,
with the maps of this module. Pure NumPy + OpenCV (``cv2.remap``); this module
never imports PyAV.

Source followed
---------------
FFmpeg's ``v360`` filter, ``libavfilter/vf_v360.c`` (its ``eac`` input and
output: ``prepare_eac_in``/``prepare_eac_out``, ``eac_to_xyz``, ``xyz_to_eac``),
which implements YouTube's layout; ``tests/test_cubemap.py`` checks these maps
against the ``v360`` filter of PyAV's bundled FFmpeg (``input=e:output=eac`` and
back) on a real panorama.

Layout (an EAC frame of 3F x 2F pixels; F = ``face_size``)
-----------------------------------------------------------
::
    +-------+-------+-------+
    | left  | front | right |     top row: upright, as seen from the rig centre
    +-------+-------+-------+
    | down  | back  |  up   |     bottom row: each face turned a quarter turn
    +-------+-------+-------+

Each cell holds one cube face; in the face's own image axes (``a`` to the
right, ``b`` down, both in [-1, 1] on the face plane at distance 1) the rig ray
``d`` (rig frame of :mod:`orbit_dataset.conventions`: x right, y down, z
forward) is::
    left   d ~ (-1,  b,  a)        down  d ~ (-b,  1, -a)
    front  d ~ ( a,  b,  1)        back  d ~ (-b, -a, -1)
    right  d ~ ( 1,  b, -a)        up    d ~ (-b, -1,  a)

so the top row is one continuous strip (left -> front -> right) and so is the
bottom row (down -> back -> up: the back face has the sky on its right).

Equi-angular warping: a face coordinate ``a`` in [-1, 1] (the tangent of the
angle from the face centre) is stored at the *angle-uniform* position
``s = (2 / pi) * atan(a)`` in [-0.5, 0.5] (so ``a = tan(pi / 2 * s)``): equal
pixel steps are equal steps of angle, unlike a plain cubemap.

Padding: as FFmpeg found by experiment on YouTube files, the 3 x 2 frame keeps a
band of ``pad_px`` = :data:`EAC_PAD_PX` (2) pixels at its left and right edges
and above and below each row (none between faces of one row). The faces span
``(W - 2 pad) / 3`` by ``H / 2 - 2 pad`` pixels; a pad pixel holds the face
continued linearly (``a = 2 s`` for ``|s| > 0.5``, FFmpeg's rule).

Pixel conventions
-----------------
Pixel centres sit at integer coordinates (the top-left pixel's centre is
(0, 0)), as in :mod:`orbit_dataset.conventions`. An EAC pixel with continuous
position ``x`` (in [-0.5, W - 0.5]) lies in column ``c`` of the layout at face
position ``s = 3 (x + 0.5 - pad) / (W - 2 pad) - c - 0.5``; vertically, in row
``r`` at ``t = (y + 0.5 - pad - r H / 2) / (H / 2 - 2 pad) - 0.5``. Equirectangular
pixels follow the conventions exactly: ``lon = 2 pi ((u + 0.5) / W - 0.5)``,
``lat = pi (0.5 - (v + 0.5) / H)``. FFmpeg's own equirectangular sampling puts
pixel centres half a pixel elsewhere; the tests allow for that half pixel.

Shapes
------
``eac_maps(F, out_width)`` -> two float32 (out_width / 2, out_width) maps for
``cv2.remap(eac_frame, map_x, map_y, ...)``, where ``eac_frame`` is (2F, 3F, C).
``equirect_maps(W, H, F)`` -> two float32 (2F, 3F) maps into a (H, W + 2, C)
equirectangular frame widened by one wrapped column on each side
(:func:`eac_from_equirect` does that). Maps are cached per size (read-only arrays).
"""

from __future__ import annotations

import functools

import cv2
import numpy as np

from orbit_dataset.errors import InvalidInputError
from orbit_dataset.geometry.camera import equirect_pixels_from_rays, rays_from_equirect_pixels

#: Pixels of padding around each EAC row (FFmpeg's ``pixel_pad``; YouTube's files).
EAC_PAD_PX = 2.0

#: Layout cell (column, row) of each face.
FACE_CELLS: dict[str, tuple[int, int]] = {
    "left": (0, 0), "front": (1, 0), "right": (2, 0),
    "down": (0, 1), "back": (1, 1), "up": (2, 1),
}


def _face_rays(face: str, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(..., 3) unnormalised rig rays of face image coordinates (a right, b down)."""
    one = np.ones_like(a)
    comps = {
        "left": (-one, b, a), "front": (a, b, one), "right": (one, b, -a),
        "down": (-b, one, -a), "back": (-b, -a, -one), "up": (-b, -one, a),
    }[face]
    return np.stack(comps, axis=-1)


def _check_face_size(face_size) -> int:
    if int(face_size) != face_size or int(face_size) < 8:
        raise InvalidInputError(f"face_size must be an integer >= 8 pixels; got {face_size!r}")
    return int(face_size)


def eac_size(face_size: int) -> tuple[int, int]:
    """(width, height) of an EAC 3x2 frame with cells of ``face_size`` pixels: (3F, 2F)."""
    f = _check_face_size(face_size)
    return 3 * f, 2 * f


def eac_face_size(width: int, height: int) -> int | None:
    """The cell size F of a (3F x 2F) EAC frame, or None when ``width x height`` is not 3:2."""
    if width <= 0 or height <= 0 or 2 * width != 3 * height or width % 3:
        return None
    return width // 3


def eac_pixels_from_rays(rays: np.ndarray, face_size: int, pad_px: float = EAC_PAD_PX) -> tuple[np.ndarray, np.ndarray]:
    """Continuous EAC pixel positions (x, y) of rig rays.

    Args:
        rays: (..., 3) rig rays (any length, not zero).
        face_size: cell size F of the (3F x 2F) EAC frame.
        pad_px: padding of the layout (module docstring).

    Returns:
        x, y: (...) float64 positions, pixel centres at integer coordinates.
    """
    f = _check_face_size(face_size)
    d = np.asarray(rays, dtype=np.float64)
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    ax, ay, az = np.abs(x), np.abs(y), np.abs(z)
    a = np.zeros(x.shape)
    b = np.zeros(x.shape)
    col = np.zeros(x.shape, dtype=np.int64)
    row = np.zeros(x.shape, dtype=np.int64)
    with np.errstate(divide="ignore", invalid="ignore"):
        is_x = (ax >= ay) & (ax >= az)
        is_y = ~is_x & (ay >= az)
        is_z = ~is_x & ~is_y
        # Invert _face_rays: divide by the major component's magnitude.
        cases = (
            (is_x & (x < 0), "left", z / ax, y / ax),
            (is_x & (x >= 0), "right", -z / ax, y / ax),
            (is_z & (z >= 0), "front", x / az, y / az),
            (is_z & (z < 0), "back", -y / az, -x / az),
            (is_y & (y >= 0), "down", -z / ay, -x / ay),
            (is_y & (y < 0), "up", z / ay, -x / ay),
        )
        for mask, face, fa, fb in cases:
            c, r = FACE_CELLS[face]
            a[mask], b[mask], col[mask], row[mask] = fa[mask], fb[mask], c, r
    s = (2.0 / np.pi) * np.arctan(a)
    t = (2.0 / np.pi) * np.arctan(b)
    width, height = 3 * f, 2 * f
    px = (s + 0.5 + col) * (width - 2.0 * pad_px) / 3.0 + pad_px - 0.5
    py = (t + 0.5) * (height / 2.0 - 2.0 * pad_px) + pad_px + row * (height / 2.0) - 0.5
    return px, py


def rays_from_eac_pixels(x: np.ndarray, y: np.ndarray, face_size: int, pad_px: float = EAC_PAD_PX) -> np.ndarray:
    """(..., 3) unit rig rays of EAC pixel positions (inverse of :func:`eac_pixels_from_rays`).

    Args:
        x, y: (...) positions in the (3F x 2F) frame, pixel centres at integers.
        face_size: cell size F; pad_px: padding (module docstring).
    """
    f = _check_face_size(face_size)
    width, height = 3 * f, 2 * f
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    su = 3.0 * (x + 0.5 - pad_px) / (width - 2.0 * pad_px)
    col = np.clip(np.floor(su), 0, 2).astype(np.int64)
    s = su - col - 0.5
    row = np.clip(np.floor((y + 0.5) / (height / 2.0)), 0, 1).astype(np.int64)
    t = (y + 0.5 - pad_px - row * (height / 2.0)) / (height / 2.0 - 2.0 * pad_px) - 0.5
    a = np.where(np.abs(s) <= 0.5, np.tan(np.pi / 2.0 * np.clip(s, -0.5, 0.5)), 2.0 * s)
    b = np.where(np.abs(t) <= 0.5, np.tan(np.pi / 2.0 * np.clip(t, -0.5, 0.5)), 2.0 * t)
    rays = np.zeros(x.shape + (3,))
    for face, (c, r) in FACE_CELLS.items():
        mask = (col == c) & (row == r)
        rays[mask] = _face_rays(face, a[mask], b[mask])
    return rays / np.linalg.norm(rays, axis=-1, keepdims=True)


def _readonly(*arrays):
    for arr in arrays:
        arr.setflags(write=False)
    return arrays


@functools.lru_cache(maxsize=4)
def eac_maps(face_size: int, out_width: int | None = None, pad_px: float = EAC_PAD_PX) -> tuple[np.ndarray, np.ndarray]:
    """Maps for ``cv2.remap`` from an EAC 3x2 frame to a 2:1 equirectangular one.

    Args:
        face_size: cell size F of the input (3F x 2F) EAC frame.
        out_width: equirectangular width W (even; height W / 2). Default 4F: the same
            angular resolution as the cube faces at the equator (4/3 x the EAC width).
        pad_px: padding of the layout (module docstring).

    Returns:
        (map_x, map_y): float32 (W / 2, W) positions in the EAC frame (read-only, cached).
    """
    f = _check_face_size(face_size)
    w = 4 * f if out_width is None else int(out_width)
    if w <= 0 or w % 2:
        raise InvalidInputError(f"out_width must be a positive even number of pixels; got {out_width!r}")
    h = w // 2
    vv, uu = np.mgrid[0:h, 0:w].astype(np.float64)
    rays = rays_from_equirect_pixels(np.stack([uu, vv], axis=-1), w, h)
    px, py = eac_pixels_from_rays(rays, f, pad_px)
    return _readonly(px.astype(np.float32), py.astype(np.float32))


@functools.lru_cache(maxsize=4)
def equirect_maps(width: int, height: int, face_size: int,
                  pad_px: float = EAC_PAD_PX) -> tuple[np.ndarray, np.ndarray]:
    """Maps for ``cv2.remap`` from a W x H equirectangular frame of the whole sphere (any ratio:
    longitude spans W, latitude H), widened by one wrapped column on each side ((H, W + 2, C)),
    to a (2F, 3F) EAC frame (read-only, cached)."""
    f = _check_face_size(face_size)
    if width < 2 or height < 2:
        raise InvalidInputError(f"an equirectangular frame is at least 2x2 pixels; got {width}x{height}")
    ew, eh = eac_size(f)
    yy, xx = np.mgrid[0:eh, 0:ew].astype(np.float64)
    uv = equirect_pixels_from_rays(rays_from_eac_pixels(xx, yy, f, pad_px), width, height)
    return _readonly((uv[..., 0] + 1.0).astype(np.float32), uv[..., 1].astype(np.float32))


def _check_frame(frame, what: str) -> np.ndarray:
    img = np.asarray(frame)
    if img.dtype != np.uint8 or img.ndim not in (2, 3) or (img.ndim == 3 and img.shape[2] not in (1, 3, 4)):
        raise InvalidInputError(f"{what} must be a uint8 (H, W) or (H, W, C) image; got {img.dtype} {img.shape}")
    return img


def equirect_from_eac(frame: np.ndarray, out_width: int | None = None, *, pad_px: float = EAC_PAD_PX,
                    interpolation: int = cv2.INTER_LINEAR) -> np.ndarray:
    """Convert one EAC 3x2 frame to equirectangular.

    Args:
        frame: uint8 (2F, 3F, C) or (2F, 3F) EAC frame.
        out_width: equirectangular width (default 4F); height is half of it.
        pad_px: padding of the layout; interpolation: a cv2 interpolation flag.

    Returns:
        uint8 (W / 2, W, C) (or (W / 2, W)) equirectangular frame.

    Raises:
        InvalidInputError: the frame is not 3:2.
    """
    img = _check_frame(frame, "an EAC frame")
    f = eac_face_size(img.shape[1], img.shape[0])
    if f is None:
        raise InvalidInputError(f"an EAC 3x2 frame is 3F x 2F pixels; got {img.shape[1]}x{img.shape[0]}")
    map_x, map_y = eac_maps(f, out_width, float(pad_px))
    return cv2.remap(img, map_x, map_y, interpolation, borderMode=cv2.BORDER_REPLICATE)


def eac_from_equirect(frame: np.ndarray, face_size: int, *, pad_px: float = EAC_PAD_PX,
                    interpolation: int = cv2.INTER_LINEAR) -> np.ndarray:
    """Convert one equirectangular frame to the EAC 3x2 layout (for tests and fixtures).

    Args:
        frame: uint8 (H, W, C) or (H, W) equirectangular frame of the whole sphere (any W x H).
        face_size: cell size F of the output.
        pad_px: padding of the layout; interpolation: a cv2 interpolation flag.

    Returns:
        uint8 (2F, 3F, C) (or (2F, 3F)) EAC frame.
    """
    img = _check_frame(frame, "an equirectangular frame")
    h, w = img.shape[:2]
    map_x, map_y = equirect_maps(w, h, _check_face_size(face_size), float(pad_px))
    wide = cv2.copyMakeBorder(img, 0, 0, 1, 1, cv2.BORDER_WRAP)
    return cv2.remap(wide, map_x, map_y, interpolation, borderMode=cv2.BORDER_REPLICATE)
