"""``orbit verify --exact``'s comparison: identical bytes, a different encoder, different pixels.

Real H.264 files written by VideoWriter (with its frame record, as a build writes them) are
compared with expected bytes recorded the way authoring records them.
"""

from __future__ import annotations

import numpy as np

from orbit_dataset.canonical import sha256_file
from orbit_dataset.media.frame_record import frame_record_path, read_frame_record
from orbit_dataset.media.video import VideoWriter, encoder_versions
from orbit_dataset.release.expected import compare_exact, expected_bytes_record


def _frames(n=5, h=48, w=64):
    rng = np.random.default_rng(0)
    base = rng.integers(0, 256, (h, w), dtype=np.uint8)
    return [(np.roll(base, 3 * i, axis=1), np.full((h // 2, w // 2), 100 + i, np.uint8),
             np.full((h // 2, w // 2), 140, np.uint8)) for i in range(n)]


def _write(path, frames, crf=20):
    with VideoWriter(path, 64, 48, 30, crf=crf, threads=1, frame_record=True) as w:
        for f in frames:
            w.write_yuv420(*f)
    return path


def _expected(path):
    rec = read_frame_record(path)
    return expected_bytes_record(encoder_versions(), {"c": {**rec}})


def test_exact_verdicts(tmp_path):
    frames = _frames()
    exp = _expected(_write(tmp_path / "ref.mp4", frames))
    clip, versions = exp["clips"]["c"], exp["versions"]
    assert len(clip["frame_sha256"]) == 5 and versions["x264"].startswith("core ")

    # the same frames again: the same bytes (fixed threads, pinned options)
    again = _write(tmp_path / "again.mp4", frames)
    r = compare_exact(clip, versions, sha256_file(again), read_frame_record(again))
    assert r.status == "identical" and r.ok

    # same pixels, other encoder settings standing in for another x264 build
    other = _write(tmp_path / "other.mp4", frames, crf=30)
    sha = sha256_file(other)
    assert sha != clip["video_sha256"]
    r = compare_exact(clip, {**versions, "x264": "core 164"}, sha, read_frame_record(other))
    assert r.status == "encoder" and r.ok and "x264: release core 164" in r.detail
    r = compare_exact(clip, versions, sha, read_frame_record(other))  # same versions: a non-deterministic encoder
    assert r.status == "bytes" and not r.ok

    # one pixel of frame 2 differs
    changed = [tuple(p.copy() for p in f) for f in frames]
    changed[2][0][10, 10] ^= 1
    bad = _write(tmp_path / "bad.mp4", changed)
    r = compare_exact(clip, versions, sha256_file(bad), read_frame_record(bad))
    assert r.status == "pixels" and r.first_frame == 2 and not r.ok and "frame 2" in r.detail

    # no record beside the video (or a stale one): the cause cannot be told
    frame_record_path(bad).unlink()
    r = compare_exact(clip, versions, sha256_file(bad), read_frame_record(bad))
    assert r.status == "unknown" and not r.ok
    assert compare_exact(clip, versions, sha256_file(bad), read_frame_record(other)).status == "unknown"
