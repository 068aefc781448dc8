"""Render keys: the hash of everything that decides a clip's pixels, and the manifest-entry check.

A clip is complete when the manifest lists it with its current :func:`clip_key` and its
video still has the recorded size and mtime (or SHA-256, after a copy):
:func:`entry_is_complete`. :class:`RenderSettings` are part of the key.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from orbit_dataset.loading import FRAME_NAME

from .state import file_stat

#: Bump when the render of identical metadata changes on purpose (re-renders every clip).
RENDER_KEY_VERSION = 3
@dataclass(frozen=True)
class RenderSettings:
    """Encoder/renderer settings (part of each clip's key: changing one re-renders).
    None = the pipeline's default (:class:`orbit_builder.pipeline.ClipJob`)."""

    crf: int | None = None
    preset: str | None = None
    gop: int | None = None
    antialias: bool | None = None
    x264_params: str | None = None

    def job_kwargs(self) -> dict:
        return {k: v for k, v in dataclasses.asdict(self).items() if v is not None}

    def effective(self) -> dict:
        from .pipeline import ClipJob

        names = {f.name for f in dataclasses.fields(self)}
        defaults = {f.name: f.default for f in dataclasses.fields(ClipJob) if f.name in names}
        return {**defaults, **self.job_kwargs()}


def _digest(obj) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=_json_default).encode()).hexdigest()


def _json_default(o):
    if isinstance(o, np.ndarray):
        return hashlib.sha256(np.ascontiguousarray(o, dtype="<f8").tobytes()).hexdigest()
    if isinstance(o, (np.integer, np.floating)):
        return o.item()
    if isinstance(o, tuple):
        return list(o)
    raise TypeError(f"not JSON-able: {type(o).__name__}")


def clip_key(release, clip, settings: RenderSettings) -> str:
    """Hash of everything that decides a clip's pixels: source identity, source times, view
    trajectory, output frame rate, expected fingerprints, render settings."""
    s = release.sources[clip.source_id]
    return _digest({
        "v": RENDER_KEY_VERSION,
        "source": [s.id, s.url, s.sha256, s.width, s.height, s.fps],
        "clip": [clip.id, np.asarray(clip.source_times, dtype=np.float64), clip.rotation, clip.trajectory_hash,
                 float(clip.fps), list(clip.frame_fingerprints)],
        "settings": settings.effective(),
    })


def entry_is_complete(root: Path, entry: dict | None, key: str, want_frames: bool = False) -> bool:
    """Whether a manifest entry still describes a complete clip on disk: same render key, and a
    video with the recorded size and mtime, or (after a copy that changed mtimes) the recorded
    SHA-256, in which case ``entry``'s mtime is updated. With ``want_frames`` also its image folder."""
    if not entry or entry.get("key") != key:
        return False
    video = Path(root) / entry["video"]
    try:
        size, mtime = file_stat(video)
    except FileNotFoundError:
        return False
    if size != entry["video_size"]:
        return False
    if mtime != entry["video_mtime_ns"]:
        from .sources import sha256_file

        if sha256_file(video) != entry["video_sha256"]:
            return False
        entry["video_mtime_ns"] = mtime  # same bytes (the folder was copied): remember the new mtime
    if want_frames:
        fd = entry.get("frames_dir")
        if not fd or not (Path(root) / fd / FRAME_NAME.format(entry["n_frames"] - 1)).is_file():
            return False
    return True
