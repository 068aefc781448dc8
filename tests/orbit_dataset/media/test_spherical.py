"""Spherical metadata read from container boxes: MP4 V2 (st3d, sv3d/equi, cbmp), V1 GSpherical
XML, Matroska Projection/StereoMode; None for files without (the shared real videos)."""

from __future__ import annotations

import av
import numpy as np
import pytest

from orbit_dataset.media.spherical import read_spherical_metadata
from tests.support.paths import shared_file
from tests.support.storage_media import (
    add_boxes,
    add_to_mkv_video,
    encode,
    gspherical_v1,
    mkv_projection,
    mkv_stereo,
    st3d,
    sv3d_cubemap,
    sv3d_equi,
)


@pytest.fixture(scope="module")
def plain(tmp_path_factory):
    d = tmp_path_factory.mktemp("plain")
    rng = np.random.default_rng(0)
    frames = [rng.integers(0, 255, (64, 128, 3), dtype=np.uint8)] * 2
    return encode(d / "plain.mp4", frames, "h264"), encode(d / "plain.webm", frames, "vp9")


def _decodes(path):
    with av.open(str(path)) as c:
        return next(c.decode(video=0)).width


def test_files_without_metadata_give_none(plain):
    assert read_spherical_metadata(plain[0]) is None and read_spherical_metadata(plain[1]) is None
    for name in ("vrview_alcatraz-walk.mp4", "valiant360_overpass-clip.mp4"):
        assert read_spherical_metadata(shared_file("real360", name)) is None


def test_mp4_v2_boxes(plain, tmp_path):
    full = add_boxes(plain[0], tmp_path / "full.mp4", st3d(0) + sv3d_equi())
    assert _decodes(full) == 128  # still a valid MP4
    m = read_spherical_metadata(full)
    assert (m.projection, m.stereo, m.crop, m.box) == ("equirectangular", "mono", (0.0, 0.0, 0.0, 0.0), "sv3d")
    boxes = st3d(2) + sv3d_equi(left=0.25, right=0.25)
    vr180 = read_spherical_metadata(add_boxes(plain[0], tmp_path / "vr180.mp4", boxes))
    assert vr180.stereo == "left-right" and vr180.crop[2:] == pytest.approx((0.25, 0.25), abs=1e-9)
    tb = read_spherical_metadata(add_boxes(plain[0], tmp_path / "tb.mp4", st3d(1)))
    assert (tb.projection, tb.stereo, tb.box) == (None, "top-bottom", "st3d")
    assert read_spherical_metadata(add_boxes(plain[0], tmp_path / "cube.mp4", sv3d_cubemap())).projection == "cubemap"


def test_mp4_v1_xml(plain, tmp_path):
    m = read_spherical_metadata(add_boxes(plain[0], tmp_path / "v1.mp4", track_boxes=gspherical_v1()))
    assert (m.projection, m.stereo, m.box, m.crop) == ("equirectangular", "mono", "GSpherical", (0.0, 0.0, 0.0, 0.0))
    crop = read_spherical_metadata(add_boxes(plain[0], tmp_path / "v1c.mp4", track_boxes=gspherical_v1(
        stereo="top-bottom", crop=(4096, 1024, 4096, 2048, 0, 512))))
    assert crop.stereo == "top-bottom" and crop.crop == pytest.approx((0.25, 0.25, 0.0, 0.0))


def test_matroska_elements(plain, tmp_path):
    m = read_spherical_metadata(add_to_mkv_video(plain[1], tmp_path / "p.webm", mkv_projection(1)))
    assert (m.projection, m.stereo, m.box) == ("equirectangular", None, "matroska")
    sbs = read_spherical_metadata(add_to_mkv_video(plain[1], tmp_path / "s.webm",
                                                   mkv_stereo(1) + mkv_projection(1, (0, 0, 0.25, 0.25))))
    assert sbs.stereo == "left-right" and sbs.crop == pytest.approx((0, 0, 0.25, 0.25))
    cube = add_to_mkv_video(plain[1], tmp_path / "c.webm", mkv_projection(2))
    assert read_spherical_metadata(cube).projection == "cubemap"


def test_garbage_gives_none(tmp_path):
    (tmp_path / "junk.mp4").write_bytes(b"\x00\x00\x00\x10junkjunkjunk" * 3)
    assert read_spherical_metadata(tmp_path / "junk.mp4") is None
    (tmp_path / "empty.mp4").write_bytes(b"")
    assert read_spherical_metadata(tmp_path / "empty.mp4") is None
