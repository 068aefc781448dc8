"""Stage 1 of :mod:`orbit_builder.annotate`: the equirectangular frames of a time range.

A ``synthetic://`` source is rendered frame by frame (exact, no codec); any other file or URL is
fetched by :func:`orbit_builder.sources.fetch.fetch_source` (not verified: there is no release
yet) and decoded with :class:`orbit_dataset.media.video.VideoReader`. Times are seconds on the
source timeline (a decoded frame's presentation time; a synthetic frame i is at i / fps).

Any storage of the whole sphere is taken as it comes (2:1, stretched to 16:9, odd sizes, a
non-square sample aspect; MP4 or WebM): before decoding, the file must be the whole sphere by
:func:`orbit_dataset.media.full_sphere.require_full_sphere` (its spherical metadata, else a test
on a few of the range's frames; ``projection="equirectangular"`` declares it instead), else
:class:`~orbit_dataset.errors.NotFullSphereError` names what was seen.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np

from orbit_builder.sources.fetch import fetch_source
from orbit_dataset.errors import InvalidInputError
from orbit_dataset.media.full_sphere import require_full_sphere
from orbit_dataset.media.projection import ProjectionDecision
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


def _check_range(start: float, end: float | None) -> None:
    if start < 0 or (end is not None and end <= start):
        raise InvalidInputError(f"--start/--end must satisfy 0 <= start < end; got start={start}, end={end}")


def projection_decision(video: str, path: Path | None, start: float, end: float | None,
                        projection: str | None = None) -> ProjectionDecision | None:
    """The full-sphere decision on the file ``path`` over [start, end) (``projection``: None, decide from
    metadata or frames, or ``"equirectangular"``, declared); None for ``synthetic://`` (rendered as the
    whole sphere, nothing to test).

    Raises:
        NotFullSphereError: the file is not the whole sphere (VR180, stereo, a crop, a flat video).
    """
    _check_range(start, end)
    if path is None:
        return None
    return require_full_sphere(path, override=projection, start=start, end=end, what=str(video))


def iter_frames(video: str, path: Path | None, start: float, end: float | None,
                projection: str | None = None, *, checked: bool = False) -> Iterator[tuple[float, np.ndarray]]:
    """Yield (time s, (H, W, 3) uint8 RGB equirect at its stored size) for ``start <= time < end`` (end None =
    to the end). ``projection``: None (decide from metadata or frames) or ``"equirectangular"`` (declared);
    ``checked``: :func:`projection_decision` already accepted the file (the test is not run again).

    Raises:
        NotFullSphereError: the file is not the whole sphere (VR180, stereo, a crop, a flat video).
    """
    _check_range(start, end)
    if path is None:
        spec = parse_synthetic_url(video)
        first = int(np.ceil(start * spec.fps - 1e-9))
        last = spec.n_frames if end is None else min(spec.n_frames, int(np.ceil(end * spec.fps - 1e-9)))
        for i in range(first, last):
            yield i / spec.fps, render_frame(spec, i)
        return
    if not checked:
        projection_decision(video, path, start, end, projection)
    with VideoReader(path) as reader:
        for frame in reader.frames(start=start, end=end):
            yield float(frame.time), np.asarray(frame.data)
