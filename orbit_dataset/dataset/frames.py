"""Frames of built clips, decoded lazily with PyAV (:mod:`orbit_dataset.media.video`) as a
``datasets`` transform: ``row["frames"]`` uint8 (T, H, W, 3), aligned with
``row["timestamps"]`` and ``row["world_from_camera"]`` (T, 4, 4)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from orbit_dataset.errors import InvalidInputError, NotABuildError
from orbit_dataset.media.video import VideoReader


def frame_indices(n_frames: int, frame_range=None, stride: int = 1) -> np.ndarray:
    """Indices of the frames kept from a clip of ``n_frames``: ``range(n)[start:stop:stride]``.

    ``frame_range`` is None, a ``slice`` or a ``(start, stop)`` pair (Python slice semantics,
    negative values count from the end, ``stop`` exclusive).
    """
    if isinstance(stride, bool) or not isinstance(stride, (int, np.integer)) or stride < 1:
        raise InvalidInputError(f"stride must be an integer >= 1; got {stride!r}")
    if frame_range is None:
        sl = slice(None)
    elif isinstance(frame_range, slice):
        if frame_range.step not in (None, 1):
            raise InvalidInputError("give the step as stride=, not in frame_range")
        sl = frame_range
    else:
        try:
            start, stop = frame_range
        except (TypeError, ValueError):
            raise InvalidInputError(f"frame_range must be (start, stop) or a slice; got {frame_range!r}") from None
        sl = slice(start, stop)
    return np.arange(int(n_frames))[sl][::int(stride)]


def decode_frames(video: str | os.PathLike, timestamps: np.ndarray, fps: float, threads: int = 0) -> np.ndarray:
    """Decode the frames of ``video`` at clip ``timestamps`` (seconds, non-decreasing) by timestamp.

    Returns uint8 (T, H, W, 3) RGB. Raises ``FrameNotFoundError`` when a frame is missing
    (tolerance half a frame interval).
    """

    ts = np.asarray(timestamps, dtype=np.float64)
    path = Path(video)
    if not path.is_file():
        raise NotABuildError(f"clip video {path} is missing; rebuild it with `orbit build` (it resumes)")
    with VideoReader(path, threads=threads) as reader:
        if len(ts) == 0:
            return np.zeros((0, reader.info.height, reader.info.width, 3), np.uint8)
        out = np.empty((len(ts), reader.info.height, reader.info.width, 3), np.uint8)
        for k, frame in enumerate(reader.frames_at(ts, tolerance=0.5 / float(fps))):
            out[k] = frame.data
    return out


class FrameDecoder:
    """A ``datasets`` transform (``ds.set_transform(FrameDecoder(root))``) that adds ``frames``.

    For each row it keeps the frames ``frame_indices(n_frames, frame_range, stride)`` and
    returns, aligned with one another:

    * ``frames``: uint8 (T, H, W, 3) RGB decoded with PyAV by timestamp (only when the
      ``video`` column is in the batch and ``decode`` is true);
    * ``timestamps``, ``source_times``: (T,) float64; ``world_from_camera``: (T, 4, 4) float64;
    * ``frame_indices``: (T,) int64, the kept indices into the full clip; ``K``: (3, 3).

    Other columns pass through unchanged. Torch is never needed.

    Args:
        root: the dataset folder (row paths are relative to it).
        frame_range: None, ``(start, stop)`` or a slice over frame indices.
        stride: keep every ``stride``-th frame.
        decode: False keeps the alignment but skips decoding (poses only).
        threads: FFmpeg decoder threads (0 = FFmpeg's choice, 1 = one core).
    """

    def __init__(self, root, frame_range=None, stride: int = 1, decode: bool = True, threads: int = 0):
        self.root = Path(root)
        self.frame_range = frame_range
        self.stride = stride
        self.decode = decode
        self.threads = threads
        frame_indices(2, frame_range, stride)  # validate now, not at first access

    def __call__(self, batch: dict) -> dict:
        out = dict(batch)
        n_rows = len(next(iter(batch.values()))) if batch else 0
        if "n_frames" in batch:
            lengths = batch["n_frames"]
        elif "timestamps" in batch:
            lengths = [len(t) for t in batch["timestamps"]]
        else:
            return out
        idx = [frame_indices(int(n), self.frame_range, self.stride) for n in lengths]
        out["frame_indices"] = idx
        for name in ("timestamps", "source_times", "world_from_camera"):
            if name in batch:
                out[name] = [np.asarray(v, dtype=np.float64)[i] for v, i in zip(batch[name], idx)]
        if "K" in batch:
            out["K"] = [np.asarray(k, dtype=np.float64) for k in batch["K"]]
        if self.decode and "video" in batch:
            times = out.get("timestamps")
            fps = batch.get("fps") or [None] * n_rows
            frames = []
            for r in range(n_rows):
                t = times[r] if times is not None else idx[r] / float(fps[r])
                frames.append(decode_frames(self.root / batch["video"][r], t, float(fps[r]), self.threads))
            out["frames"] = frames
        return out


def with_frames(dataset, root, frame_range=None, stride: int = 1, decode: bool = True, threads: int = 0):
    """Set :class:`FrameDecoder` as the transform of a ``Dataset`` or ``DatasetDict`` from
    ``load_dataset(root, ...)`` and return it (``set_transform`` works in place)."""
    decoder = FrameDecoder(root, frame_range=frame_range, stride=stride, decode=decode, threads=threads)
    parts = dataset.values() if hasattr(dataset, "values") and not hasattr(dataset, "set_transform") else [dataset]
    for part in parts:
        part.set_transform(decoder)
    return dataset
