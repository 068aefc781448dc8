"""Decode plans: which stretches of a source to decode, and where to seek instead of decoding through.

The clips cut from one source need the union of their source times. Sorted, that union
falls into runs of nearby frames separated by gaps (minutes, between clips of a long 360°
video; one or more frames, for a clip that takes every k-th source frame). Across a gap the
decoder either decodes through (every frame of the gap, thrown away) or seeks: it restarts
at the last keyframe at or before the next run and decodes from there, plus a fixed cost
of the seek itself (the demuxer's jump and a flushed decoder pipeline). A plan picks,
gap by gap, the cheaper of the two, judged from the stream's real keyframe times
(:meth:`orbit_dataset.media.video.VideoReader.keyframe_times`), never from an assumed GOP.

Clips that overlap or sit close share one decode: they are one run, or two runs whose
gap is cheaper to decode through. Frames are still matched to clips by timestamp within
a tolerance (:meth:`~orbit_dataset.media.video.VideoReader.frames_at`), so a plan changes
which frames are *decoded*, never which frames are *delivered*: the rendered clips are
bit-identical with or without it.

:func:`assumed_keyframes` stands in for the keyframe times of a source not downloaded yet
(``orbit build --plan``): a fixed keyframe interval.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from orbit_dataset.errors import InvalidInputError

#: What one seek costs beyond the frames it decodes, in decoded-frame equivalents: the demuxer's
#: jump, and the frames in flight in a frame-threaded decoder that a flush throws away.
SEEK_COST_FRAMES = 4.0


@dataclass(frozen=True)
class DecodePlan:
    """A source's decode plan.

    Attributes:
        times: (N,) sorted unique source times (s) the clips need.
        seek_at: positions in ``times`` where decoding restarts from the keyframe before
            that time (the first position is implied: decoding always starts from the
            keyframe before ``times[0]``).
        frames_decoded: predicted frames the decoder produces (frames matched plus those
            decoded only to reach them: from each segment's keyframe to its last frame).
        fps: the source frame rate the prediction assumed.
    """

    times: np.ndarray
    seek_at: tuple[int, ...]
    frames_decoded: int
    fps: float

    @property
    def frames_matched(self) -> int:
        return int(len(self.times))

    @property
    def segments(self) -> list[tuple[float, float]]:
        """(first time, last time) of each stretch decoded without a seek."""
        starts = [0, *self.seek_at]
        ends = [*self.seek_at, len(self.times)]
        return [(float(self.times[a]), float(self.times[b - 1])) for a, b in zip(starts, ends)]


def assumed_keyframes(duration_s: float, keyframe_interval_s: float) -> np.ndarray:
    """Keyframe times (s) of a stream with a keyframe every ``keyframe_interval_s`` seconds."""
    if not keyframe_interval_s > 0:
        raise InvalidInputError(f"keyframe interval must be > 0 s; got {keyframe_interval_s!r}")
    return np.arange(0.0, max(float(duration_s), 0.0) + keyframe_interval_s, keyframe_interval_s)


def plan_decode(times, fps: float, keyframes, *, tolerance: float | None = None,
                seek_cost_frames: float = SEEK_COST_FRAMES) -> DecodePlan:
    """Plan the decoding of the source times ``times`` (any order, repeats allowed).

    Args:
        times: source times (s) the clips need.
        fps: source frame rate (> 0).
        keyframes: the stream's keyframe presentation times (s); empty or None: only the
            stream start (every gap is decoded through).
        tolerance: timestamp matching tolerance (default half a frame), as in ``frames_at``.
        seek_cost_frames: the fixed cost of a seek in decoded-frame equivalents.

    Returns:
        :class:`DecodePlan` (``seek_at`` feeds ``VideoReader.frames_at``).
    """
    if not fps > 0:
        raise InvalidInputError(f"fps must be > 0 to plan a decode; got {fps!r}")
    t = np.unique(np.asarray(times, dtype=np.float64))
    tol = 0.5 / fps if tolerance is None else float(tolerance)
    if t.size == 0:
        return DecodePlan(t, (), 0, float(fps))
    keys = np.unique(np.asarray([] if keyframes is None else keyframes, dtype=np.float64))
    if keys.size == 0 or keys[0] > 0:
        keys = np.concatenate([[min(0.0, float(t[0]))], keys])

    def key_before(x: float) -> float:
        i = int(np.searchsorted(keys, x + 1e-9, side="right")) - 1
        return float(keys[max(i, 0)])

    def frames_between(a: float, b: float) -> float:
        """Frames decoded from time ``a`` up to and including ``b``."""
        return max(0.0, (b - a) * fps) + 1.0

    seek_at: list[int] = []
    decoded = frames_between(key_before(t[0] - tol), t[0])
    for k in range(1, t.size):
        through = frames_between(t[k - 1], t[k]) - 1.0  # the gap's frames and t[k] itself
        key = key_before(t[k] - tol)
        seek = seek_cost_frames + frames_between(key, t[k]) if key > t[k - 1] + tol else np.inf
        if seek < through:
            seek_at.append(k)
            decoded += frames_between(key, t[k])
        else:
            decoded += through
    return DecodePlan(t, tuple(seek_at), int(round(decoded)), float(fps))
