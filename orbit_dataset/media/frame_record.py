"""Frame records: the per-frame hashes a :class:`~orbit_dataset.media.video.VideoWriter` keeps
beside each video it encodes (``.<name>.frames.json``), and the libx264 build read from a file.
Pure Python (no PyAV): ``orbit verify --exact`` compares them with a release's expected bytes."""

from __future__ import annotations

import json
from pathlib import Path


def frame_record_path(video) -> Path:
    """Where :class:`VideoWriter` (``frame_record=True``) keeps the frame hashes of ``video``."""
    video = Path(video)
    return video.with_name(f".{video.name}.frames.json")


def read_frame_record(video) -> dict | None:
    """The frame record written with ``video`` ({"video_sha256", "frame_sha256", "x264",
    "versions"}), or None if there is none."""
    try:
        return json.loads(frame_record_path(video).read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return None


def x264_version(path) -> str | None:
    """The libx264 build that encoded ``path`` ("core 164 r3108 31e19f9"), read from the
    user-data SEI x264 writes into its first frame; None if there is none."""
    with open(path, "rb") as f:
        head = f.read(1 << 16)
    k = head.find(b"x264 - core ")
    if k < 0:
        return None
    end = head.find(b" - ", k + 12)
    return head[k + 7 : end if end > 0 else k + 40].decode("ascii", "replace")
