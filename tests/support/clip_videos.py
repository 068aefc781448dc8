"""Tiny real clip videos for a faked build (tests/support/eval_fixtures.fake_build writes
stand-in bytes): each frame a colour gradient with a bright square that moves with the frame
index, encoded with PyAV, so thumbnails decoded from them are real and differ frame to frame."""

from __future__ import annotations

import dataclasses

from pathlib import Path

import numpy as np

from orbit_dataset.dataset.layout import Manifest, file_stat
from orbit_dataset.media.video import VideoWriter


def clip_frame(i: int, n: int, width: int = 96, height: int = 64, hue: int = 0) -> np.ndarray:
    """Frame ``i`` of ``n``: uint8 (height, width, 3)."""
    y, x = np.mgrid[0:height, 0:width]
    img = np.stack([(x * 255 // width + hue * 40) % 256, y * 255 // height,
                    np.full_like(x, (hue * 70) % 256)], axis=-1).astype(np.uint8)
    cx = int((width - 16) * i / max(n - 1, 1))
    img[height // 2 - 8:height // 2 + 8, cx:cx + 16] = 255
    return img


def write_clip_video(path, n_frames: int, fps: float, hue: int = 0, width: int = 96, height: int = 64) -> Path:
    with VideoWriter(path, width, height, fps, gop=10) as w:
        for i in range(n_frames):
            w.write_rgb(clip_frame(i, n_frames, width, height, hue))
    return Path(path)


def real_videos(release, root) -> Path:
    """Replace the stand-in videos of a :func:`fake_build` folder by real ones (and re-record
    their size and mtime in the manifest, so the clips stay verified)."""
    root = Path(root)
    manifest = Manifest.load(root)
    entries = manifest.config(release.name).clips
    by_id = {c.id: c for c in release.clips}
    for k, (cid, entry) in enumerate(sorted(entries.items())):
        clip = by_id[cid]
        video = write_clip_video(root / entry.video, clip.n_frames, clip.fps, hue=k)
        size, mtime = file_stat(video)
        entries[cid] = dataclasses.replace(entry, video_size=size, video_mtime_ns=mtime)
    manifest.save()
    return root


def built_with_videos(root) -> tuple:
    """The evaluation test release (:func:`tests.support.eval_fixtures.eval_release`) as ``orbit build``
    leaves it in ``root/orbit``: real clip videos and the stored release, with its predictions written
    to ``root/preds``. Returns ``(release, dataset folder, {method: prediction folder})``."""
    from orbit_dataset.dataset.layout import stored_releases_dir
    from orbit_dataset.release.io import write_release
    from tests.support.eval_fixtures import eval_release, fake_build, write_predictions

    root = Path(root)
    rel = eval_release()
    preds = write_predictions(rel, root / "preds")
    data = real_videos(rel, fake_build(rel, root / "orbit"))
    write_release(rel, stored_releases_dir(data) / rel.name)  # what orbit build stores
    return rel, data, preds
