"""Where a catalogue run keeps each chunk, and what makes a chunk visible as done.

Layout of the output folder ``DIR``::

    DIR/<video>/<chunk>/               what ``orbit annotate`` writes (report, trajectories, recipe, ...)
    DIR/<video>/<chunk>/chunk.json     the chunk's record (:data:`RECORD`): status, cause, numbers
    DIR/<video>/.<chunk>.partial-<pid>/  a chunk being annotated by worker ``pid`` (hidden)
    DIR/catalogue.json, summary.txt, recipe.json   written by the driver alone
    DIR/.orbit/                        the run lock, and the source cache by default

A worker annotates into its hidden ``.partial-<pid>`` folder, writes ``chunk.json`` there last
and renames the whole folder to ``<chunk>`` (:func:`publish`): ``<chunk>/`` appears complete or not
at all, so a chunk killed half-way leaves only a hidden folder, which the next run deletes
(:func:`clear_partials`) and redoes. A chunk is *finished* when ``<chunk>/chunk.json`` exists, its
status is final (done or refused: :attr:`ChunkStatus.final`) and it was made with the same chunk
range and options (:func:`finished`); a rerun skips it unless ``--force``.
"""

from __future__ import annotations

import fcntl
import json
import os
import shutil
from contextlib import contextmanager
from pathlib import Path

from orbit_builder.annotate.catalog.outcome import ChunkStatus
from orbit_dataset.errors import BuildLockedError

RECORD = "chunk.json"
PARTIAL = ".partial-"


def chunk_dir(out: Path, key: str) -> Path:
    """The final folder of chunk ``key`` (``<video>/<chunk>``)."""
    return Path(out) / key


def partial_dir(out: Path, key: str, pid: int) -> Path:
    video, chunk = key.split("/")
    return Path(out) / video / f".{chunk}{PARTIAL}{pid}"


def read_record(folder: Path) -> dict | None:
    """The ``chunk.json`` of a final chunk folder, or None (absent or unreadable)."""
    try:
        return json.loads((Path(folder) / RECORD).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def finished(out: Path, key: str, identity: dict) -> dict | None:
    """The record of chunk ``key`` when an earlier run finished it with the same ``identity``
    (its range and options: :func:`orbit_builder.annotate.catalog.worker.identity`), else None."""
    rec = read_record(chunk_dir(out, key))
    if rec is None or rec.get("identity") != identity:
        return None
    try:
        return rec if ChunkStatus(rec.get("status")).final else None
    except ValueError:
        return None


def publish(partial: Path, final: Path) -> None:
    """Make the complete ``partial`` folder the chunk's ``final`` one (an old one is replaced:
    moved aside under a hidden name first, then deleted; the final name never holds half a chunk)."""
    old = None
    if final.exists():
        old = final.with_name(f".{final.name}.old-{os.getpid()}")
        shutil.rmtree(old, ignore_errors=True)
        final.rename(old)
    partial.rename(final)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def clear_partials(out: Path, videos) -> list[Path]:
    """Delete the hidden partial and old folders left by killed workers (called only under the run
    lock, so no live worker of another run owns them); returns what was deleted."""
    gone = []
    for video in videos:
        folder = Path(out) / video
        if not folder.is_dir():
            continue
        for p in folder.iterdir():
            if p.name.startswith(".") and (PARTIAL in p.name or ".old-" in p.name):
                shutil.rmtree(p, ignore_errors=True)
                gone.append(p)
    return gone


@contextmanager
def run_lock(out: Path):
    """Hold ``DIR/.orbit/annotate.lock`` for a run (two runs on one folder would redo each other's chunks).

    Raises:
        BuildLockedError: another run holds it.
    """
    path = Path(out) / ".orbit" / "annotate.lock"
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a+") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise BuildLockedError(f"{out}: another orbit annotate --catalog is running on this folder (it holds "
                                   f"{path}); wait for it, or use another --out") from None
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)
