"""Each refusal of orbit annotate, on a tiny video made for it (before any SfM runs)."""

from __future__ import annotations

import numpy as np
import pytest

from orbit_builder.annotate.pipeline import annotate
from orbit_dataset.errors import (
    AnnotationRefusedError,
    ShotCutError,
    StaticCameraError,
    VideoTooDarkError,
    VideoTooShortError,
)
from orbit_dataset.media.video import VideoWriter
from orbit_dataset.synthetic import render_frame

SMALL = "w=256&h=128&fps=6"


def _video(path, frames):
    with VideoWriter(path, 256, 128, 6, crf=12) as w:
        for f in frames:
            w.write_rgb(f)
    return str(path)


def _refused(video, tmp_path, cls, *words):
    with pytest.raises(cls) as info:
        annotate(video, tmp_path / "out", face_size=64, stride=1, cross_validation=False)
    assert isinstance(info.value, AnnotationRefusedError) and isinstance(info.value, ValueError)
    for w in words:
        assert w in str(info.value)
    assert not (tmp_path / "out" / "recipe.json").exists()
    return info.value


def test_static_camera_is_refused(tmp_path):
    frame = render_frame(f"synthetic://s?seed=7&{SMALL}&frames=1&tags=none", 0)
    e = _refused(_video(tmp_path / "static.mp4", [frame] * 10), tmp_path, StaticCameraError, "static camera")
    assert e.reason == "static"


def test_cut_between_shots_is_refused(tmp_path):
    a = [render_frame(f"synthetic://a?seed=7&{SMALL}&frames=10&tags=none", i) for i in range(8)]
    b = [render_frame(f"synthetic://b?seed=99&{SMALL}&frames=10&tags=none", i) for i in range(8)]
    e = _refused(_video(tmp_path / "cut.mp4", a + b), tmp_path, ShotCutError, "cut between shots", "1.167 s")
    assert e.reason == "cut"


def test_too_short_is_refused(tmp_path):
    e = _refused(f"synthetic://short?seed=7&{SMALL}&frames=4&tags=none", tmp_path, VideoTooShortError,
                 "too short", "4 frames")
    assert e.reason == "too_short"


def test_too_dark_is_refused(tmp_path):
    e = _refused(f"synthetic://dark?seed=7&{SMALL}&frames=10&tags=none&gain=0.03", tmp_path, VideoTooDarkError,
                 "too dark", "median luma")
    assert e.reason == "too_dark"


def test_a_normal_walk_is_not_refused_before_sfm():
    from orbit_builder.annotate.refusals import check_frames

    rng = np.random.default_rng(0)
    thumbs = np.cumsum(rng.normal(0, 2, (12, 32, 64)), axis=0).astype(np.float32) + 100
    got = check_frames("v", np.arange(12) / 6, np.full(12, 100.0), thumbs, 2)
    assert got["frames"] == 12 and got["keyframes"] == 6
