"""A catalogue video's file, fetched once per machine into the shared cache, with its checksum.

The driver calls :func:`open_video` once per video before planning its chunks (it needs the
frame count); each chunk's worker calls it again, which on the same machine finds the cached
file at once (the source cache's lease fetches a file once, whoever asks:
:mod:`orbit_builder.sources.cache`). On a cluster a worker on another node fetches the URL into
*its* ``--cache-dir`` (the same path, on its own disk), or finds the file there when the cache
folder is shared storage (NFS, a cloud disk mounted on every node); a local file path must be
on storage every node sees. Either way the file is checked against the catalogue's ``sha256``
where the row gives one.

A file's SHA-256 is computed once: it is kept beside the cache (``<cache>/checksums/``), keyed by
the file's path, size and modification time, so a second run or a second chunk does not read
the video again.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

from orbit_builder.annotate.frames import local_video
from orbit_builder.sources.content import sha256_of
from orbit_dataset.errors import ChecksumMismatchError, CorruptSourceError, VideoError
from orbit_dataset.files import atomic_write_text
from orbit_dataset.media.video import probe
from orbit_dataset.synthetic.spec import is_synthetic_url, parse_synthetic_url


@dataclass(frozen=True)
class VideoFile:
    """What a chunk plan needs of a video: its local file (None for ``synthetic://``), the file's
    SHA-256 (None for ``synthetic://``), its frame count and rate."""

    path: str | None
    sha256: str | None
    n_frames: int
    fps: float


def open_video(video: str, cache_dir: Path, sha256: str | None = None) -> VideoFile:
    """Fetch ``video`` into ``cache_dir`` when it is a URL (once), check ``sha256`` and count its frames.

    Raises:
        SourceError subclasses: it cannot be fetched; ChecksumMismatchError: its SHA-256 is not
        ``sha256``; CorruptSourceError: it cannot be opened as a video; OrbitFileNotFoundError:
        a local file that is gone.
    """
    if is_synthetic_url(video):
        spec = parse_synthetic_url(video)
        return VideoFile(None, None, int(spec.n_frames), float(spec.fps))
    path = local_video(video, Path(cache_dir))
    digest = checksum(path, Path(cache_dir))
    if sha256 and digest != sha256.lower():
        raise ChecksumMismatchError(f"{video}: its SHA-256 is {digest}, not the catalogue's {sha256.lower()}: it is "
                                    "another file (or damaged); fix the row's sha256, or the file")
    try:
        info = probe(path)
    except (VideoError, OSError, ValueError) as exc:
        raise CorruptSourceError(f"{video}: cannot be opened as a video ({exc})") from exc
    fps = float(info.fps)
    if not fps > 0:
        raise CorruptSourceError(f"{video}: its video stream declares no frame rate")
    n = info.reported_frames or (round(info.duration * fps) if info.duration else 0)
    return VideoFile(str(path), digest, int(n), fps)


def checksum(path: Path, cache_dir: Path) -> str:
    """The SHA-256 of ``path``, remembered in ``cache_dir/checksums`` by path, size and mtime."""
    path = Path(path).resolve()
    st = path.stat()
    memo = Path(cache_dir) / "checksums" / (hashlib.sha256(str(path).encode()).hexdigest()[:24] + ".json")
    key = {"path": str(path), "size": st.st_size, "mtime_ns": st.st_mtime_ns}
    try:
        known = json.loads(memo.read_text(encoding="utf-8"))
        if {k: known.get(k) for k in key} == key:
            return str(known["sha256"])
    except (OSError, ValueError, KeyError):
        pass
    digest = sha256_of(path)
    atomic_write_text(memo, json.dumps({**key, "sha256": digest}))
    return digest
