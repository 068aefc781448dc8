"""builder/annotate/catalog/progress.py: plain lines off a terminal, bars on one."""

from __future__ import annotations

import io

from orbit_builder.annotate.catalog.progress import CatalogueBars, CatalogueLines, catalogue_progress
from orbit_builder.annotate.catalog.run import CatalogueEvent as E


class _Tty(io.StringIO):
    def isatty(self):
        return True


def test_lines_name_each_video_and_count_the_chunks():
    out = io.StringIO()
    p = catalogue_progress(out)
    assert isinstance(p, CatalogueLines)
    for ev in (E("video", "street", status="fetched", total=2, done=1),
               E("video", "junk", status="unfetchable", message="fetch [checksum-mismatch]: ..."),
               E("plan", total=1, done=1, videos=2), E("start", "street", "k01"),
               E("chunk", "street", "k01", status="crashed", message="the worker process annotating it was killed")):
        p(ev)
    assert out.getvalue().splitlines() == [
        "orbit annotate: video street: 2 chunks (1 finished before)",
        "orbit annotate: video junk: unfetchable: fetch [checksum-mismatch]: ...",
        "orbit annotate: 2 videos: 1 chunks to annotate, 1 finished before (kept)",
        "orbit annotate: chunk street/k01: started",
        "orbit annotate: [1/1] chunk street/k01: crashed: the worker process annotating it was killed"]


def test_bars_on_a_terminal_count_videos_whose_chunks_all_ended():
    tty = _Tty()
    p = catalogue_progress(tty)
    assert isinstance(p, CatalogueBars)
    p(E("video", "a", status="fetched", total=2, done=0))
    p(E("video", "b", status="fetched", total=1, done=1))  # finished before: counted at once
    p(E("plan", total=2, done=1, videos=2))
    assert (p._videos.n, p._chunks.n, p._chunks.total) == (1, 1, 3)
    p(E("chunk", "a", "k00", status="done"))
    assert p._videos.n == 1
    p(E("chunk", "a", "k01", status="done"))
    assert (p._videos.n, p._chunks.n) == (2, 3)
    p.close()
