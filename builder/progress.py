"""Build progress: events from the library, tqdm bars for the command line."""

from __future__ import annotations

import sys
import threading
from dataclasses import dataclass
from typing import Callable


@dataclass
class BuildEvent:
    """A progress event: ``kind`` is "plan" (total = clips to render, done = clips skipped),
    "fetch" (a source is being fetched or rendered), "download" (done = bytes so far, total = bytes
    or None), "note" (a line worth telling: a retried download), "unavailable" (the source could not
    be used: status, message), "source" (its clips start: total = source frames to decode),
    "frames" (done = frames decoded so far), "clip" (a clip finished: status rendered, failed,
    frames or missing), "source_done", "write" (shards and card)."""

    kind: str
    source_id: str | None = None
    clip_id: str | None = None
    total: int | None = None
    done: int | None = None
    status: str | None = None
    message: str | None = None


class TqdmProgress:
    """Progress bars on stderr: one for the clips, one per source being downloaded (bytes) and
    rendered (frames). Bars are drawn only on a terminal (in a log file they would be a stream of
    carriage returns); a source that cannot be used is reported on stderr as one line either way."""

    def __init__(self):
        from tqdm.auto import tqdm

        self._tqdm = tqdm
        self._clips = None
        self._sources: dict[str, object] = {}
        self._downloads: dict[str, object] = {}
        self._lock = threading.Lock()

    def __call__(self, ev: BuildEvent) -> None:
        with self._lock:
            if ev.kind == "plan":
                if ev.total:
                    self._clips = self._bar(total=ev.total, desc="clips", unit="clip", position=0)
            elif ev.kind == "fetch" and self._clips is not None:
                self._clips.set_postfix_str(f"fetching source {ev.source_id}")
            elif ev.kind == "download":
                bar = self._downloads.get(ev.source_id)
                if bar is None:
                    bar = self._downloads[ev.source_id] = self._bar(
                        total=ev.total, initial=ev.done or 0, desc=f"download {ev.source_id}", unit="B",
                        unit_scale=True, unit_divisor=1024, leave=False)  # initial: a resumed download
                if ev.total and bar.total != ev.total:
                    bar.total = ev.total
                bar.update(ev.done - bar.n)
            elif ev.kind == "note":
                self._tqdm.write(f"source {ev.source_id}: {ev.message}", file=sys.stderr)
            elif ev.kind == "unavailable":
                self._close_download(ev.source_id)
                self._tqdm.write(f"source {ev.source_id}: {ev.status}: {ev.message}", file=sys.stderr)
            elif ev.kind == "source":
                self._close_download(ev.source_id)
                self._sources[ev.source_id] = self._bar(total=ev.total, desc=f"source {ev.source_id}",
                                                        unit="frame", leave=False)
            elif ev.kind == "frames" and ev.source_id in self._sources:
                bar = self._sources[ev.source_id]
                bar.update(ev.done - bar.n)
            elif ev.kind == "clip" and self._clips is not None:
                self._clips.set_postfix_str(f"{ev.clip_id}: {ev.status}")
                self._clips.update(1)
            elif ev.kind == "source_done" and ev.source_id in self._sources:
                self._sources.pop(ev.source_id).close()
            elif ev.kind == "write" and self._clips is not None:
                self._clips.close()


    def close(self) -> None:
        """Close every bar still open (the build ended, or was interrupted)."""
        with self._lock:
            for bar in [*self._downloads.values(), *self._sources.values(), self._clips]:
                if bar is not None:
                    bar.close()
            self._downloads.clear()
            self._sources.clear()
            self._clips = None

    def _bar(self, **kw):
        return self._tqdm(file=sys.stderr, disable=None, dynamic_ncols=True, **kw)  # None: off unless a tty

    def _close_download(self, source_id) -> None:
        bar = self._downloads.pop(source_id, None)
        if bar is not None:
            bar.close()


def reporter(progress) -> Callable[[BuildEvent], None]:
    if progress is True:
        return TqdmProgress()
    if callable(progress):
        return progress
    return lambda ev: None


