"""Chunks of a catalogue video: the pure plan (no decoding) of which frames each annotation gets.

A video's range (its row's ``start``/``end``) holds ``F`` frames. It is cut into
``n = ceil(F / chunk_frames)`` chunks of consecutive frames that **do not overlap** (the paper's
2,000-frame chunks do not): every frame of the range is in exactly one chunk. The chunks are made
as even as possible (their sizes differ by at most one frame, none is over ``chunk_frames``), so
that no chunk is a short tail that would be refused as too short; e.g. 2,100 frames at the default
2,000 make two chunks of 1,050, not 2,000 + 100.

Each chunk is annotated on its own (its own SfM, its own gravity and scale), so its segments are
separate trajectories of the video: a recipe source per segment, as ``orbit annotate`` makes.
Nothing joins two chunks' trajectories across a border (their frames, scales and world frames are
unrelated): a clip never spans a border.

A chunk is given to ``annotate`` as a time range that holds exactly its frames: frame ``i`` is at
``i / fps`` on the source timeline, and the range is ``[(a - 0.5) / fps, (b - 0.5) / fps)`` for
frames ``a .. b-1`` (half a frame from each border, robust to the small timestamp jitter of a real
file); the first chunk starts at the row's ``start`` and the last ends at its ``end`` (None: to
the end of the video, whatever the container's frame count claims).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from orbit_builder.annotate.refusals import MIN_FRAMES
from orbit_dataset.errors import InvalidInputError

#: The paper's chunk length (frames).
DEFAULT_CHUNK_FRAMES = 2000


@dataclass(frozen=True)
class Chunk:
    """One chunk of one video.

    Attributes:
        video: the video's catalogue name; index: the chunk's place in it (0-based).
        first: its first frame (index on the source, frame ``i`` at ``i / fps``); n_frames: its frames.
        start_s, end_s: the time range ``annotate`` is given (``end_s`` None: to the end of the video).
    """

    video: str
    index: int
    first: int
    n_frames: int
    start_s: float
    end_s: float | None

    @property
    def id(self) -> str:
        """Its folder under the video's: ``k00``, ``k01``, ..."""
        return f"k{self.index:02d}"

    @property
    def key(self) -> str:
        """``<video>/<chunk>``: its folder under the output folder."""
        return f"{self.video}/{self.id}"

    def to_dict(self) -> dict:
        return {**asdict(self), "id": self.id}


def frame_range(n_frames: int, fps: float, start: float = 0.0, end: float | None = None) -> tuple[int, int]:
    """The source frames ``[a, b)`` of the time range ``[start, end)`` of a video of ``n_frames`` at ``fps``."""
    a = max(0, math.ceil(start * fps - 1e-9))
    b = n_frames if end is None else min(n_frames, math.ceil(end * fps - 1e-9))
    return a, max(a, b)


def plan_chunks(video: str, n_frames: int, fps: float, chunk_frames: int = DEFAULT_CHUNK_FRAMES, *,
                start: float = 0.0, end: float | None = None) -> list[Chunk]:
    """The chunks of a video (see the module docstring); [] when its range holds no frame.

    Args:
        video: its name; n_frames, fps: the whole video's frame count and rate.
        chunk_frames: the most frames in a chunk (>= :data:`~orbit_builder.annotate.refusals.MIN_FRAMES`).
        start, end: the range annotated (seconds; ``end`` None: to the end).

    Raises:
        InvalidInputError: ``chunk_frames`` too small, or a rate that is not > 0.
    """
    if not isinstance(chunk_frames, int) or isinstance(chunk_frames, bool) or chunk_frames < MIN_FRAMES:
        raise InvalidInputError(f"--chunk-frames must be an integer >= {MIN_FRAMES} (a shorter chunk is refused as "
                                f"too short); got {chunk_frames!r}")
    if not fps > 0:
        raise InvalidInputError(f"video {video}: frame rate must be > 0; got {fps!r}")
    a, b = frame_range(n_frames, fps, start, end)
    total = b - a
    if total <= 0:
        return []
    n = math.ceil(total / chunk_frames)
    sizes = [total // n + (1 if k < total % n else 0) for k in range(n)]
    chunks, first = [], a
    for k, size in enumerate(sizes):
        last = k == n - 1
        t0 = float(start) if k == 0 else (first - 0.5) / fps
        t1 = end if last else (first + size - 0.5) / fps
        chunks.append(Chunk(video, k, first, size, t0, None if t1 is None else float(t1)))
        first += size
    return chunks
