"""builder/annotate/catalog/sources.py: a video's file, its SHA-256 (computed once) and its frame count."""

from __future__ import annotations

import hashlib
import os

import numpy as np
import pytest

from orbit_builder.annotate.catalog.plan import frames_of
from orbit_builder.annotate.catalog.sources import checksum, open_video
from orbit_dataset.errors import ChecksumMismatchError, CorruptSourceError
from orbit_dataset.media.video import VideoReader, VideoWriter


@pytest.fixture()
def clip(tmp_path):
    path = tmp_path / "clip.mp4"
    with VideoWriter(path, 64, 32, 10) as w:
        for i in range(14):
            w.write_rgb(np.full((32, 64, 3), 10 * i, np.uint8))
    return path


def test_a_files_frames_rate_and_sha256(clip, tmp_path):
    video = open_video(str(clip), tmp_path / "cache")
    with VideoReader(clip) as r:
        decoded = sum(1 for _ in r.frames())
    assert (video.n_frames, video.fps, video.path) == (decoded, 10.0, str(clip)) and decoded == 14
    assert video.sha256 == hashlib.sha256(clip.read_bytes()).hexdigest()
    assert frames_of(str(clip)) == (14, 10.0, None)  # --plan reads the same count without hashing


def test_the_checksum_is_remembered_until_the_file_changes(clip, tmp_path, monkeypatch):
    cache = tmp_path / "cache"
    first = checksum(clip, cache)
    import orbit_builder.annotate.catalog.sources as sources

    monkeypatch.setattr(sources, "sha256_of", lambda p: pytest.fail("hashed again"))
    assert checksum(clip, cache) == first  # from the memo
    monkeypatch.undo()
    clip.write_bytes(clip.read_bytes() + b"\0")
    os.utime(clip, ns=(1, 1))
    assert checksum(clip, cache) == hashlib.sha256(clip.read_bytes()).hexdigest() != first


def test_a_wrong_sha256_or_a_file_that_is_no_video_is_refused(clip, tmp_path):
    with pytest.raises(ChecksumMismatchError, match="not the catalogue's"):
        open_video(str(clip), tmp_path / "cache", "0" * 64)
    junk = tmp_path / "junk.mp4"
    junk.write_bytes(b"no video")
    with pytest.raises(CorruptSourceError):
        open_video(str(junk), tmp_path / "cache")


def test_a_synthetic_video_needs_no_file():
    v = open_video("synthetic://s?seed=1&w=64&h=32&fps=6&frames=30&tags=none", "unused")
    assert (v.path, v.sha256, v.n_frames, v.fps) == (None, None, 30, 6.0)
