"""The streaming render pipeline: decode a 360° source once, render every clip cut from it.

A source frame is decoded once (as 4:2:0 planes: no RGB conversion of the 4K
frame), wrapped in :class:`~orbit_dataset.render.EquirectSource` planes whose
mip levels are shared, and projected into each clip that uses it; each clip
is encoded as it goes. Frames are matched to clips by source timestamp, never
by index. Only the frames the clips need are decoded, plus those between them where
decoding through is cheaper than seeking to the next keyframe
(:mod:`orbit_builder.render.decode_plan`). Decoding runs ahead in a background thread (bounded queue), so
projection and encoding overlap it; memory stays bounded whatever the clip
length.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from orbit_builder.render.decode_plan import DecodePlan, plan_decode
from orbit_dataset.dataset.render_keys import RenderSettings
from orbit_dataset.errors import InvalidInputError
from orbit_dataset.media.video import VideoReader, VideoWriter
from orbit_dataset.render.perspective import YUV420Projector, max_axis_latitude_deg
from orbit_dataset.render.source import EquirectSource

_DEFAULT = RenderSettings()  # the settings are declared there, once


@dataclass
class ClipJob:
    """One perspective clip to render from a source.

    Attributes:
        output: video path to write (.mp4 for H.264, .mkv for lossless).
        K: (3, 3) intrinsics (pixel centres at integer coordinates).
        width, height: output size (even).
        source_times: (N,) source timestamps in seconds, one per clip frame, non-decreasing.
        rig_from_view: (N, 3, 3) view rotation of each clip frame.
        fps: output frame rate.
        antialias, crf, preset, gop, lossless, encoder_threads: render and encode settings
            (one x264 thread per clip: decoding is the bottleneck and owns the cores).
        x264_params: extra x264 options. The default, CAVLC entropy coding, no
            sub-macroblock partition search and a fixed pattern of 3 B-frames (no adaptive
            B-frame decision, which runs a low-resolution analysis of every frame), costs a
            third less encoder CPU than plain superfast for the same PSNR and about 8 % more
            bytes (benchmarks/render.py, section 5): the pipeline is bound by CPU, and the
            encoder is its largest cost after decoding.
    """

    output: Path
    K: np.ndarray
    width: int
    height: int
    source_times: np.ndarray
    rig_from_view: np.ndarray
    fps: float = 30.0
    antialias: bool = _DEFAULT.antialias
    crf: int = _DEFAULT.crf
    preset: str = _DEFAULT.preset
    gop: int = _DEFAULT.gop
    lossless: bool = False
    encoder_threads: int = 1
    frame_record: bool = True  # frame hashes beside the video (VideoWriter's frame_record)
    x264_params: str = _DEFAULT.x264_params
    _projector: YUV420Projector | None = field(default=None, repr=False)

    @classmethod
    def with_settings(cls, output: Path, K, width: int, height: int, source_times, rig_from_view, *, fps: float,
                      settings: RenderSettings) -> "ClipJob":
        """A job rendering with ``settings`` (:class:`~orbit_dataset.dataset.render_keys.RenderSettings`)."""
        return cls(output, K, width, height, source_times, rig_from_view, fps=fps, antialias=settings.antialias,
                   crf=settings.crf, preset=settings.preset, gop=settings.gop, x264_params=settings.x264_params)

    def __post_init__(self):
        self.source_times = np.asarray(self.source_times, dtype=np.float64)
        self.rig_from_view = np.asarray(self.rig_from_view, dtype=np.float64)
        n = len(self.source_times)
        if n == 0 or self.rig_from_view.shape != (n, 3, 3):
            raise InvalidInputError(
                f"clip {self.output}: need N >= 1 source times and (N, 3, 3) rotations; "
                f"got {n} times and rotations of shape {self.rig_from_view.shape}"
            )
        if np.any(np.diff(self.source_times) < 0):
            raise InvalidInputError(f"clip {self.output}: source_times must be non-decreasing")


@dataclass
class RenderStats:
    """What :func:`render_source` did: source frames matched to clips (``source_frames``), source
    frames the decoder actually produced (``decoded_frames``: matched ones plus those decoded only
    to reach them), seeks, clip frames written, per clip paths, and the decode plan followed."""

    source_frames: int = 0
    clip_frames: int = 0
    outputs: list[Path] = field(default_factory=list)
    decoded_frames: int = 0
    seeks: int = 0
    plan: DecodePlan | None = None


def render_source(source, jobs: list[ClipJob], *, tolerance: float | None = None, prefetch: int = 4,
                  decoder_threads: int = 0, on_frame: Callable[[int], None] | None = None,
                  decode_plan: bool = True) -> RenderStats:
    """Render every clip in ``jobs`` from one decode pass over the video ``source``.

    Args:
        source: equirectangular 360° video file.
        jobs: the clips to render (their frames may overlap in time).
        tolerance: timestamp matching tolerance in seconds (default half a source frame).
        prefetch: decoded frames held ahead of the renderer.
        decoder_threads: FFmpeg decoder threads (0 = FFmpeg's choice).
        on_frame: called with the number of clip frames written after each source frame
            (for progress bars).
        decode_plan: seek between runs of needed frames where that is cheaper than decoding
            through (from the stream's keyframe times); False decodes every frame from the
            first needed one to the last. The clips are the same either way.

    Returns:
        :class:`RenderStats`. A clip's file appears only once it is complete.
    """
    if not jobs:
        return RenderStats()
    # The union of the clips' timestamps, each decoded once.
    all_times = np.concatenate([j.source_times for j in jobs])
    owners = np.concatenate([np.full(len(j.source_times), k) for k, j in enumerate(jobs)])
    frame_no = np.concatenate([np.arange(len(j.source_times)) for j in jobs])
    order = np.argsort(all_times, kind="stable")
    unique_times, first = np.unique(all_times[order], return_index=True)
    groups = np.split(order, first[1:])

    stats = RenderStats()
    writers: dict[int, VideoWriter] = {}
    try:
        for job in jobs:
            # One supersampling factor per clip, from the steepest latitude its views reach.
            job._projector = YUV420Projector(job.K, job.width, job.height, antialias=job.antialias,
                                             max_latitude_deg=max_axis_latitude_deg(job.rig_from_view))
        with VideoReader(source, threads=decoder_threads) as reader:
            fps = float(reader.info.fps) if reader.info.fps else 30.0
            tolerance = 0.5 / fps if tolerance is None else tolerance
            seek_at: tuple[int, ...] = ()
            if decode_plan and len(unique_times) > 1:
                stats.plan = plan_decode(unique_times, fps, reader.keyframe_times(), tolerance=tolerance)
                seek_at = stats.plan.seek_at
            for frame, members in zip(
                reader.frames_at(unique_times, tolerance=tolerance, format="yuv420p", prefetch=prefetch,
                                 seek_at=seek_at), groups
            ):
                planes = tuple(EquirectSource(p) for p in frame.data)
                stats.source_frames += 1
                for m in members:
                    k, i = int(owners[m]), int(frame_no[m])
                    job = jobs[k]
                    if k not in writers:
                        writers[k] = VideoWriter(job.output, job.width, job.height, job.fps, crf=job.crf,
                                                 preset=job.preset, gop=job.gop, lossless=job.lossless, rgb_input=False,
                                                 color=reader.info.color, threads=job.encoder_threads,
                                                 frame_record=job.frame_record,
                                                 x264_params=job.x264_params)
                    writers[k].write_yuv420(*job._projector.render(planes, job.rig_from_view[i]))
                    stats.clip_frames += 1
                    if writers[k].frames_written == len(job.source_times):
                        stats.outputs.append(writers.pop(k).close())
                if on_frame is not None:
                    on_frame(stats.clip_frames)
            stats.decoded_frames, stats.seeks = reader.decoded_frames, reader.seeks
    finally:
        for writer in writers.values():  # only incomplete clips are left here
            writer._abort()
    return stats
