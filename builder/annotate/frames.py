"""Stage 1 of :mod:`orbit_builder.annotate`: the equirectangular frames of a time range.

A ``synthetic://`` source is rendered frame by frame (exact, no codec); any other file or URL is
fetched by :func:`orbit_builder.sources.fetch.fetch_source` (not verified: there is no release
yet) and decoded with :class:`orbit_dataset.media.video.VideoReader`. Times are seconds on the
source timeline (a decoded frame's presentation time; a synthetic frame i is at i / fps).
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np

from orbit_builder.sources.fetch import fetch_source
from orbit_dataset.errors import InvalidInputError
from orbit_dataset.media.video import VideoReader
from orbit_dataset.release.model import Source
from orbit_dataset.synthetic import render_frame
from orbit_dataset.synthetic.spec import is_synthetic_url, parse_synthetic_url


def local_video(video: str, cache_dir: Path) -> Path | None:
    """A local file for ``video`` (fetched when it is a URL); None for ``synthetic://``."""
    if is_synthetic_url(video):
        return None
    stub = Source(id="annotate", url=str(video), license="-", attribution="-", projection="equirectangular",
                  width=0, height=0, fps=0.0, duration_s=0.0, fingerprint_times=(), fingerprints=())
    return Path(fetch_source(stub, cache_dir, verify=False))


def iter_frames(video: str, path: Path | None, start: float, end: float | None) -> Iterator[tuple[float, np.ndarray]]:
    """Yield (time s, (H, W, 3) uint8 RGB equirect) for ``start <= time < end`` (end None = to the end)."""
    if start < 0 or (end is not None and end <= start):
        raise InvalidInputError(f"--start/--end must satisfy 0 <= start < end; got start={start}, end={end}")
    if path is None:
        spec = parse_synthetic_url(video)
        first = int(np.ceil(start * spec.fps - 1e-9))
        last = spec.n_frames if end is None else min(spec.n_frames, int(np.ceil(end * spec.fps - 1e-9)))
        for i in range(first, last):
            yield i / spec.fps, render_frame(spec, i)
        return
    with VideoReader(path) as reader:
        for frame in reader.frames(start=start, end=end):
            img = np.asarray(frame.data)
            if img.shape[1] != 2 * img.shape[0]:
                raise InvalidInputError(f"{video}: frames are {img.shape[1]}x{img.shape[0]}, not 2:1 "
                                        "equirectangular; convert the video first")
            yield float(frame.time), img
