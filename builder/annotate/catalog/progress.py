"""Progress of ``orbit annotate --catalog`` (:class:`~.run.CatalogueEvent` s): two bars on a terminal
(videos finished, chunks finished) and plain lines otherwise (a log file, CI, nohup, SLURM), as
every long command does (:mod:`orbit_builder.progress`)."""

from __future__ import annotations

import sys

from orbit_builder.progress import is_terminal


class CatalogueLines:
    """One line per video planned or unusable, per chunk started and per chunk ended."""

    def __init__(self, stream=None, command: str = "orbit annotate"):
        self._stream, self._command = stream, command
        self._total = self._done = 0

    def _say(self, text: str) -> None:
        print(f"{self._command}: {text}", file=self._stream or sys.stderr, flush=True)

    def __call__(self, ev) -> None:
        if ev.kind == "video":
            if ev.status == "fetched":
                self._say(f"video {ev.video}: {ev.total} chunks ({ev.done} finished before)")
            else:
                self._say(f"video {ev.video}: {ev.status}: {ev.message}")
        elif ev.kind == "plan":
            self._total = ev.total or 0
            self._say(f"{ev.videos} videos: {ev.total} chunks to annotate, {ev.done} finished before (kept)")
        elif ev.kind == "start":
            self._say(f"chunk {ev.video}/{ev.chunk}: started")
        elif ev.kind == "chunk":
            self._done += 1
            tail = f": {ev.message}" if ev.message else ""
            self._say(f"[{self._done}/{self._total}] chunk {ev.video}/{ev.chunk}: {ev.status}{tail}")

    def close(self) -> None:
        pass


class CatalogueBars:
    """tqdm bars: videos whose chunks have all ended, and chunks ended (the last one in the postfix)."""

    def __init__(self, stream=None):
        from tqdm.auto import tqdm  # lazy: heavy optional dependency

        self._tqdm, self._stream = tqdm, stream or sys.stderr
        self._videos = self._chunks = None
        self._left: dict[str, int] = {}

    def __call__(self, ev) -> None:
        if ev.kind == "video":
            self._left[ev.video] = (ev.total or 0) - (ev.done or 0)
            if ev.status != "fetched":
                self._tqdm.write(f"video {ev.video}: {ev.status}: {ev.message}", file=self._stream)
        elif ev.kind == "plan":
            self._videos = self._tqdm(total=ev.videos, desc="videos", unit="video", position=0, file=self._stream)
            self._chunks = self._tqdm(total=(ev.total or 0) + (ev.done or 0), initial=ev.done or 0, desc="chunks",
                                      unit="chunk", position=1, file=self._stream)
            self._videos.update(sum(1 for n in self._left.values() if n == 0))
        elif ev.kind == "chunk" and self._chunks is not None:
            self._chunks.update(1)
            self._chunks.set_postfix_str(f"{ev.video}/{ev.chunk}: {ev.status}")
            self._left[ev.video] = self._left.get(ev.video, 1) - 1
            if self._left[ev.video] == 0:
                self._videos.update(1)

    def close(self) -> None:
        for bar in (self._chunks, self._videos):
            if bar is not None:
                bar.close()


def catalogue_progress(stream=None):
    """Bars on a terminal, lines otherwise (on ``stream``, default stderr)."""
    stream = stream or sys.stderr
    return CatalogueBars(stream) if is_terminal(stream) else CatalogueLines(stream)
