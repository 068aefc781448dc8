"""Write side of a dataset folder's state: the build lock and the clean-up of what a killed build
left half-written. The folder's layout, its manifest and the atomic switch of the card are
declared in :mod:`orbit_dataset.dataset.layout` (shared with the loader)."""

from __future__ import annotations

import errno
import fcntl
import os
import shutil
import time
from pathlib import Path

from orbit_dataset.errors import BuildLockedError

LOCK_NAME = ".lock"


class FolderLock:
    """Exclusive ``fcntl.flock`` on ``DIR/.lock``; the holder's pid is written into the file.

    ``wait=False`` raises :class:`BuildLockedError` at once when another build holds it;
    ``wait=True`` blocks until it is released (``timeout`` seconds at most, None = forever).
    The kernel drops the lock when the holder dies, even by ``kill -9``.
    """

    def __init__(self, root: Path, wait: bool = False, timeout: float | None = None):
        self.root = Path(root)
        self.path = self.root / LOCK_NAME
        self.wait, self.timeout = wait, timeout
        self._fh = None

    def __enter__(self) -> "FolderLock":
        self.root.mkdir(parents=True, exist_ok=True)
        fh = open(self.path, "a+")
        deadline = None if self.timeout is None else time.monotonic() + self.timeout
        probes = 0
        while True:
            try:
                fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except OSError as exc:
                if exc.errno not in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                    fh.close()
                    raise
                fh.seek(0)
                holder = fh.read().strip()
                # No pid written: a reader's probe (orbit status) or a build taking the lock this
                # instant. Look again shortly before calling it taken.
                if not holder and probes < 20:
                    probes += 1
                    time.sleep(0.05)
                    continue
                if not self.wait or (deadline is not None and time.monotonic() > deadline):
                    holder = holder or "unknown"
                    fh.close()
                    raise BuildLockedError(
                        f"{self.root} is locked by another orbit build (pid {holder}); wait for it to finish, "
                        "or pass wait=True (`orbit build --wait`). The lock goes away when that process ends"
                    ) from None
                time.sleep(0.1)
        fh.seek(0)
        fh.truncate()
        fh.write(f"{os.getpid()}\n")
        fh.flush()
        self._fh = fh
        return self

    def __exit__(self, *exc) -> None:
        if self._fh is not None:
            self._fh.seek(0)
            self._fh.truncate()
            fcntl.flock(self._fh, fcntl.LOCK_UN)
            self._fh.close()
            self._fh = None


def lock_holder(root: Path) -> str | None:
    """The pid (as written) of the build holding ``root``'s lock, or None when no build runs
    (a non-blocking probe; nothing is taken)."""
    path = Path(root) / LOCK_NAME
    try:
        fh = open(path)
    except OSError:
        return None
    with fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except OSError:
            return fh.read().strip() or "unknown"
        fcntl.flock(fh, fcntl.LOCK_UN)
    return None


def clean_partials(root: Path, config: str) -> int:
    """Delete what a killed build left half-written for ``config`` (hidden ``.partial`` files and
    folders). Call with the lock held. Returns how many entries were removed."""
    removed = 0
    for sub in ("videos", "frames", "data"):
        folder = Path(root) / sub / config
        if not folder.is_dir():
            continue
        for entry in sorted(folder.rglob("*"), key=lambda e: len(e.parts)):
            if not os.path.lexists(entry):
                continue
            if ".partial" in entry.name and entry.name.startswith("."):
                if entry.is_dir():
                    shutil.rmtree(entry, ignore_errors=True)
                else:
                    entry.unlink(missing_ok=True)
                removed += 1
    return removed
