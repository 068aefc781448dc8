"""Finding a source in ``--source-dir`` by its content: the file whose size and SHA-256 are the
release's, whatever its name.

A user's copy of a video rarely has the name a release gives it (``../shared/data/real360`` names
the ``wild`` videos after their repositories, not after their URLs). When the release records a
source's SHA-256 (and its size, which makes the search cheap: only files of that exact size are
hashed), the file is found by what it holds.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

#: Bytes read per step while hashing.
_CHUNK = 1 << 20


def sha256_of(path: Path) -> str:
    """Hex SHA-256 of a file, read in 1 MiB steps."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(_CHUNK), b""):
            h.update(block)
    return h.hexdigest()


def find_by_content(folder: Path, sha256: str | None, size_bytes: int | None, suffixes) -> Path | None:
    """The first file (by name) directly in ``folder`` with one of ``suffixes`` (lower case, with the
    dot) whose SHA-256 is ``sha256``; with ``size_bytes``, only files of that size are hashed.
    None when ``sha256`` is None or no file matches."""
    if not sha256:
        return None
    want = sha256.lower()
    for p in sorted(Path(folder).iterdir()):
        if not p.is_file() or p.suffix.lower() not in suffixes:
            continue
        if size_bytes is not None and p.stat().st_size != size_bytes:
            continue
        if sha256_of(p) == want:
            return p
    return None
