"""Worker processes' lifetimes: a worker dies with its build, and an interrupted build stops its workers.

The parent side keeps the set of worker processes running now (:func:`track`), so that Ctrl-C
or an error stops them at once (:func:`stop_workers`), including any a pool thread starts
afterwards; the worker side ends itself when the build process dies, even by ``kill -9``
(:func:`orbit_dataset.processes.die_with_parent`), so that no orphan keeps writing into a folder
whose lock is gone.
"""

from __future__ import annotations

import contextlib
import threading

_CHILDREN: set = set()
_CHILDREN_LOCK = threading.Lock()
_STOPPING = threading.Event()


def stop_workers() -> None:
    """Terminate every running worker process (an interrupted build: Ctrl-C, an error), and any
    that a pool thread starts afterwards; :func:`reset_workers` clears the flag for the next build."""
    with _CHILDREN_LOCK:
        _STOPPING.set()
        procs = list(_CHILDREN)
    for proc in procs:
        if proc.poll() is None:
            proc.terminate()


def reset_workers() -> None:
    """Allow worker processes again (called when a build starts its pool)."""
    _STOPPING.clear()


@contextlib.contextmanager
def track(proc):
    """Keep the started ``proc`` in the set :func:`stop_workers` stops while the block runs (one
    started after the build was interrupted is stopped at once)."""
    with _CHILDREN_LOCK:
        _CHILDREN.add(proc)
        if _STOPPING.is_set():
            proc.terminate()
    try:
        yield proc
    finally:
        with _CHILDREN_LOCK:
            _CHILDREN.discard(proc)
