"""builder/pipeline.py: one decode pass renders several clips, matched by timestamp."""

import cv2
import numpy as np
import pytest

from orbit_builder.render.pipeline import ClipJob, render_source
from orbit_dataset.errors import FrameNotFoundError, InvalidInputError
from orbit_dataset.geometry.camera import intrinsics_from_hfov
from orbit_dataset.geometry.rotations import rotation_from_ypr
from orbit_dataset.media.images import read_image
from orbit_dataset.media.video import VideoReader, VideoWriter
from orbit_dataset.render.perspective import render_perspective


@pytest.fixture(scope="module")
def source(tmp_path_factory, real360):
    """A 1024x512 equirectangular video: the pannellum photo spinning 2 px per frame."""
    pano = cv2.resize(read_image(real360("pannellum_examplepano.jpg")), (1024, 512), interpolation=cv2.INTER_AREA)
    path = tmp_path_factory.mktemp("src") / "src.mp4"
    frames = []
    with VideoWriter(path, 1024, 512, 30, crf=12, gop=15) as w:
        for i in range(40):
            frames.append(np.roll(pano, 2 * i, axis=1))
            w.write_rgb(frames[-1])
    with VideoReader(path) as r:  # what the decoder actually hands out
        decoded = [f.data for f in r.frames()]
    return path, decoded


def psnr(a, b):
    return 10 * np.log10(255.0**2 / np.mean((a.astype(float) - b) ** 2))


def test_two_clips_one_pass(source, tmp_path):
    path, decoded = source
    K = intrinsics_from_hfov(320, 180, 80)
    t = np.arange(40) / 30
    jobs = [
        ClipJob(tmp_path / "a.mp4", K, 320, 180, t[5:25], rotation_from_ypr(np.linspace(0, 30, 20), 5, 0), crf=12),
        ClipJob(tmp_path / "b.mp4", intrinsics_from_hfov(180, 320, 60), 180, 320, t[10:40],
                rotation_from_ypr(-90, np.linspace(-10, 10, 30), 3), crf=12),
    ]
    stats = render_source(path, jobs)
    assert stats.source_frames == 35 and stats.clip_frames == 50
    assert sorted(p.name for p in stats.outputs) == ["a.mp4", "b.mp4"]
    with VideoReader(tmp_path / "a.mp4") as r:
        clip = [f.data for f in r.frames()]
    assert len(clip) == 20
    for k in (0, 10, 19):  # frame k of clip a is source frame 5 + k seen at its own rotation
        expected = render_perspective(decoded[5 + k], jobs[0].rig_from_view[k], K, 320, 180)
        assert psnr(clip[k], expected) > 32


def test_each_clip_keeps_one_supersampling_factor_for_its_steepest_view(source, tmp_path):
    """160 px at 90 deg from the 512-row source reads 2.04 source px per output px at the horizon:
    the light 1.5x supersampling, unless the clip looks far up somewhere (60 deg: 4.1 px), when
    the whole clip, its level frames included, takes 2x."""
    path, _ = source
    K = intrinsics_from_hfov(160, 90, 90)
    t = np.arange(12) / 30
    flat = ClipJob(tmp_path / "flat.mp4", K, 160, 90, t, rotation_from_ypr(np.linspace(0, 40, 12), 5, 0))
    steep = ClipJob(tmp_path / "steep.mp4", K, 160, 90, t, rotation_from_ypr(0, np.linspace(0, 60, 12), 0))
    render_source(path, [flat, steep])
    assert flat._projector.luma.supersample_factor(512) == 1.5
    assert steep._projector.luma.supersample_factor(512) == 2.0
    assert steep._projector.luma.supersample_factor(512, steep.rig_from_view[0]) == 2.0  # even where it is level


def test_missing_frames_leave_no_partial_clip(source, tmp_path):
    path, _ = source
    K = intrinsics_from_hfov(64, 32, 60)
    job = ClipJob(tmp_path / "late.mp4", K, 64, 32, np.arange(30, 50) / 30, rotation_from_ypr(np.zeros(20), 0, 0))
    with pytest.raises(FrameNotFoundError):
        render_source(path, [job])
    assert not any(tmp_path.iterdir())


def test_job_validation(tmp_path):
    with pytest.raises(InvalidInputError, match="rotations"):
        ClipJob(tmp_path / "x.mp4", np.eye(3), 64, 32, np.arange(3) / 30, np.zeros((2, 3, 3)))
