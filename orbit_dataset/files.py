"""Atomic file writes (a reader sees the old file or the whole new one, never half of it),
and advisory file locks shared by processes and threads."""

from __future__ import annotations

import fcntl
import os
import secrets
import threading
from contextlib import contextmanager
from pathlib import Path


def atomic_write_bytes(path, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary sibling file, fsync, then ``os.replace``.

    The temporary name (``.<name>.<random>.partial``) is unique per call, so threads and
    processes writing the same file never share one; the last ``os.replace`` wins."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}-{threading.get_ident()}-{secrets.token_hex(4)}.partial")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)  # the umask applies, as for open()
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def atomic_write_text(path, text: str) -> Path:
    """:func:`atomic_write_bytes` of UTF-8 text."""
    return atomic_write_bytes(path, text.encode("utf-8"))


@contextmanager
def file_lock(path, shared: bool = False):
    """Hold ``fcntl.flock`` on ``path`` (created, with its folder) for the ``with`` block:
    exclusive, or shared with other shared holders. Each call opens its own file description,
    so two threads of one process exclude each other as two processes do; the kernel drops the
    lock when the holder dies (even by ``kill -9``)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a+") as fh:
        fcntl.flock(fh, fcntl.LOCK_SH if shared else fcntl.LOCK_EX)
        try:
            yield fh
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)
