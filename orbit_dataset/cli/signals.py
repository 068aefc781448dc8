"""SIGTERM for the ``orbit`` subcommands that start worker processes (``annotate --catalog``, ``baseline``)."""

from __future__ import annotations

import contextlib
import importlib
import importlib.util
import signal
import threading


def _import_pycolmap_first() -> None:
    """pycolmap installs glog's failure-signal handler for SIGTERM (a stack dump, then death by the signal)
    when it is first imported, over any handler set before: import it before setting ours, so that a
    method that imports it during the run does not undo ours."""
    if importlib.util.find_spec("pycolmap") is not None:
        importlib.import_module("pycolmap")


@contextlib.contextmanager
def sigterm_as_exit():
    """SIGTERM raises ``SystemExit(143)`` meanwhile, so the engines' clean-up runs (their workers are
    stopped, a Ray cluster the run started is shut down) instead of the process vanishing with its
    workers left running. Only in the main thread, where Python handles signals; elsewhere a no-op."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _import_pycolmap_first()

    def handler(signum, _frame):
        raise SystemExit(128 + signum)

    old = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)
