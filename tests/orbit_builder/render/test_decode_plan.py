"""builder/render/decode_plan.py: decode only the runs of frames the clips need, seek between them."""

import hashlib

import cv2
import numpy as np
import pytest

from orbit_builder.render.decode_plan import assumed_keyframes, plan_decode
from orbit_builder.render.pipeline import ClipJob, render_source
from orbit_dataset.errors import InvalidInputError
from orbit_dataset.geometry.camera import intrinsics_from_hfov
from orbit_dataset.geometry.rotations import rotation_from_ypr
from orbit_dataset.media.images import read_image
from orbit_dataset.media.video import VideoReader, VideoWriter

FPS, GOP, N = 30, 10, 240


@pytest.fixture(scope="module")
def long_source(tmp_path_factory, real360):
    """An 8 s 256x128 equirectangular video (240 frames, a keyframe every 10), the photo spinning."""
    pano = cv2.resize(read_image(real360("pannellum_examplepano.jpg")), (256, 128), interpolation=cv2.INTER_AREA)
    path = tmp_path_factory.mktemp("long") / "long.mp4"
    with VideoWriter(path, 256, 128, FPS, crf=20, gop=GOP) as w:
        for i in range(N):
            w.write_rgb(np.roll(pano, 3 * i, axis=1))
    return path


def test_keyframe_times_are_the_encoders_keyframes(long_source):
    """x264 was told keyint=min-keyint=10 with no scene cuts: keyframes at frames 0, 10, 20, ..."""
    with VideoReader(long_source) as r:
        keys = r.keyframe_times()
        assert np.allclose(keys * FPS, np.arange(0, N, GOP), atol=1e-6)
        # and the reader still decodes from the start afterwards
        assert next(r.frames()).time == 0.0


def test_plan_seeks_across_a_long_gap_and_decodes_through_a_short_one():
    keys = np.arange(0, 300, 10) / FPS
    t = np.r_[np.arange(5, 25), np.arange(28, 40), np.arange(200, 215)] / FPS
    plan = plan_decode(t, FPS, keys)
    # 5..24 and 28..39 are 3 frames apart: decoded through (frames 0..39 from the keyframe at 0);
    # across 40..199 a seek to frame 200 - half a frame (the matching tolerance) lands on the
    # keyframe at 190: frames 190..214. 40 + 25 decoded for 47 matched.
    assert plan.seek_at == (32,)
    assert plan.frames_matched == 47 and plan.frames_decoded == 40 + 25
    assert plan.segments == [(5 / FPS, 39 / FPS), (200 / FPS, 214 / FPS)]


def test_plan_never_seeks_when_the_keyframe_is_not_past_the_previous_run():
    """Every 4th frame of a stream with one keyframe per 10 frames: no keyframe lies between two
    needed frames near enough to pay for a seek; with no keyframes known, nothing is skipped."""
    t = np.arange(0, 100, 4) / FPS
    assert plan_decode(t, FPS, np.arange(0, 300, 10) / FPS).seek_at == ()
    late = np.r_[np.arange(10), np.arange(250, 260)] / FPS
    assert plan_decode(late, FPS, None).seek_at == () and plan_decode(late, FPS, None).frames_decoded == 260
    with pytest.raises(InvalidInputError, match="fps"):
        plan_decode(late, 0, None)
    assert np.allclose(assumed_keyframes(10, 2.5), [0, 2.5, 5, 7.5, 10])


def _jobs(tmp_path, starts, n=30):
    K = intrinsics_from_hfov(96, 64, 70)
    return [ClipJob(tmp_path / f"c{k}.mp4", K, 96, 64, (s + np.arange(n)) / FPS,
                    rotation_from_ypr(np.linspace(10 * k, 10 * k + 40, n), 5, 0), fps=FPS, gop=GOP)
            for k, s in enumerate(starts)]


def _sha(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_clips_spread_over_a_long_source_decode_little_more_than_they_match(long_source, tmp_path):
    """Two 30-frame clips at frames 12 and 197: the decoder produces the frames from the keyframe
    before each clip to its end (and a frame of look-ahead), not the 155 frames between them;
    decoding everything in between (no plan) gives byte-identical clips."""
    (tmp_path / "plan").mkdir()
    (tmp_path / "all").mkdir()
    planned = render_source(long_source, _jobs(tmp_path / "plan", [12, 197]))
    everything = render_source(long_source, _jobs(tmp_path / "all", [12, 197]), decode_plan=False)
    assert planned.source_frames == everything.source_frames == 60
    assert planned.plan.seek_at == (30,) and planned.seeks == 2  # to the first clip, then the jump
    # 2 + 7 frames before the clips' starts (keyframes at 10 and 190) plus decoder look-ahead
    assert 60 + 9 <= planned.decoded_frames <= 60 + 9 + 6, planned.decoded_frames
    assert everything.decoded_frames >= 227 - 10  # frames 10..226 at least
    for a, b in zip(sorted(p.name for p in (tmp_path / "plan").iterdir()),
                    sorted(p.name for p in (tmp_path / "all").iterdir())):
        assert a == b and _sha(tmp_path / "plan" / a) == _sha(tmp_path / "all" / b)


def test_overlapping_clips_share_one_decode(long_source, tmp_path):
    planned = render_source(long_source, _jobs(tmp_path, [40, 55, 70]))
    assert planned.plan.seek_at == () and planned.source_frames == 60
    assert planned.decoded_frames <= 60 + 10 + 6  # frames 40..99 and the keyframe run-up from 40 (none) + look-ahead
