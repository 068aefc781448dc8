"""Encode a synthetic world to a video file (the one module of :mod:`orbit_dataset.synthetic`
that needs PyAV, through :mod:`orbit_dataset.media.video`; the rest stays importable
without it, e.g. by release metadata code)."""

from __future__ import annotations

import os

from orbit_dataset.media.video import VideoWriter
from orbit_dataset.synthetic.spec import SyntheticWorldSpec
from orbit_dataset.synthetic.world import _spec, get_world


def render_video(spec: SyntheticWorldSpec | str, path: str | os.PathLike, *, crf: int = 18, gop: int = 30,
                 lossless: bool = False, writer_factory=None, progress=None) -> str:
    """Render every frame of ``spec`` and encode them to a video at ``path`` (H.264 mp4 by default).

    Args:
        spec: the world (or its ``synthetic://`` URL).
        path: output file (``.mp4``; ``.mkv`` with ``lossless=True`` for FFV1).
        crf, gop, lossless: encoder settings of :class:`orbit_dataset.media.video.VideoWriter`.
        writer_factory: ``f(path, width, height, fps, crf=, gop=, lossless=)`` returning a context
            manager with ``write_rgb(frame)``; default :class:`orbit_dataset.media.video.VideoWriter`.
        progress: called as ``progress(frames done, frames in all)`` after each frame.

    Returns:
        The path written, as a string. Frame ``i`` has timestamp ``i / fps``.
    """
    spec = _spec(spec)
    if writer_factory is None:
        writer_factory = VideoWriter  # the package's only PyAV user
    world = get_world(spec)
    with writer_factory(os.fspath(path), spec.width, spec.height, spec.fps, crf=crf, gop=gop,
                        lossless=lossless) as writer:
        for i in range(spec.n_frames):
            writer.write_rgb(world.render(i))
            if progress is not None:
                progress(i + 1, spec.n_frames)
    return os.fspath(path)
