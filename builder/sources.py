"""Fetch the 360° source videos a release names, into a local cache, and check them.

Schemes handled here: ``synthetic://`` (rendered with
:func:`orbit_dataset.synthetic.render_video`, cached by URL), ``file://`` and
plain local paths. Network sources (``https://``, YouTube, ``hf://``) come with
their own issue; until then they raise :class:`UnsupportedSourceError`, and a
file downloaded by hand can be used through ``local_dir`` (``<source id>.<ext>``).

Every file handed out is checked against the release: its SHA-256 when the
release gives one, and the frame fingerprints at ``fingerprint_times`` (decoded
by timestamp; a few seeks). A successful check is remembered in the cache
(``verified/``, keyed by path, size and mtime), so it runs once per file.
Writes into the cache are atomic (temporary name + rename) and serialised by a
per-entry lock, so concurrent builds sharing a cache render a source once.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
from contextlib import contextmanager
from pathlib import Path
from urllib.parse import unquote, urlparse

from orbit_dataset.errors import OrbitFileNotFoundError, SourceMismatchError, UnsupportedSourceError

VIDEO_SUFFIXES = (".mp4", ".mkv", ".mov", ".webm", ".avi")
NETWORK_SCHEMES = ("http", "https", "hf", "youtube", "yt", "s3", "gs")


def _scheme(url: str) -> str:
    return url.split("://", 1)[0].lower() if "://" in url else ""


@contextmanager
def _locked(path: Path):
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a+") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def sha256_file(path: Path, chunk: int = 1 << 20) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while block := fh.read(chunk):
            h.update(block)
    return h.hexdigest()


def synthetic_cache_path(source, cache_dir: Path) -> Path:
    """Where the render of a ``synthetic://`` source lives in ``cache_dir`` (keyed by its URL)."""
    key = hashlib.sha256(source.url.encode()).hexdigest()[:16]
    return Path(cache_dir) / "synthetic" / f"{source.id}-{key}.mp4"


def local_path(url: str) -> Path:
    """The path of a ``file://`` URL or plain path (``~`` expanded)."""
    if _scheme(url) == "file":
        parsed = urlparse(url)
        return Path(unquote((parsed.netloc or "") + parsed.path)).expanduser()
    return Path(url).expanduser()


def _from_local_dir(source, local_dir) -> Path | None:
    if local_dir is None:
        return None
    for suffix in VIDEO_SUFFIXES:
        candidate = Path(local_dir) / f"{source.id}{suffix}"
        if candidate.is_file():
            return candidate
    return None


def fetch_source(source, cache_dir, *, local_dir=None, verify: bool = True) -> Path:
    """Return a local video file of ``source`` (a release ``Source``), fetching it if needed.

    Args:
        source: the release's source entry (``url``, ``id``, ``sha256``, fingerprints).
        cache_dir: folder for rendered/downloaded sources (created when missing).
        local_dir: optional folder holding ``<source.id>.mp4`` (or .mkv, .mov, .webm),
            used instead of the URL (e.g. a video downloaded by hand).
        verify: check SHA-256 (when given) and frame fingerprints (once per file).

    Raises:
        UnsupportedSourceError: a network URL (issue 7) with no file in ``local_dir``.
        OrbitFileNotFoundError: a local path that does not exist.
        SourceMismatchError: the file is not the video the release describes.
    """
    cache_dir = Path(cache_dir)
    path = _from_local_dir(source, local_dir)
    scheme = _scheme(source.url)
    if path is None:
        if scheme == "synthetic":
            path = synthetic_cache_path(source, cache_dir)
            with _locked(path.with_name(path.name + ".lock")):
                if not path.is_file():
                    from orbit_dataset.synthetic import render_video

                    render_video(source.url, path)  # VideoWriter writes a temporary name, then renames
        elif scheme in ("", "file"):
            path = local_path(source.url)
            if not path.is_file():
                raise OrbitFileNotFoundError(
                    f"source {source.id!r}: local file {str(path)!r} (from {source.url!r}) does not exist; "
                    "put the video there or pass a folder holding "
                    f"{source.id}.mp4 as local_dir (`orbit build --source-dir`)")
        else:
            hint = (f"put the video at <dir>/{source.id}.mp4 and pass local_dir=<dir> "
                    "(`orbit build --source-dir <dir>`)")
            raise UnsupportedSourceError(
                f"source {source.id!r} has URL {source.url!r}: fetching {scheme}:// sources is not implemented "
                f"yet (network sources come in their own issue); {hint}")
    if verify:
        verify_source(source, path, cache_dir)
    return path


def _marker(path: Path, cache_dir: Path) -> Path:
    key = hashlib.sha256(str(Path(path).resolve()).encode()).hexdigest()[:24]
    return Path(cache_dir) / "verified" / f"{key}.json"


def _stat_key(path: Path) -> dict:
    st = path.stat()
    return {"size": st.st_size, "mtime_ns": st.st_mtime_ns}


def verify_source(source, path: Path, cache_dir) -> None:
    """Check ``path`` against ``source.sha256`` and ``source.fingerprints``.

    A passed check is remembered in ``cache_dir/verified/`` (keyed by the file's path,
    size and mtime, and the release's expectations), so it runs once per file.

    Raises:
        SourceMismatchError: naming the first fingerprint time that does not match, or the hash.
    """
    from orbit_dataset.fingerprint import FINGERPRINT_MATCH_BITS, fingerprint_distance, frame_fingerprint
    from orbit_dataset.video import VideoReader

    path = Path(path)
    expected = {"url": source.url, "sha256": source.sha256, "times": list(source.fingerprint_times),
                "fingerprints": list(source.fingerprints), **_stat_key(path)}
    marker = _marker(path, cache_dir)
    try:
        if json.loads(marker.read_text()) == expected:
            return
    except (OSError, ValueError):
        pass
    if source.sha256:
        actual = sha256_file(path)
        if actual != source.sha256.lower():
            raise SourceMismatchError(
                f"source {source.id!r}: {path} has SHA-256 {actual}, the release expects {source.sha256}; "
                "it is another file (delete it to fetch it again)")
    if len(source.fingerprint_times) != len(source.fingerprints):
        raise SourceMismatchError(f"source {source.id!r}: {len(source.fingerprint_times)} fingerprint times but "
                                  f"{len(source.fingerprints)} fingerprints in the release")
    if source.fingerprints:
        with VideoReader(path) as reader:
            tol = 0.5 / float(source.fps) if source.fps else None
            for t, want in zip(source.fingerprint_times, source.fingerprints):
                frame = next(reader.frames_at([float(t)], tolerance=tol, format="rgb24"))
                got = frame_fingerprint(frame.data)
                dist = fingerprint_distance(got, want)
                if dist > FINGERPRINT_MATCH_BITS:
                    raise SourceMismatchError(
                        f"source {source.id!r}: frame at t = {float(t):.3f} s of {path} has fingerprint {got}, "
                        f"{dist} bits from the release's {want} (at most {FINGERPRINT_MATCH_BITS} allowed): "
                        "another video, edit or time offset")
    marker.parent.mkdir(parents=True, exist_ok=True)
    tmp = marker.with_name(marker.name + f".{os.getpid()}.tmp")
    tmp.write_text(json.dumps(expected))
    os.replace(tmp, marker)
