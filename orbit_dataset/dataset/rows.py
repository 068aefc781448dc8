"""The rows of a built dataset folder: the Hugging Face ``datasets`` schema shared by the
builder (which writes the parquet shards) and the loader, and the filters that select clips.

Conventions (:mod:`orbit_dataset.conventions`): ``world_from_camera`` 4x4, metres, OpenCV
camera axes; ``K`` has pixel centres at integer coordinates (COLMAP adds 0.5);
``timestamps`` are clip times ``i / fps`` in seconds, ``source_times`` the same frames on
the 360° source's timeline.
"""

from __future__ import annotations

from typing import Iterable, Sequence

import numpy as np

from orbit_dataset.errors import InvalidInputError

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
    from datasets import Array2D, Array3D, ClassLabel, Features, List, Value  # lazy: heavy optional dependency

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
    from datasets import Dataset  # lazy: heavy optional dependency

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
