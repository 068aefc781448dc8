"""Stage 1 of orbit annotate takes any storage of the whole sphere (the real Alcatraz walk at
640 x 322, sample aspect 161:160, and a 16:9-stretched WebM) and refuses what is not one
(VR180-like, top-bottom stereo) before any face is cut, unless --projection declares it."""

from __future__ import annotations

import numpy as np
import pytest

from orbit_builder.annotate.faces import cut_faces
from orbit_builder.annotate.frames import iter_frames, projection_decision
from orbit_builder.annotate.pipeline import annotate
from orbit_dataset.cli import main
from orbit_dataset.errors import InvalidInputError, NotFullSphereError
from orbit_dataset.media.full_sphere import video_projection
from tests.support.paths import shared_file
from tests.support.storage_media import encode, not_full_sphere, smooth_panorama, stored


def test_the_alcatraz_walk_is_cut_in_its_native_storage(tmp_path):
    video = shared_file("real360", "vrview_alcatraz-walk.mp4")
    frames = list(iter_frames(str(video), video, 1.0, 1.3))
    assert len(frames) == 9 and all(f.shape == (322, 640, 3) for _, f in frames)
    cut = cut_faces(frames, tmp_path / "img", tmp_path / "crop", face_size=64)
    assert cut.source_size == (640, 322) and len(cut.names) == 9
    assert cut.thumbs.shape == (9, 32, 64) and 20 < float(np.median(cut.brightness)) < 235


def test_a_stretched_webm_is_taken_and_half_a_sphere_refused(tmp_path):
    pano = smooth_panorama(512)
    wide = encode(tmp_path / "wide.webm", [stored(pano, 640, 360)] * 4, "vp9")
    assert [f.shape for _, f in iter_frames(str(wide), wide, 0.0, None)] == [(360, 640, 3)] * 4
    half = encode(tmp_path / "half.mp4", [not_full_sphere(pano)["vr180"]] * 4, "h264")
    with pytest.raises(NotFullSphereError, match="half.mp4.*left and right edges"):
        next(iter_frames(str(half), half, 0.0, None))
    assert len(list(iter_frames(str(half), half, 0.0, None, projection="equirectangular"))) == 4


def test_annotate_refuses_before_any_sfm(tmp_path, capsys):
    pano = smooth_panorama(512)
    tb = encode(tmp_path / "tb.mp4", [not_full_sphere(pano)["top-bottom"]] * 10, "h264")
    with pytest.raises(NotFullSphereError, match="top-bottom stereo"):
        annotate(str(tb), tmp_path / "out", face_size=64, stride=1, cross_validation=False)
    assert not (tmp_path / "out" / "sfm").exists() and not (tmp_path / "out" / "recipe.json").exists()
    assert main(["annotate", str(tb), "--out", str(tmp_path / "cli")]) == 1
    assert "top-bottom stereo" in capsys.readouterr().err


def test_the_decision_annotate_records_is_the_full_sphere_rule(tmp_path):
    # what report.json's "projection" holds: the rule's decision on the range annotated, as data
    pano = smooth_panorama(512)
    wide = encode(tmp_path / "wide.webm", [stored(pano, 640, 360)] * 4, "vp9")
    got = projection_decision(str(wide), wide, 0.0, None)
    assert got.full_sphere and got.method == "frames" and got.measures is not None
    assert got.to_dict() == video_projection(wide).to_dict()
    half = encode(tmp_path / "half.mp4", [not_full_sphere(pano)["vr180"]] * 4, "h264")
    declared = projection_decision(str(half), half, 0.0, None, "equirectangular")
    assert declared.to_dict()["method"] == "override" and declared.full_sphere
    with pytest.raises(NotFullSphereError, match="left and right edges"):
        projection_decision(str(half), half, 0.0, None)
    # checked=True: the caller decided already, the frames are not tested again
    assert len(list(iter_frames(str(half), half, 0.0, None, checked=True))) == 4
    assert projection_decision("synthetic://x?seed=1", None, 0.0, 1.0) is None  # rendered whole sphere
    with pytest.raises(InvalidInputError, match="start < end"):
        projection_decision(str(wide), wide, 2.0, 1.0)
