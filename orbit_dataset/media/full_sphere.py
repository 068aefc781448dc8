"""Apply the full-sphere rule (:mod:`orbit_dataset.media.projection`) to a file: read its spherical
metadata (:mod:`orbit_dataset.media.spherical`), decode a few frames when the metadata does not
decide (through :mod:`orbit_dataset.media.video`, the one PyAV module), and refuse what is not
the whole sphere with :class:`~orbit_dataset.errors.NotFullSphereError`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from orbit_dataset.errors import InvalidInputError, NotFullSphereError
from orbit_dataset.media.projection import (
    FRAME_THRESHOLDS,
    FrameThresholds,
    ProjectionDecision,
    decide,
    measure_frame,
    median_measures,
)
from orbit_dataset.media.spherical import read_spherical_metadata
from orbit_dataset.media.video import VideoReader

#: Frames the test decodes, spread over the time range.
TEST_FRAMES = 5


def _sample_frames(path: Path, start: float, end: float | None, n: int) -> list[np.ndarray]:
    """Up to ``n`` RGB frames of ``path`` spread over [start, end) (end None: the stream's duration)."""
    with VideoReader(path) as reader:
        stop = end if end is not None else (reader.info.duration or start + 1.0)
        span = max(stop - start, 0.0)
        frames = []
        for k in range(n):
            t = start + span * k / n
            frame = next(reader.frames(start=t, end=end), None)
            if frame is not None:
                frames.append(np.array(frame.data))
        if not frames:  # a duration the container overstates: the first frame of the range
            frame = next(reader.frames(start=start, end=end), None)
            if frame is not None:
                frames.append(np.array(frame.data))
    return frames


def video_projection(path, *, override: str | None = None, start: float = 0.0, end: float | None = None,
                     n_frames: int = TEST_FRAMES, thresholds: FrameThresholds = FRAME_THRESHOLDS) -> ProjectionDecision:
    """Decide whether the video ``path`` is the whole sphere (the rule of :func:`~.projection.decide`).

    ``override`` (``"equirectangular"``) decides without reading anything; otherwise the file's
    spherical metadata, else :func:`~.projection.measure_frame` on ``n_frames`` frames of
    [start, end) (median). Never raises for a refusal: see :func:`require_full_sphere`.
    """
    if override is not None:
        return decide(None, None, override, thresholds)
    meta = read_spherical_metadata(path)
    first = decide(meta, None, None, thresholds) if meta is not None and meta.projection is not None else None
    if first is not None:
        return first
    frames = _sample_frames(Path(path), float(start), end, int(n_frames))
    if not frames:
        raise InvalidInputError(f"{path}: no frame decodes in [{start}, {end}) s to test whether it is a 360° video")
    return decide(meta, median_measures([measure_frame(f) for f in frames]), None, thresholds)


def image_projection(image: np.ndarray, *, override: str | None = None,
                     thresholds: FrameThresholds = FRAME_THRESHOLDS) -> ProjectionDecision:
    """The rule on one panorama image (uint8 (H, W, 3) or (H, W)): the override, else the frame test."""
    if override is not None:
        return decide(None, None, override, thresholds)
    return decide(None, measure_frame(image), None, thresholds)


def refusal(what: str, decision: ProjectionDecision) -> NotFullSphereError:
    """The :class:`NotFullSphereError` naming what was seen in ``decision`` and the fix."""
    seen = "; ".join(d.seen for d in decision.defects)
    how = "its spherical metadata" if decision.method == "metadata" else "its frames"
    return NotFullSphereError(
        f"{what} is not a whole-sphere equirectangular video ({how}): {seen}. Convert it to a mono equirectangular "
        "360° video (a VR180 or cropped panorama cannot be), or pass --projection equirectangular if it is the "
        "whole sphere after all", decision.defects)


def require_full_sphere(path, *, override: str | None = None, start: float = 0.0, end: float | None = None,
                        n_frames: int = TEST_FRAMES, thresholds: FrameThresholds = FRAME_THRESHOLDS,
                        what: str | None = None) -> ProjectionDecision:
    """:func:`video_projection`, raising :class:`NotFullSphereError` when it is not the whole sphere."""
    decision = video_projection(path, override=override, start=start, end=end, n_frames=n_frames,
                                thresholds=thresholds)
    if not decision.full_sphere:
        raise refusal(what or str(path), decision)
    return decision
