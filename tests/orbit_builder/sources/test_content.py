"""--source-dir finds a source by its content (size and SHA-256), whatever the file is called."""

from __future__ import annotations

import hashlib

from orbit_builder.sources.content import find_by_content
from orbit_builder.sources.fetch import VIDEO_SUFFIXES, find_in_source_dir
from tests.support.tiny_release import synthetic_source


def _write(path, data: bytes):
    path.write_bytes(data)
    return hashlib.sha256(data).hexdigest()


def test_a_file_is_found_by_its_hash_under_any_name(tmp_path):
    _write(tmp_path / "other.mp4", b"x" * 100)
    want = _write(tmp_path / "valiant360_overpass-clip.mp4", b"y" * 100)  # same size as the other
    _write(tmp_path / "notes.txt", b"y" * 100)  # not a video suffix
    assert find_by_content(tmp_path, want, 100, VIDEO_SUFFIXES) == tmp_path / "valiant360_overpass-clip.mp4"
    assert find_by_content(tmp_path, want, None, VIDEO_SUFFIXES) == tmp_path / "valiant360_overpass-clip.mp4"
    assert find_by_content(tmp_path, want, 99, VIDEO_SUFFIXES) is None  # the size rules it out unhashed
    assert find_by_content(tmp_path, None, 100, VIDEO_SUFFIXES) is None
    assert find_by_content(tmp_path, "0" * 64, 100, VIDEO_SUFFIXES) is None


def test_source_dir_prefers_the_content_over_the_name(tmp_path):
    src = synthetic_source("street", "synthetic://street?seed=1&w=64&h=32&fps=6&frames=4&tags=none", n_prints=1)
    _write(tmp_path / "street.mp4", b"a stale copy under the release's name")
    want = _write(tmp_path / "my-download (1).webm", b"the file the release was authored from")
    # a release that records the file's hash and size finds it by content
    from dataclasses import replace

    src = replace(src, sha256=want, size_bytes=len(b"the file the release was authored from"))
    assert find_in_source_dir(src, tmp_path) == tmp_path / "my-download (1).webm"
    # without a recorded hash, the name rule still applies
    assert find_in_source_dir(replace(src, sha256=None, size_bytes=None), tmp_path) == tmp_path / "street.mp4"
