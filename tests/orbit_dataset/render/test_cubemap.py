"""orbit_dataset.render.cubemap against FFmpeg's own ``v360`` filter (PyAV's bundled FFmpeg) and known answers.

Evidence this code did not produce:

* the EAC frames and their back-conversions are made by FFmpeg (``v360=input=e:output=eac``
  and ``input=eac:output=e``) from a real panorama (pannellum's example, ../shared);
* FFmpeg's *geometry* is read exactly by running ``v360`` on 16-bit coordinate ramps: each
  output pixel then holds the input position FFmpeg sampled (bilinear interpolation of a
  linear ramp returns the position itself), which our maps must reproduce;
* the face centres follow from the conventions' longitude/latitude formula, written out
  again here.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from orbit_dataset.errors import InvalidInputError
from orbit_dataset.render.cubemap import (
    EAC_PAD_PX,
    FACE_CELLS,
    eac_face_size,
    eac_from_equirect,
    eac_maps,
    eac_pixels_from_rays,
    eac_size,
    equirect_from_eac,
    equirect_maps,
    rays_from_eac_pixels,
)
from tests.support.ffmpeg_v360 import v360


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2)
    return float(10 * np.log10(255.0 ** 2 / mse))


RAMP_SCALE = 32  # 1/32 pixel resolution in 16 bits (positions below 2048)


def ffmpeg_sample_positions(in_w: int, in_h: int, args: str) -> tuple[np.ndarray, np.ndarray]:
    """Where FFmpeg's v360 samples its input for every output pixel (x, y in input pixels)."""
    xx, yy = np.meshgrid(np.arange(in_w), np.arange(in_h))
    fx = v360((xx * RAMP_SCALE).astype(np.uint16), args, "gray16le").astype(np.float64) / RAMP_SCALE
    fy = v360((yy * RAMP_SCALE).astype(np.uint16), args, "gray16le").astype(np.float64) / RAMP_SCALE
    return fx, fy


@pytest.fixture(scope="module")
def pano(real360):
    img = cv2.imread(str(real360("pannellum_examplepano.jpg")), cv2.IMREAD_COLOR)[:, :, ::-1]
    return np.ascontiguousarray(cv2.resize(img, (2048, 1024), interpolation=cv2.INTER_AREA))


def test_eac_to_equirect_maps_are_ffmpegs_geometry():
    face, w = 128, 1024
    fx, fy = ffmpeg_sample_positions(3 * face, 2 * face, f"input=eac:output=e:w={w}:h={w // 2}")
    mx, my = eac_maps(face, w)
    dx, dy = np.abs(fx - mx), np.abs(fy - my)
    # Same positions to a few hundredths of a pixel everywhere (FFmpeg computes in float32).
    assert np.percentile(dx, 99.9) < 0.1 and np.percentile(dy, 99.9) < 0.1
    assert dx.max() < 0.5 and dy.max() < 0.5


