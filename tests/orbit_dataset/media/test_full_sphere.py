"""The full-sphere rule applied to files: generated videos of each layout that is not one whole
sphere are refused (by the frames, or by their spherical metadata) with a typed error naming what
was seen; every storage of the whole sphere, and the real Alcatraz walk in its native 640 x 322
(sample aspect 161:160) storage, is accepted; the override declares it."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from orbit_dataset.errors import NotFullSphereError
from orbit_dataset.geometry.camera import intrinsics_from_hfov
from orbit_dataset.geometry.rotations import rotation_from_ypr
from orbit_dataset.media import projection as P
from orbit_dataset.media.full_sphere import image_projection, require_full_sphere, video_projection
from orbit_dataset.media.video import VideoReader, probe
from orbit_dataset.render import Projector
from tests.support.paths import shared_file
from tests.support.storage_media import add_boxes, encode, not_full_sphere, smooth_panorama, st3d, stored, sv3d_equi

LAYOUT_CAUSE = {"vr180": P.SEAM, "side-by-side": P.SIDE_BY_SIDE, "top-bottom": P.TOP_BOTTOM,
                "cropped-latitude": P.POLE_BOTTOM, "cropped-longitude": P.SEAM}


@pytest.fixture(scope="module")
def pano():
    return smooth_panorama(512)


@pytest.mark.parametrize("name", list(LAYOUT_CAUSE))
def test_each_layout_video_is_refused_naming_what_was_seen(pano, tmp_path, name):
    frame = not_full_sphere(pano)[name]
    codec = "vp9" if name == "top-bottom" else "h264"  # WebM too
    video = encode(tmp_path / f"{name}.{'webm' if codec == 'vp9' else 'mp4'}", [frame] * 3, codec)
    with pytest.raises(NotFullSphereError) as info:
        require_full_sphere(video, what=name)
    e = info.value
    assert isinstance(e, ValueError) and e.status == "not-full-sphere"
    assert LAYOUT_CAUSE[name] in [d.cause for d in e.defects]
    assert name in str(e) and "its frames" in str(e) and "--projection equirectangular" in str(e)
    assert require_full_sphere(video, override="equirectangular").method == "override"


def test_metadata_refuses_vr180_whose_frames_would_not_tell(pano, tmp_path):
    """A whole-sphere-looking frame whose sv3d says VR180 side-by-side: the metadata decides."""
    plain = encode(tmp_path / "plain.mp4", [pano] * 2, "h264")
    tagged = add_boxes(plain, tmp_path / "vr180.mp4", st3d(2) + sv3d_equi(left=0.25, right=0.25))
    with pytest.raises(NotFullSphereError, match=r"spherical metadata.*left-right.*VR180") as info:
        require_full_sphere(tagged)
    assert [d.cause for d in info.value.defects] == [P.STEREO_METADATA, P.CROPPED_METADATA]
    full = add_boxes(plain, tmp_path / "full.mp4", st3d(0) + sv3d_equi())
    assert video_projection(full).method == "metadata" and video_projection(full).full_sphere
    assert video_projection(plain).method == "frames" and video_projection(plain).full_sphere


@pytest.mark.parametrize("size,codec", [((640, 322), "h264"), ((960, 540), "vp9"), ((643, 331), "vp8")])
def test_whole_sphere_storage_kinds_are_accepted(pano, tmp_path, size, codec):
    video = encode(tmp_path / f"v.{'mp4' if codec == 'h264' else 'webm'}", [stored(pano, *size)] * 3, codec)
    d = require_full_sphere(video)
    assert d.full_sphere and d.method == "frames" and d.measures is not None


def test_an_image_is_tested_alone(pano):
    assert image_projection(pano).full_sphere
    d = image_projection(not_full_sphere(pano)["vr180"])
    assert not d.full_sphere and d.defects[0].cause == P.SEAM
    assert image_projection(not_full_sphere(pano)["vr180"], override="equirectangular").full_sphere


def test_the_real_alcatraz_walk_in_its_native_storage():
    """640 x 322 stored with sample aspect 161:160: accepted as the whole sphere by its frames, and
    a view of it equals the view of the same frame converted to 2:1 (640 x 320, cv2.resize): the
    stored rows span the whole 180 deg of latitude, as the conventions say."""
    video = shared_file("real360", "vrview_alcatraz-walk.mp4")
    info = probe(video)
    assert (info.width, info.height) == (640, 322)
    d = require_full_sphere(video, start=0.0, end=4.0)
    assert d.full_sphere and d.method == "frames"
    with VideoReader(video) as r:
        frame = next(r.frames(start=2.0)).data
    converted = cv2.resize(frame, (640, 320), interpolation=cv2.INTER_AREA)
    K = intrinsics_from_hfov(160, 120, 75)
    proj = Projector(K, 160, 120)
    for ypr in [(0.0, 0.0, 0.0), (90.0, -20.0, 0.0), (200.0, 10.0, 5.0)]:
        R = rotation_from_ypr(*ypr)
        a, b = proj.render(frame, R).astype(np.float64), proj.render(converted, R).astype(np.float64)
        psnr = 10 * math.log10(255.0 ** 2 / max(np.mean((a - b) ** 2), 1e-12))
        assert psnr > 35, (ypr, psnr)
    # and read as the wrong mapping (its rows cut to a 2:1 band) the views differ
    band = frame[1:321]
    a = proj.render(band, rotation_from_ypr(0, 60, 0)).astype(np.float64)
    b = proj.render(converted, rotation_from_ypr(0, 60, 0)).astype(np.float64)
    assert np.mean(np.abs(a - b)) > np.mean(np.abs(proj.render(frame, rotation_from_ypr(0, 60, 0)) - b))
