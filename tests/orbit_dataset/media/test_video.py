"""Video I/O on tiny media made here with PyAV, and on the real Valiant360 clip."""

from fractions import Fraction

import av
import numpy as np
import pytest

from orbit_dataset.errors import FrameNotFoundError, InvalidInputError, OrbitFileNotFoundError, VideoError
from orbit_dataset.media.video import VideoReader, VideoWriter, probe, read_frame


def numbered_frame(i, w=96, h=64):
    """A frame whose mean brightness encodes its index (robust to lossy coding)."""
    img = np.full((h, w, 3), 8 * (i % 30) + 10, np.uint8)
    img[:, : w // 4] = 255 - img[:, : w // 4]
    return img


def frame_index(img):
    return int(round((img[:, 24:].mean() - 10) / 8))


@pytest.fixture
def clip(tmp_path):
    path = tmp_path / "clip.mp4"
    with VideoWriter(path, 96, 64, 30, crf=10, gop=10) as w:
        for i in range(45):
            w.write_rgb(numbered_frame(i))
    return path


def test_write_then_read_times_and_content(clip):
    info = probe(clip)
    assert (info.width, info.height, info.fps, info.codec) == (96, 64, Fraction(30), "h264")
    with VideoReader(clip) as r:
        frames = list(r.frames())
    assert len(frames) == 45
    np.testing.assert_allclose([f.time for f in frames], np.arange(45) / 30, atol=1e-4)
    assert [frame_index(f.data) % 30 for f in frames] == [i % 30 for i in range(45)]


def test_seek_to_start_time_lands_on_that_frame(clip):
    with VideoReader(clip) as r:
        part = list(r.frames(start=0.9, end=1.1))  # mid-GOP: decoder seeks to the keyframe before
        again = list(r.frames(start=0.0, end=0.1))  # reader can go back
    assert [round(f.time * 30) for f in part] == [27, 28, 29, 30, 31, 32]
    assert [frame_index(f.data) % 30 for f in part] == [27, 28, 29, 0, 1, 2]
    assert [round(f.time * 30) for f in again] == [0, 1, 2]


def test_frames_at_matches_by_timestamp_with_tolerance(clip):
    with VideoReader(clip) as r:
        got = list(r.frames_at([0.0, 0.51, 0.51, 1.0 + 0.4 / 30]))
        assert [round(f.time * 30) for f in got] == [0, 15, 15, 30]
        assert [f.index for f in got] == [0, 1, 2, 3]
        with pytest.raises(FrameNotFoundError, match="within"):
            list(r.frames_at([2.0]))  # past the end (last frame at 44/30 s)
        with pytest.raises(FrameNotFoundError):
            list(r.frames_at([0.5 + 0.5 / 30], tolerance=0.1 / 30))  # between two frames
        with pytest.raises(InvalidInputError, match="non-decreasing"):
            list(r.frames_at([1.0, 0.5]))


def test_yuv_planes_and_prefetch(clip):
    with VideoReader(clip) as r:
        plain = [f.data for f in r.frames(format="yuv420p")]
        fetched = [f.data for f in r.frames(format="yuv420p", prefetch=4)]
        # stopping early must not hang the decode thread
        for f in r.frames(prefetch=2):
            break
    assert plain[0][0].shape == (64, 96) and plain[0][1].shape == (32, 48)
    assert all(np.array_equal(a[k], b[k]) for a, b in zip(plain, fetched) for k in range(3))


def test_lossless_round_trip_rgb_and_yuv(tmp_path):
    rng = np.random.default_rng(0)
    frames = [rng.integers(0, 256, (32, 48, 3), dtype=np.uint8) for _ in range(4)]
    with VideoWriter(tmp_path / "a.mkv", 48, 32, 25, lossless=True) as w:
        for f in frames:
            w.write_rgb(f)
    with VideoReader(tmp_path / "a.mkv") as r:
        assert all(np.array_equal(a, b.data) for a, b in zip(frames, r.frames()))
    y = rng.integers(0, 256, (32, 48), dtype=np.uint8)
    u = rng.integers(0, 256, (16, 24), dtype=np.uint8)
    with VideoWriter(tmp_path / "b.mkv", 48, 32, 25, lossless=True, rgb_input=False) as w:
        w.write_yuv420(y, u, 255 - u)
    with VideoReader(tmp_path / "b.mkv") as r:
        (Y, U, V) = next(r.frames(format="yuv420p")).data
    assert np.array_equal(Y, y) and np.array_equal(U, u) and np.array_equal(V, 255 - u)


def test_short_gop_keyframes(clip):
    with av.open(str(clip)) as c:
        keys = [i for i, p in enumerate(c.demux(video=0)) if p.is_keyframe]
    assert keys[:4] == [0, 10, 20, 30]


def test_failed_write_leaves_no_file(tmp_path):
    target = tmp_path / "out.mp4"
    with pytest.raises(RuntimeError):
        with VideoWriter(target, 32, 32, 30) as w:
            w.write_rgb(np.zeros((32, 32, 3), np.uint8))
            raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(InvalidInputError, match="uint8"):
        VideoWriter(tmp_path / "x.mp4", 32, 32, 30).write_rgb(np.zeros((32, 32, 3), np.float32))
    with pytest.raises(InvalidInputError, match=".mkv"):
        VideoWriter(tmp_path / "x.mp4", 32, 32, 30, lossless=True)
    with pytest.raises(InvalidInputError, match="even"):
        VideoWriter(tmp_path / "x.mp4", 33, 32, 30)


def test_missing_truncated_and_corrupt_files(tmp_path, clip):
    with pytest.raises(OrbitFileNotFoundError):
        probe(tmp_path / "nope.mp4")
    junk = tmp_path / "junk.mp4"
    junk.write_bytes(b"not a video at all" * 100)
    with pytest.raises(VideoError, match="cannot open"):
        VideoReader(junk)
    truncated = tmp_path / "truncated.mp4"
    truncated.write_bytes(clip.read_bytes()[: clip.stat().st_size // 3])
    with pytest.raises(VideoError):
        with VideoReader(truncated) as r:
            list(r.frames())


def test_real_clip_frame_count_differs_from_container_claim(real360):
    path = real360("valiant360_overpass-clip.mp4")
    info = probe(path)
    assert info.reported_frames == 123 and info.fps == Fraction(30000, 1001)
    with VideoReader(path) as r:
        times = [f.time for f in r.frames(format="gray")]
    assert len(times) == 120  # what decodes, not what the container says
    assert np.all(np.diff(times) > 0)
    t, img = read_frame(path, 2.0)
    assert t == pytest.approx(60 * 1001 / 30000) and img.shape == (1024, 2048, 3)
