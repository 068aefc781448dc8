"""Load a built ORBIT dataset folder through Hugging Face ``datasets``, with frames decoded lazily by PyAV.

A folder written by ``orbit build`` (default ``./orbit``) is a plain Hugging Face
dataset: parquet shards plus a ``README.md`` whose YAML lists one config per
release. ``datasets.load_dataset("orbit", "mini", split="test")`` reads it with no
code of ours; :func:`load` adds what ``datasets`` cannot do without torch: it
builds whatever is missing and sets :class:`FrameDecoder` as the transform, which
decodes each clip's video with PyAV (:mod:`orbit_dataset.video`) into
``frames`` uint8 (T, H, W, 3), keeping frames, timestamps and poses aligned.

The row schema (:func:`features`) is shared with the builder. Conventions
(:mod:`orbit_dataset.conventions`): ``world_from_camera`` 4x4, metres, OpenCV
camera axes; ``K`` has pixel centres at integer coordinates (COLMAP adds 0.5);
``timestamps`` are clip times ``i / fps`` in seconds, ``source_times`` the same
frames on the 360° source's timeline.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from .errors import InvalidInputError, NotABuildError

#: Sub-folders of a dataset folder (paths in rows are relative to the folder).
DATA_DIR = "data"
VIDEO_DIR = "videos"
FRAMES_DIR = "frames"
STATE_DIR = ".orbit"
MANIFEST_NAME = "manifest.json"
#: File name of frame ``i`` in a clip's image folder (``--format frames``).
FRAME_NAME = "{:06d}.png"
#: Layout version of the dataset folder (bumped when rows or paths change meaning).
LAYOUT_VERSION = 1

#: Scalar string columns of a row, in order.
_STRING_COLUMNS = ("clip_id", "release", "release_version", "split", "video", "frames_dir", "orientation",
                   "rotation_mode", "noise_level", "trajectory_hash", "source_id", "source_url", "license",
                   "attribution")


def tag_column(tag: str) -> str:
    """Name of the bool column of challenge ``tag`` (``tag_crowd``): filter with it at load time."""
    return f"tag_{tag}"


def features(tag_vocabulary: Sequence[str]):
    """The ``datasets.Features`` of one clip row.

    Columns (T = frames of the clip):
        clip_id, release, release_version, split: strings.
        video: the encoded clip, path relative to the dataset folder; frames_dir: its image
            folder (``FRAME_NAME`` files) or None.
        n_frames (int32), fps (float64), width, height (int32), hfov_deg (float64), orientation.
        K: Array2D (3, 3) float64, pixel centres at integer coordinates.
        timestamps: (T,) float64 clip time i / fps; source_times: (T,) float64 on the source.
        world_from_camera: Array3D (T, 4, 4) float64, metres, OpenCV camera axes.
        tags: List(ClassLabel(tag_vocabulary)); ``tag_<name>``: one bool column per tag.
        rotation_mode, noise_level, rotation_seed (int64), trajectory_hash: the view trajectory.
        source_id, source_url, license, attribution, scale_factor (SfM -> metric, float64).
    """
    from datasets import Array2D, Array3D, ClassLabel, Features, List, Value

    cols = {
        "clip_id": Value("string"), "release": Value("string"), "release_version": Value("string"),
        "split": Value("string"), "video": Value("string"), "frames_dir": Value("string"),
        "n_frames": Value("int32"), "fps": Value("float64"), "width": Value("int32"), "height": Value("int32"),
        "hfov_deg": Value("float64"), "orientation": Value("string"),
        "K": Array2D((3, 3), "float64"),
        "timestamps": List(Value("float64")), "source_times": List(Value("float64")),
        "world_from_camera": Array3D((None, 4, 4), "float64"),
        "tags": List(ClassLabel(names=list(tag_vocabulary))),
    }
    cols.update({tag_column(t): Value("bool") for t in tag_vocabulary})
    cols.update({
        "rotation_mode": Value("string"), "noise_level": Value("string"), "rotation_seed": Value("int64"),
        "trajectory_hash": Value("string"), "source_id": Value("string"), "source_url": Value("string"),
        "license": Value("string"), "attribution": Value("string"), "scale_factor": Value("float64"),
    })
    return Features(cols)


def clip_row(release, clip, video: str, frames_dir: str | None) -> dict:
    """The row of ``clip`` (a release ``Clip``) for :func:`features`; poses are computed here
    (``world_from_rig @ rig_from_view``, after the trajectory hash check)."""
    source = release.sources[clip.source_id]
    vocab = tuple(release.tag_vocabulary)
    return {
        "clip_id": clip.id, "release": release.name, "release_version": str(release.version),
        "split": clip.split, "video": video, "frames_dir": frames_dir,
        "n_frames": int(clip.n_frames), "fps": float(clip.fps), "width": int(clip.width),
        "height": int(clip.height), "hfov_deg": float(clip.hfov_deg), "orientation": clip.orientation,
        "K": np.asarray(clip.K, dtype=np.float64),
        "timestamps": np.asarray(clip.timestamps, dtype=np.float64),
        "source_times": np.asarray(clip.source_times, dtype=np.float64),
        "world_from_camera": np.asarray(clip.world_from_camera(), dtype=np.float64),
        "tags": [vocab.index(t) for t in clip.tags],
        **{tag_column(t): t in clip.tags for t in vocab},
        "rotation_mode": clip.mode, "noise_level": clip.noise, "rotation_seed": int(clip.rotation["seed"]),
        "trajectory_hash": clip.trajectory_hash, "source_id": source.id, "source_url": source.url,
        "license": source.license, "attribution": source.attribution, "scale_factor": float(clip.scale_factor),
    }


def rows_table(rows: list[dict], tag_vocabulary: Sequence[str]):
    """A ``pyarrow.Table`` of ``rows`` whose schema carries the ``datasets`` features (parquet metadata)."""
    from datasets import Dataset

    feats = features(tag_vocabulary)
    columns = {name: [r[name] for r in rows] for name in feats}
    return Dataset.from_dict(columns, features=feats).data.table


def tag_filters(challenges: Iterable[str] | None = None, clip_ids: Iterable[str] | None = None,
                split: str | None = None):
    """``filters=`` for ``load_dataset`` (pushed down to parquet): any of ``challenges``, AND
    ``clip_id in clip_ids``, AND ``split``. None when nothing is asked.

    Returns a list of AND-lists (disjunctive normal form, as pyarrow's ``filters_to_expression``).
    """
    common = []
    if clip_ids is not None:
        common.append(("clip_id", "in", sorted(set(clip_ids))))
    if split is not None:
        common.append(("split", "==", split))
    tags = sorted(set(challenges)) if challenges is not None else None
    if tags is not None and not tags:
        raise InvalidInputError("challenges must name at least one tag (or be None for all clips)")
    if tags:
        return [[(tag_column(t), "==", True), *common] for t in tags]
    return [common] if common else None


# --------------------------------------------------------------------------- frames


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
    from .video import VideoReader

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


# --------------------------------------------------------------------------- load


def load(release: str = "mini", challenges: Iterable[str] | None = None, split: str | None = "test", *,
         root: str | os.PathLike = "orbit", clip_ids: Iterable[str] | None = None, build: bool = True,
         frame_range=None, stride: int = 1, decode: bool = True, threads: int = 0,
         workers: int | None = None, format: str = "video", progress=True, source_cache=None, cache_dir=None,
         **load_kwargs):
    """Build what is missing of ``release`` in ``root`` and load it with ``datasets``, frames lazily decoded.

    Args:
        release: release name (``"mini"`` is embedded in the package) or a release folder.
        challenges: keep the clips with any of these tags (None: all).
        split: split to return (``"test"``); None returns a ``DatasetDict`` of every split.
        root: the dataset folder (created by the build when missing).
        clip_ids: keep only these clips.
        build: False only loads what is built (raises ``NotABuildError`` if a selected clip is missing).
        frame_range, stride, decode, threads: :class:`FrameDecoder` options.
        workers, format: passed to the build (``orbit_builder.build.build``); source_cache: its
            source cache (default ``root/.orbit/sources``).
        progress: the build's progress, when something has to be built: True (default) draws
            bars on stderr on a terminal and writes plain progress lines to stderr otherwise (as
            ``datasets`` shows its own bars); None or False: silent; or a callable taking
            ``orbit_builder.progress.BuildEvent``. Nothing is shown when everything is built.
        cache_dir, load_kwargs: passed to ``datasets.load_dataset``.

    Returns:
        ``datasets.Dataset`` (or ``DatasetDict``) with :class:`FrameDecoder` set as its transform:
        ``row["frames"]`` is uint8 (T, H, W, 3), aligned with ``row["timestamps"]`` and
        ``row["world_from_camera"]`` (T, 4, 4).
    """
    import datasets

    root = Path(root)
    from orbit_builder.build import build as build_release
    from orbit_builder.build import missing_clips, resolve_release

    rel = resolve_release(release)
    selected = rel.select(challenges=challenges, clip_ids=clip_ids, split=split)
    if not selected:
        raise InvalidInputError(f"no clip of release {rel.name!r} matches challenges={challenges!r}, "
                                f"clip_ids={clip_ids!r}, split={split!r}")
    missing = missing_clips(root, rel, selected, format=format)
    if missing:
        if not build:
            raise NotABuildError(f"{len(missing)} selected clip(s) of {rel.name!r} are not built in {root} "
                                 f"(first: {missing[0]}); call load(..., build=True) or run `orbit build`")
        report = build_release(rel, root, challenges=challenges, clip_ids=clip_ids, split=split,
                               workers=workers, format=format, progress=progress, wait=True,
                               cache_dir=source_cache)
        report.raise_for_failures()
    filters = tag_filters(challenges, clip_ids=[c.id for c in selected] if clip_ids is not None else None)
    if filters is not None:
        load_kwargs["filters"] = filters
    ds = datasets.load_dataset(str(root.resolve()), rel.name, split=split, cache_dir=cache_dir, **load_kwargs)
    return with_frames(ds, root, frame_range=frame_range, stride=stride, decode=decode, threads=threads)
