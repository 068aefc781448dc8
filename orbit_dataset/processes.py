"""Worker processes that never outlive the process that started them.

Called first thing in a worker process (``orbit build``'s render workers, ``orbit annotate --catalog``'s
local workers, ``orbit baseline``'s clip workers): :func:`die_with_parent` asks the kernel to signal the
worker when its parent dies, however it dies (even ``kill -9``: Linux ``PR_SET_PDEATHSIG``), with a
watchdog thread where that is not available, so that no orphan keeps writing into a folder whose run is
over or keeps a CPU busy. This is the one place the library ends a process: only a worker, only when its
parent is gone.
"""

from __future__ import annotations

import ctypes
import os
import signal
import threading
import time

_PR_SET_PDEATHSIG = 1


def _end(group: bool) -> None:
    if group:  # the worker leads its own process group (os.setsid): its programs go with it
        try:
            os.killpg(os.getpgrp(), signal.SIGKILL)
        except OSError:
            pass
    os._exit(1)


def die_with_parent(parent_pid: int | None = None, *, group: bool = False) -> None:
    """End this worker process when its parent dies.

    Args:
        parent_pid: the parent's pid as the parent saw it (default: ``os.getppid()`` now); a worker whose
            parent is already gone ends at once (the parent died before the request was made).
        group: also kill this process's whole process group (a worker that made itself a group leader
            with ``os.setsid``, so that the programs it starts die with it). The kernel then sends SIGTERM,
            which this process turns into SIGKILL of its group; without ``group`` it sends SIGKILL.
    """
    ppid = os.getppid() if parent_pid is None else int(parent_pid)
    if group:
        signal.signal(signal.SIGTERM, lambda *_: _end(True))
    try:
        ctypes.CDLL(None).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM if group else signal.SIGKILL)
    except (OSError, AttributeError):
        pass
    if os.getppid() != ppid:
        _end(group)

    def watch():
        while os.getppid() == ppid:
            time.sleep(0.2)
        _end(group)

    threading.Thread(target=watch, name="orbit-parent-watch", daemon=True).start()
