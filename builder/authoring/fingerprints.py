"""Measuring what a release promises about its media (part of
:mod:`orbit_builder.authoring.author`): each source's format and a few fingerprinted source
frames (to verify downloads), and every clip rendered ONCE with
:func:`orbit_builder.render.pipeline.render_source` (one decode pass per source, H.264
at the builder's default settings, :func:`render_settings`), decoded, and every
RGB frame fingerprinted (:func:`orbit_dataset.media.fingerprint.reference_fingerprint`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path

import numpy as np

from orbit_builder.authoring.plan import PlannedClip, SourceInput, gt_rate
from orbit_builder.render.pipeline import ClipJob, render_source
from orbit_builder.sources.fetch import fetch_source
from orbit_dataset.conventions import EQUIRECTANGULAR
from orbit_dataset.errors import InvalidInputError
from orbit_dataset.media.fingerprint import frame_fingerprint, reference_fingerprint
from orbit_dataset.media.frame_record import frame_record_path, read_frame_record
from orbit_dataset.media.full_sphere import require_full_sphere
from orbit_dataset.media.projection import ProjectionDecision
from orbit_dataset.media.video import X264_PINNED, VideoReader, probe
from orbit_dataset.release.model import Source
from orbit_dataset.synthetic.spec import is_synthetic_url, parse_synthetic_url

#: ``progress(total=..., desc=..., unit=...)`` -> object with ``update(n)`` and ``close()`` (e.g. ``tqdm.tqdm``).
ProgressFactory = Callable[..., object]


def render_settings() -> dict:
    """The settings of the fingerprinting render: :class:`orbit_builder.render.pipeline.ClipJob`'s defaults
    (H.264), which are the builder's defaults too, with the x264 options every writer pins
    (:data:`~orbit_dataset.media.video.X264_PINNED`) and the encoder thread count."""
    return {"codec": "h264", **{f.name: f.default for f in dataclasses.fields(ClipJob)
                                if f.name in ("crf", "preset", "gop", "antialias", "x264_params", "encoder_threads")},
            "x264_pinned": X264_PINNED}


def source_video(src: SourceInput, cache_dir: Path, local_dir) -> Path:
    if src.video is not None:
        if not src.video.is_file():
            raise InvalidInputError(f"source {src.id!r}: video {str(src.video)!r} does not exist")
        return src.video

    stub = Source(id=src.id, url=src.url, license=src.license, attribution=src.attribution,
                  projection=EQUIRECTANGULAR, width=0, height=0, fps=0.0, duration_s=0.0,
                  fingerprint_times=(), fingerprints=(), sha256=src.sha256)
    return Path(fetch_source(stub, cache_dir, local_dir=local_dir, verify=False))


def full_sphere_decision(src: SourceInput, video: Path) -> ProjectionDecision | None:
    """The full-sphere rule on a source's video over its GT's time range (``src.projection``, when
    declared, is the override); None for ``synthetic://`` (rendered as the whole sphere).

    Raises:
        NotFullSphereError: the video is not the whole sphere (VR180, stereo, a crop, a flat video),
            naming what was seen and the fix.
    """
    if is_synthetic_url(src.url):
        return None
    return require_full_sphere(video, override=src.projection, start=float(src.timestamps[0]),
                               end=float(src.timestamps[-1]), what=f"source {src.id!r} ({video})")


def source_format(src: SourceInput, video: Path) -> tuple[int, int, float, float]:
    """(width, height, fps, duration_s) the release promises for the source."""
    if is_synthetic_url(src.url):
        spec = parse_synthetic_url(src.url)
        return spec.width, spec.height, float(spec.fps), spec.n_frames / spec.fps

    info = probe(video)
    fps = float(info.fps) if info.fps else gt_rate(src)
    duration = float(info.duration) if info.duration else float(src.timestamps[-1] + 1.0 / fps)
    return int(info.width), int(info.height), fps, duration


def fingerprint_source(src: SourceInput, video: Path, fps: float) -> tuple[tuple[float, ...], tuple[str, ...]]:
    n = max(1, min(int(src.n_fingerprints), src.timestamps.size))
    idx = np.unique(np.linspace(0, src.timestamps.size - 1, n).round().astype(int))
    times = src.timestamps[idx]
    with VideoReader(video) as reader:
        prints = [frame_fingerprint(f.data) for f in reader.frames_at(times, tolerance=0.5 / fps, format="rgb24")]
    return tuple(float(t) for t in times), tuple(prints)


def fingerprint_clips(video: Path, plans: list[PlannedClip], workdir: Path, progress: ProgressFactory | None,
                      desc: str) -> list[tuple[tuple[str, ...], dict]]:
    """Render the plans' clips in one decode pass, decode each back, fingerprint every frame.

    Returns per clip (fingerprints, expected bytes): the latter ``{"video_sha256", "frame_sha256"
    (16 hex digits per frame, of the Y, U, V planes handed to the encoder), "x264"}`` from the
    writer's frame record (:func:`orbit_dataset.media.video.read_frame_record`)."""


    jobs = [ClipJob(workdir / f"{p.request.id}.mp4", p.spec.K, p.spec.width, p.spec.height, p.source_times,
                    p.trajectory.rig_from_view, fps=p.fps) for p in plans]  # the builder's default settings
    total = sum(len(j.source_times) for j in jobs)
    bar = progress(total=total, desc=desc, unit="frame") if progress else None
    done = [0]

    def on_frame(n: int) -> None:
        if bar is not None:
            bar.update(n - done[0])
        done[0] = n

    try:
        render_source(video, jobs, on_frame=on_frame)
    finally:
        if bar is not None:
            bar.close()
    out = []
    for job, plan in zip(jobs, plans):
        with VideoReader(job.output) as reader:
            prints = tuple(reference_fingerprint(f.data) for f in reader.frames())
        if len(prints) != plan.spec.n_frames:
            raise InvalidInputError(f"clip {plan.request.id!r}: the render decoded to {len(prints)} frames, "
                                    f"expected {plan.spec.n_frames}")
        record = read_frame_record(job.output)
        if record is None or len(record["frame_sha256"]) != plan.spec.n_frames:
            raise InvalidInputError(f"clip {plan.request.id!r}: the render left no complete frame record "
                                    f"({frame_record_path(job.output)})")
        expected = {k: record[k] for k in ("video_sha256", "frame_sha256", "x264")}
        job.output.unlink()
        frame_record_path(job.output).unlink()
        out.append((prints, expected))
    return out
