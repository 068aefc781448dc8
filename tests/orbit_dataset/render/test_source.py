"""Any storage of the whole sphere renders the same view: 2:1, stretched to 16:9, 640 x 322 with
a 161:160 sample aspect, an odd size, H.264 in MP4 and VP9/VP8/AV1 in WebM, against the view of the
2:1 original (PSNR >= 35 dB, and the rotation an OpenCV SIFT homography recovers between the two
views within 0.05 deg). Plus the mip level's choice from both axes' sampling."""

from __future__ import annotations

import math
from fractions import Fraction

import cv2
import numpy as np
import pytest

from orbit_dataset.geometry.camera import intrinsics_from_hfov
from orbit_dataset.geometry.rotations import rotation_from_ypr
from orbit_dataset.media.video import VideoReader, probe
from orbit_dataset.render import EquirectSource, Projector
from orbit_dataset.render.maps import MapSampler
from tests.support.storage_media import encode, smooth_panorama, stored

#: (name, stored width, height, codec, sample aspect)
KINDS = [
    ("2:1 h264", 1024, 512, "h264", None),
    ("16:9 h264", 1920, 1080, "h264", None),
    ("640x322 sar 161:160", 640, 322, "h264", Fraction(161, 160)),
    ("odd 643x331 vp9", 643, 331, "vp9", None),
    ("16:9 vp9", 1280, 720, "vp9", None),
    ("2:1 vp8", 960, 480, "vp8", None),
    ("16:9 av1", 1024, 576, "av1", None),
]
#: Views (yaw, pitch, roll) on the textured ground: one rolled, one across the seam (150 +- 37.5 deg).
VIEWS = [(30.0, -15.0, 0.0), (-100.0, -20.0, 10.0), (150.0, -30.0, 0.0)]
W, H, HFOV = 400, 300, 75.0


def psnr(a, b) -> float:
    mse = np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2)
    return 10 * math.log10(255.0 ** 2 / max(mse, 1e-12))


def sift_rotation_deg(a: np.ndarray, b: np.ndarray, K: np.ndarray) -> float:
    """Angle (deg) of the rotation R = K^-1 H K that an OpenCV SIFT homography b -> a implies
    (same K): ratio-tested matches, RANSAC at 1 px, then a least-squares fit on its inliers."""
    sift = cv2.SIFT_create(contrastThreshold=0.01)
    ka, da = sift.detectAndCompute(cv2.cvtColor(a, cv2.COLOR_RGB2GRAY), None)
    kb, db = sift.detectAndCompute(cv2.cvtColor(b, cv2.COLOR_RGB2GRAY), None)
    pairs = cv2.BFMatcher(cv2.NORM_L2).knnMatch(db, da, k=2)
    good = [m for m, n in (p for p in pairs if len(p) == 2) if m.distance < 0.75 * n.distance]
    pb = np.float32([kb[m.queryIdx].pt for m in good])
    pa = np.float32([ka[m.trainIdx].pt for m in good])
    _, inliers = cv2.findHomography(pb, pa, cv2.RANSAC, 1.0)
    inliers = inliers.ravel().astype(bool)
    assert inliers.sum() >= 200, inliers.sum()
    Hm, _ = cv2.findHomography(pb[inliers], pa[inliers], 0)
    R = np.linalg.inv(K) @ Hm @ K
    R /= np.cbrt(np.linalg.det(R))
    U, _, Vt = np.linalg.svd(R)
    R = U @ Vt
    return math.degrees(math.acos(np.clip((np.trace(R) - 1) / 2, -1, 1)))


@pytest.fixture(scope="module")
def original():
    return smooth_panorama(1280)


@pytest.mark.parametrize("name,width,height,codec,sar", KINDS, ids=[k[0] for k in KINDS])
def test_every_storage_kind_renders_the_view_of_the_original(original, tmp_path, name, width, height, codec, sar):
    path = encode(tmp_path / f"v.{'mp4' if codec == 'h264' else 'webm'}", [stored(original, width, height)] * 2,
                  codec, sar)
    info = probe(path)
    assert (info.width, info.height) == (width, height)
    with VideoReader(path) as r:
        frame = next(r.frames()).data
    assert frame.shape == (height, width, 3)
    K = intrinsics_from_hfov(W, H, HFOV)
    proj = Projector(K, W, H)
    src, ref = EquirectSource(frame), EquirectSource(original)
    for ypr in VIEWS:
        R = rotation_from_ypr(*ypr)
        got, want = proj.render(src, R), proj.render(ref, R)
        assert psnr(got, want) >= 35.0, (name, ypr, psnr(got, want))
        assert sift_rotation_deg(want, got, K) <= 0.05, (name, ypr)


def test_a_wrong_mapping_fails_both_checks(original):
    """Positive control: the 16:9 storage read as if its latitude spanned only its middle 2:1
    band (the sphere not stretched, but letterboxed) fails PSNR, and a 0.2 deg turn fails SIFT."""
    K = intrinsics_from_hfov(W, H, HFOV)
    proj = Projector(K, W, H)
    R = rotation_from_ypr(*VIEWS[0])
    want = proj.render(original, R)
    wide = stored(original, 1920, 1080)
    band = wide[(1080 - 960) // 2:(1080 + 960) // 2]
    assert psnr(proj.render(band, R), want) < 30
    turned = proj.render(original, R @ rotation_from_ypr(0.2, 0.0, 0.0))
    assert sift_rotation_deg(want, turned, K) == pytest.approx(0.2, abs=0.03)


def test_mip_level_follows_the_denser_axis():
    """rho = max(W / (2 pi cos lat), H / pi) (cos theta / f): a 16:9-stretched source has more
    rows per radian than columns, so its footprint is set by H / pi at the horizon; 2:1 keeps
    the historical (H / pi) / cos(lat) bit for bit."""
    K = intrinsics_from_hfov(64, 64, 90)
    s = MapSampler(K, 64, 64)
    f = K[0, 0]
    # 1920 x 1080: 305.6 columns and 343.8 rows per radian
    assert s._rho(1.0, 1.0, 1920, 1080) == pytest.approx(1080 / math.pi / f)
    # at 60 deg latitude the parallel is denser: (1920 / 2 pi) / 0.5
    assert s._rho(1.0, 0.5, 1920, 1080) == pytest.approx(1920 / (2 * math.pi) / 0.5 / f)
    cos_lat = np.linspace(0.05, 1.0, 50)
    old = (512 / np.pi) * (np.cos(0.3) / f) / np.maximum(cos_lat, 1e-6)
    np.testing.assert_array_equal(s._rho(np.cos(0.3), cos_lat, 1024, 512), old)
    # a 16:9 source minifies more than the same width at 2:1 when level: the factor sees it
    p = Projector(intrinsics_from_hfov(640, 360, 100), 640, 360)  # f = 268.5 px
    assert p.supersample_factor(1920, src_width=3840) == 1.5  # rho = 611.2 / f = 2.28
    assert p.supersample_factor(2160, src_width=3840) == 2.0  # rho = 687.5 / f = 2.56 > 2.35
