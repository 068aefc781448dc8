"""The source cache: where fetched sources live, the leases that keep them while in use, clean-up.

Layout of a cache folder (``--cache-dir``, default ``DIR/.orbit/sources``)::
    synthetic/<id>-<url hash>.mp4      rendered synthetic:// sources (kept)
    downloads/<id>-<url hash>.mp4      downloaded sources (+ .part while downloading, .lock)
    converted/...                      EAC -> equirectangular conversions
    verified/<path hash>.json          remembered source checks

A build holds a shared lease (``flock``) on a downloaded source from finding or fetching it
to the end of its render; :func:`discard_source` deletes one only with an exclusive lock
taken without waiting, so never while another build uses it.
"""

from __future__ import annotations

import fcntl
import hashlib
import os
import re
from pathlib import Path
from typing import Callable

#: Providers whose files live in the cache and may be deleted after use.
DOWNLOADING = ("http", "yt-dlp", "hub")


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


def download_path(source, cache_dir: Path) -> Path:
    """Where a downloaded source lives in ``cache_dir`` (keyed by id and URL; the container
    format is read from the bytes, whatever the suffix)."""
    key = hashlib.sha256(source.url.encode()).hexdigest()[:16]
    return Path(cache_dir) / "downloads" / f"{source.id}-{key}.mp4"


def lock_path(path: Path) -> Path:
    return path.with_name(path.name + ".lock")


class Lease:
    """A shared ``flock`` on a cache entry's lock file, upgraded to exclusive only to fetch it.

    Every build using a downloaded source holds the shared lock from the moment it finds the
    file until it has rendered from it; :func:`discard_source` deletes only with an exclusive
    lock taken without waiting, so it never deletes a file another build is using. A missing
    file is fetched under the exclusive lock (the conversion is not atomic: the check is
    repeated once it is held), so builds sharing a cache fetch it once.
    """

    def __init__(self, lock: Path):
        lock.parent.mkdir(parents=True, exist_ok=True)
        self._fh = open(lock, "a+")
        fcntl.flock(self._fh, fcntl.LOCK_SH)

    def hold_while_present(self, path: Path, fetch: Callable[[], None]) -> None:
        if path.is_file():
            return
        fcntl.flock(self._fh, fcntl.LOCK_EX)
        try:
            if not path.is_file():
                fetch()
        finally:
            fcntl.flock(self._fh, fcntl.LOCK_SH)

    def release(self) -> None:
        if self._fh is not None:
            fcntl.flock(self._fh, fcntl.LOCK_UN)
            self._fh.close()
            self._fh = None


_PARTIAL_RE = re.compile(r"^\..+\.(\d+)(?:-\d+-[0-9a-f]+)?\.partial$")


def process_alive(pid: int) -> bool:
    """Whether process ``pid`` of this host still runs (another user's counts as running)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # someone else's process
    return True


def clean_stale_partials(cache_dir) -> int:
    """Delete the half-written files (``.<name>.<pid>[...].partial``) that killed builds left in the
    cache's folders (rendered synthetic sources, conversions, check records), when the process
    that wrote them is gone; a live writer's are kept (the cache may be shared). Downloads'
    ``.part`` files are not touched: they are resumed. Returns how many were deleted."""
    removed = 0
    for sub in ("synthetic", "converted", "verified", "downloads"):
        folder = Path(cache_dir) / sub
        if not folder.is_dir():
            continue
        for f in folder.iterdir():
            m = _PARTIAL_RE.match(f.name)
            if m and f.is_file() and not process_alive(int(m.group(1))):
                f.unlink(missing_ok=True)
                removed += 1
    return removed


def discard_source(fetched, aside: Path | None = None) -> bool:
    """Delete a downloaded source's cache files unless another build holds them (``aside``: move
    its first file, the download, there instead); returns whether they were deleted. Local files
    and ``source-dir`` files are never touched."""
    if not fetched.downloaded or not fetched.files:
        return False
    fetched.release()
    with open(lock_path(fetched.files[0]), "a+") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            return False  # another build renders from it
        try:
            for k, f in enumerate(fetched.files):
                if k == 0 and aside is not None and Path(f).is_file():
                    os.replace(f, aside)
                Path(f).unlink(missing_ok=True)
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)
    return True
