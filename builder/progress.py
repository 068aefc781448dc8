"""Progress of every long command, one layer: tqdm bars on a terminal, plain lines on stderr
otherwise (a log file, CI, nohup, SLURM), where bars would be a stream of carriage returns.

* ``orbit build`` reports :class:`BuildEvent` s (:func:`reporter`: :class:`TqdmProgress` or
  :class:`LineProgress`);
* other commands take a bar factory (``progress(total=, desc=, unit=)`` -> an object with
  ``update(n)`` and ``close()``, tqdm's interface): :func:`stage_bars` gives tqdm on a
  terminal and :class:`LineBar` otherwise.
"""

from __future__ import annotations

import sys
import threading
import time
from dataclasses import dataclass
from typing import Callable


@dataclass
class BuildEvent:
    """A progress event: ``kind`` is "plan" (total = clips to render, done = clips skipped),
    "fetch" (a source is being fetched or rendered), "download" (done = bytes so far, total = bytes
    or None), "synthesize" (a ``synthetic://`` source is rendered: done / total frames), "note" (a line worth telling: a retried download), "unavailable" (the source could not
    be used: status, message), "source" (its clips start: total = source frames to decode),
    "frames" (done = frames decoded so far), "clip" (a clip finished: ``status`` is its
    :class:`~orbit_builder.render.outcome.ClipStatus` value: rendered, frames, missing-source,
    refused, crashed, ...), "source_done", "write" (shards and card)."""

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
        from tqdm.auto import tqdm  # lazy: heavy optional dependency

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
            elif ev.kind == "synthesize":
                bar = self._downloads.get(ev.source_id)
                if bar is None:
                    bar = self._downloads[ev.source_id] = self._bar(
                        total=ev.total, desc=f"render source {ev.source_id}", unit="frame", leave=False)
                bar.update(ev.done - bar.n)
                if ev.done >= ev.total:
                    self._close_download(ev.source_id)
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


class LineProgress:
    """Plain progress lines on stderr, for a stderr that is no terminal (a log file, CI, nohup,
    SLURM), where bars would be hidden: the plan, each source as it is fetched and rendered
    (with its decoded frames at most every ``interval`` seconds), each finished clip with a running
    count, and the writing of the rows. Each line is flushed at once."""

    def __init__(self, stream=None, interval: float = 10.0, clock=time.monotonic):
        self._stream = stream
        self._interval = interval
        self._clock = clock
        self._lock = threading.Lock()
        self._total = 0
        self._done = 0
        self._last: dict[str, float] = {}
        self._frames: dict[str, int] = {}

    def __call__(self, ev: BuildEvent) -> None:
        with self._lock:
            line = self._line(ev)
            if line:
                stream = self._stream or sys.stderr
                print(f"orbit build: {line}", file=stream, flush=True)

    def _line(self, ev: BuildEvent) -> str | None:
        sid = ev.source_id
        if ev.kind == "plan":
            self._total = ev.total or 0
            return f"{self._total} clip(s) to render, {ev.done or 0} already built"
        if ev.kind == "fetch":
            self._last[sid] = self._clock()
            return f"source {sid}: fetching and checking it"
        if ev.kind == "download":
            if self._clock() - self._last.get(sid, float("-inf")) < self._interval:
                return None
            self._last[sid] = self._clock()
            size = f" of {ev.total / 2**20:.1f} MiB" if ev.total else ""
            return f"source {sid}: downloaded {(ev.done or 0) / 2**20:.1f} MiB{size}"
        if ev.kind == "synthesize":
            if ev.done < ev.total and self._clock() - self._last.get(sid, float("-inf")) < self._interval:
                return None
            self._last[sid] = self._clock()
            return f"source {sid}: rendered {ev.done}/{ev.total} frames of the synthetic world"
        if ev.kind in ("note",):
            return f"source {sid}: {ev.message}"
        if ev.kind == "unavailable":
            return f"source {sid}: {ev.status}: {ev.message}"
        if ev.kind == "source":
            self._last[sid] = self._clock()
            self._frames[sid] = ev.total or 0
            return f"source {sid}: decoding {ev.total} source frames for its clips"
        if ev.kind == "frames":
            if self._clock() - self._last.get(sid, float("-inf")) < self._interval:
                return None
            self._last[sid] = self._clock()
            return f"source {sid}: {ev.done}/{self._frames.get(sid) or '?'} source frames"
        if ev.kind == "clip":
            self._done += 1
            return f"[{self._done}/{self._total}] clip {ev.clip_id}: {ev.status}"
        if ev.kind == "source_done":
            return f"source {sid}: all frames decoded; verifying its clips"
        if ev.kind == "write":
            return "writing the rows and the dataset card"
        return None

    def close(self) -> None:
        pass


def reporter(progress, stream=None) -> Callable[[BuildEvent], None]:
    """The event callback for ``build(progress=...)``: True gives bars on a terminal
    (:class:`TqdmProgress`) and plain lines otherwise (:class:`LineProgress`); a callable is used
    as is; None / False: nothing."""
    if progress is True:
        stream = stream or sys.stderr
        return TqdmProgress() if is_terminal(stream) else LineProgress(stream)
    if callable(progress):
        return progress
    return lambda ev: None


def is_terminal(stream) -> bool:
    """Whether ``stream`` is a terminal (False for a closed stream or one without ``isatty``)."""
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # no isatty, or a closed stream
        return False


class LineBar:
    """tqdm's interface (``update``, ``close``, ``set_postfix_str``) as plain lines: one when the
    stage starts, at most one every ``interval`` seconds, and one when it ends."""

    def __init__(self, total=None, desc: str = "", unit: str = "it", *, command: str = "orbit", stream=None,
                 interval: float = 10.0, clock=time.monotonic, **_ignored):
        self.total, self.desc, self.unit, self.n = total, desc, unit, 0
        self._command, self._stream, self._interval, self._clock = command, stream, interval, clock
        self._last = clock()
        self._closed = False
        self._say(f"{desc}: started" + (f" ({total} {unit})" if total else ""))

    def _say(self, text: str) -> None:
        print(f"{self._command}: {text}", file=self._stream or sys.stderr, flush=True)

    def _count(self) -> str:
        return f"{self.n}/{self.total} {self.unit}" if self.total else f"{self.n} {self.unit}"

    def update(self, n: int = 1) -> None:
        self.n += n
        if self._clock() - self._last >= self._interval:
            self._last = self._clock()
            self._say(f"{self.desc}: {self._count()}")

    def set_postfix_str(self, text: str) -> None:
        pass

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._say(f"{self.desc}: done, {self._count()}")


def stage_bars(command: str, stream=None, interval: float = 10.0):
    """The bar factory of a command: tqdm bars on a terminal, :class:`LineBar` lines otherwise."""
    stream = stream or sys.stderr
    if is_terminal(stream):
        from tqdm.auto import tqdm  # lazy: heavy optional dependency

        return lambda **kw: tqdm(file=stream, leave=False, dynamic_ncols=True, **kw)
    return lambda **kw: LineBar(command=command, stream=stream, interval=interval, **kw)