def test_equirect_to_eac_maps_match_ffmpeg_within_its_half_pixel():
    face, w = 128, 1024
    fx, fy = ffmpeg_sample_positions(w, w // 2, f"input=e:output=eac:w={3 * face}:h={2 * face}")
    mx, my = equirect_maps(w, w // 2, face)
    mx = mx - 1.0  # our map reads an image widened by one wrapped column
    dx = np.abs(fx - mx)
    dx = np.minimum(dx, np.abs(dx - w))  # the 180-degree meridian: u = -0.5 and W - 0.5 are one column
    dy = np.abs(fy - my)
    # FFmpeg's equirectangular *sampling* puts pixel centres up to half a pixel from the
    # conventions' (its eac -> e direction above agrees to 0.1 px); nothing more differs.
    assert np.percentile(dx, 99) < 0.55 and np.percentile(dy, 99) < 0.55
    assert np.median(dx) < 0.3 and np.median(dy) < 0.3


def test_real_panorama_round_trip_through_ffmpeg_eac(pano):
    face = 256
    eac_ff = v360(pano, f"input=e:output=eac:w={3 * face}:h={2 * face}")
    ref = cv2.resize(pano, (1024, 512), interpolation=cv2.INTER_AREA)
    ours = equirect_from_eac(eac_ff, 1024)
    theirs = v360(eac_ff, "input=eac:output=e:w=1024:h=512")
    assert ours.shape == (512, 1024, 3)
    # Same samples, both bilinear: our conversion of FFmpeg's EAC equals FFmpeg's own (measured 52 dB).
    assert psnr(ours, theirs) > 45
    # Against the original the EAC round trip loses what any resampling loses: FFmpeg's own
    # round trip is the yardstick (measured 29.1 dB for both); a wrong face or rotation gives ~12 dB.
    assert psnr(ours, ref) > psnr(theirs, ref) - 0.5 and psnr(ours, ref) > 26
    # Our inverse against FFmpeg's EAC of the same panorama (measured 34 dB; FFmpeg's half pixel).
    assert psnr(eac_from_equirect(pano, face), eac_ff) > 31


def _axis_image(w: int, h: int, axis: np.ndarray, sigma_deg: float = 3.0) -> np.ndarray:
    """A gray equirect image, bright around one rig direction (conventions' formula, written out)."""
    u, v = np.meshgrid(np.arange(w), np.arange(h))
    lon = 2 * np.pi * ((u + 0.5) / w - 0.5)
    lat = np.pi * (0.5 - (v + 0.5) / h)
    rays = np.stack([np.cos(lat) * np.sin(lon), -np.sin(lat), np.cos(lat) * np.cos(lon)], axis=-1)
    ang = np.degrees(np.arccos(np.clip(rays @ axis, -1, 1)))
    img = (255 * np.exp(-0.5 * (ang / sigma_deg) ** 2)).astype(np.uint8)
    return np.repeat(img[..., None], 3, axis=2)


FACE_AXES = {"front": (0, 0, 1), "back": (0, 0, -1), "right": (1, 0, 0), "left": (-1, 0, 0),
             "up": (0, -1, 0), "down": (0, 1, 0)}


def _centroid(img: np.ndarray) -> tuple[float, float]:
    g = img[..., 0].astype(np.float64)
    g = np.where(g > 40, g, 0)
    yy, xx = np.mgrid[0 : g.shape[0], 0 : g.shape[1]]
    return float((g * xx).sum() / g.sum()), float((g * yy).sum() / g.sum())


@pytest.mark.parametrize("name", list(FACE_AXES))
def test_face_centres_land_where_ffmpeg_puts_them(name):
    face, w = 64, 512
    axis = np.array(FACE_AXES[name], dtype=np.float64)
    col, row = FACE_CELLS[name]
    # FFmpeg's layout: 2 pad pixels at the frame's left and right edges and above and below each
    # row, so the faces are (3F - 4) / 3 wide; a face centre is at the middle of its share.
    centre = ((col + 0.5) * (3 * face - 2 * EAC_PAD_PX) / 3 + EAC_PAD_PX - 0.5, (row + 0.5) * face - 0.5)
    img = _axis_image(w, w // 2, axis)
    for eac in (v360(img, f"input=e:output=eac:w={3 * face}:h={2 * face}"), eac_from_equirect(img, face)):
        cx, cy = _centroid(eac)
        assert abs(cx - centre[0]) < 0.6 and abs(cy - centre[1]) < 0.6
    x, y = eac_pixels_from_rays(axis, face)
    assert (float(x), float(y)) == pytest.approx(centre, abs=1e-9)
    # and back: the face centre pixel is that direction; equirect of it is lon/lat of the axis.
    np.testing.assert_allclose(rays_from_eac_pixels(np.array(centre[0]), np.array(centre[1]), face), axis, atol=1e-12)


def test_known_answers_in_the_equirect_maps():
    face = 64
    w, h = 4 * face, 2 * face
    mx, my = eac_maps(face, w)
    # lon 0, lat 0 sits between the four middle pixels: their mean position is the front cell's centre.
    assert mx[h // 2 - 1 : h // 2 + 1, w // 2 - 1 : w // 2 + 1].mean() == pytest.approx(1.5 * face - 0.5, abs=1e-3)
    assert my[h // 2 - 1 : h // 2 + 1, w // 2 - 1 : w // 2 + 1].mean() == pytest.approx(0.5 * face - 0.5, abs=1e-3)
    # The top row of the equirect (lat ~ +90) reads the up cell (column 2, row 1), the bottom row the down cell.
    assert np.all((mx[0] > 2 * face) & (my[0] > face)) and np.all((mx[-1] < face) & (my[-1] > face))
    # Longitude +90 (u = 3W/4 - 0.5) on the equator reads the right face's centre column
    # (the face spans [2, 3F - 2] horizontally split in three: its centre is 2.5 (3F - 4) / 3 + 2 - 0.5).
    u = 3 * w // 4
    assert mx[h // 2 - 1 : h // 2 + 1, u - 1 : u + 1].mean() == pytest.approx(2.5 * (3 * face - 4) / 3 + 1.5, abs=0.01)


def test_ray_round_trips():
    rng = np.random.default_rng(0)
    rays = rng.normal(size=(20000, 3))
    rays /= np.linalg.norm(rays, axis=1, keepdims=True)
    for face in (8, 64, 1280):
        x, y = eac_pixels_from_rays(rays, face)
        np.testing.assert_allclose(rays_from_eac_pixels(x, y, face), rays, atol=1e-9)
        # Every ray lands inside a face, never in the padding.
        ew, eh = eac_size(face)
        assert x.min() >= EAC_PAD_PX - 0.5 - 1e-9 and x.max() <= ew - EAC_PAD_PX - 0.5 + 1e-9
        assert y.min() >= EAC_PAD_PX - 0.5 - 1e-9 and y.max() <= eh - EAC_PAD_PX - 0.5 + 1e-9
    # Pixel -> ray -> pixel for the interior pixels of a frame.
    face = 32
    yy, xx = np.mgrid[0 : 2 * face, 2 : 3 * face - 2].astype(np.float64)
    inner = ((yy % face) >= 2) & ((yy % face) < face - 2)
    x, y = eac_pixels_from_rays(rays_from_eac_pixels(xx[inner], yy[inner], face), face)
    np.testing.assert_allclose(x, xx[inner], atol=1e-9)
    np.testing.assert_allclose(y, yy[inner], atol=1e-9)


def test_sizes_validation_and_cache():
    assert eac_size(64) == (192, 128) and eac_face_size(192, 128) == 64
    assert eac_face_size(3840, 2560) == 1280 and eac_face_size(256, 128) is None and eac_face_size(64, 384) is None
    with pytest.raises(InvalidInputError, match="3F x 2F"):
        equirect_from_eac(np.zeros((128, 256, 3), np.uint8))
    with pytest.raises(InvalidInputError, match="at least 2x2"):
        eac_from_equirect(np.zeros((1, 192, 3), np.uint8), 64)
    assert eac_from_equirect(np.zeros((108, 192, 3), np.uint8), 64).shape == (128, 192, 3)  # 16:9-stretched
    with pytest.raises(InvalidInputError, match="even"):
        eac_maps(64, 255)
    a = eac_maps(64, 256)
    assert eac_maps(64, 256) is a and not a[0].flags.writeable and a[0].shape == (128, 256)
    assert equirect_from_eac(np.zeros((128, 192), np.uint8)).shape == (128, 256)  # default width 4F, gray ok
