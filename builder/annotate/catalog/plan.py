"""``orbit annotate --catalog --plan``: frames, chunks and predicted hours, before any work.

The prediction is a model, not a measurement: CPU seconds per source frame of each stage
(:data:`RATES`) at a reference face size and stride, on one thread of the machine that measured
them (the wall time of an otherwise idle core), scaled to the chosen face size and stride (:func:`seconds_per_frame`), times each chunk's
frames, plus a fixed cost per chunk (:data:`CHUNK_OVERHEAD_S`); the chunks are then packed onto
``cores`` single-thread workers (one chunk per core, longest first: :func:`makespan`), which is how
``--jobs N --workers 1`` runs them.

Scaling of each stage (``RATES[stage] = (seconds per frame, pixels exponent, keyframe exponent)``):
the SIFT, matching, registration and cross-validation work grows with the pixels SIFT sees (the
face's side squared, times 4 when the faces are upsampled, as they are under
:data:`orbit_builder.annotate.rig.UPSAMPLE_BELOW_PX`) and the keyframe work (features, matching,
mapping, cross-validation) with the keyframes per frame (``1 / stride``). Decoding the source and
gravity+scale are taken as constant per frame (a source of another resolution decodes at another
speed: a 4K video is slower than the 1024x512 synthetic the rates were measured on).

Where the rates come from: ``benchmarks/annotate_catalog.py --rates`` (its output is the table
below; docs/benchmarks.md, "Annotation at catalogue scale", gives the date, machine, load and
command), and the same script checks a prediction against a measured run. Not included: fetching
(network), a machine's other load, memory limits (see the peak memory of one worker there), and
SfM's growth with the chunk length beyond linear.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass
from pathlib import Path

from orbit_builder.annotate.catalog.chunks import DEFAULT_CHUNK_FRAMES, plan_chunks
from orbit_builder.annotate.catalog.rows import read_catalogue
from orbit_builder.annotate.config import AnnotateConfig
from orbit_builder.annotate.rig import UPSAMPLE_BELOW_PX
from orbit_dataset.errors import InvalidInputError
from orbit_dataset.media.video import probe
from orbit_dataset.synthetic.spec import is_synthetic_url, parse_synthetic_url

#: The settings the rates were measured at.
REFERENCE = {"face_size": 256, "stride": 3, "cross_validation": True, "threads": 1,
             "source": "synthetic 1024x512, 6 fps", "machine": "2-core x86-64 VM (docs/benchmarks.md)"}
#: stage -> (CPU seconds per source frame at :data:`REFERENCE`, pixels exponent, keyframes exponent).
#: Measured by ``benchmarks/annotate_catalog.py`` (one 60-frame chunk of an H.264 1024x512 synthetic
#: street, 2026-12-24, 2-core x86-64, load 1.3-2.1; docs/benchmarks.md): each stage's wall seconds
#: per frame times the chunk's CPU seconds per wall second (0.97), so other jobs do not inflate them.
RATES = {
    "source_frames": (0.01432, 0, 0),
    "cut_faces": (0.01915, 1, 0),
    "features": (0.05841, 1, 1),
    "matching": (0.06351, 1, 1),
    "mapping": (0.07021, 0, 1),
    "registration": (0.03822, 1, 0),
    "gravity_scale": (0.00184, 0, 0),
    "cross_validation": (0.13379, 1, 1),
}
#: CPU seconds each chunk costs beyond its frames' stages: a worker process's start and imports, the
#: report and plots (the same run: the worker's 25.2 CPU s minus 60 frames x 0.3994 s).
CHUNK_OVERHEAD_S = 1.28
#: The cores the plan predicts for.
CORES = (2, 16, 64)


def _sift_pixels(face_size: int, upsample: bool | None) -> float:
    up = (face_size < UPSAMPLE_BELOW_PX) if upsample is None else upsample
    return float(face_size * (2 if up else 1)) ** 2


def seconds_per_frame(config: AnnotateConfig, rates: dict | None = None) -> dict:
    """Predicted seconds per source frame of each stage (and ``"total"``) for ``config``, one thread."""
    rates = RATES if rates is None else rates
    px = _sift_pixels(config.face_size, config.upsample) / _sift_pixels(REFERENCE["face_size"], None)
    key = REFERENCE["stride"] / config.stride
    out = {}
    for stage, (rate, a, b) in rates.items():
        if stage == "cross_validation" and not config.cross_validation:
            out[stage] = 0.0
            continue
        out[stage] = rate * px ** a * key ** b
    out["total"] = sum(out.values())
    return out


def makespan(chunk_seconds: list[float], cores: int) -> float:
    """Seconds to run chunks of these durations on ``cores`` single-thread workers, longest first
    onto the least loaded worker (LPT; within 4/3 of the best packing)."""
    loads = [0.0] * max(1, int(cores))
    heapq.heapify(loads)
    for s in sorted(chunk_seconds, reverse=True):
        heapq.heappush(loads, heapq.heappop(loads) + s)
    return max(loads) if chunk_seconds else 0.0


@dataclass(frozen=True)
class VideoPlan:
    """One video's plan: its frames and chunks (None when its frame count is unknown before fetching)."""

    name: str
    video: str
    n_frames: int | None
    chunk_frames: tuple[int, ...] | None
    seconds_per_frame: float
    note: str | None = None


@dataclass(frozen=True)
class CataloguePlan:
    videos: list[VideoPlan]
    hours: dict  # cores -> predicted hours (videos of unknown length left out)

    def text(self) -> str:
        lines = ["video                                frames  chunks  s/frame (1 thread)"]
        for v in self.videos:
            frames = "?" if v.n_frames is None else str(v.n_frames)
            chunks = "?" if v.chunk_frames is None else str(len(v.chunk_frames))
            lines.append(f"{v.name:<36} {frames:>7} {chunks:>7}  {v.seconds_per_frame:.3f}"
                         + (f"  ({v.note})" if v.note else ""))
        known = [v for v in self.videos if v.n_frames is not None]
        lines.append(f"total: {sum(v.n_frames for v in known)} frames in {sum(len(v.chunk_frames) for v in known)} "
                     f"chunks of {len(known)} videos" + (f" ({len(self.videos) - len(known)} of unknown length left "
                                                         "out)" if len(known) < len(self.videos) else ""))
        for cores, h in self.hours.items():
            lines.append(f"predicted on {cores:>2} cores (one chunk per core, 1 thread each): {h:.2f} h"
                         + (f" ({h * 60:.1f} min)" if h < 1 else ""))
        lines.append("(rates: orbit_builder.annotate.catalog.plan.RATES, measured by benchmarks/annotate_catalog.py; "
                     "fetching not included)")
        return "\n".join(lines) + "\n"


def predict_uniform(n_videos: int, frames_per_video: int, config: AnnotateConfig | None = None, *,
                    chunk_frames: int = DEFAULT_CHUNK_FRAMES, cores=CORES, rates: dict | None = None,
                    overhead_s: float | None = None) -> dict:
    """Predicted hours on each of ``cores`` for ``n_videos`` videos of ``frames_per_video`` frames
    (e.g. ORBIT's 77 videos of 10 minutes at 30 fps: ``predict_uniform(77, 18000)``)."""
    spf = seconds_per_frame(config or AnnotateConfig(), rates)["total"]
    extra = CHUNK_OVERHEAD_S if overhead_s is None else overhead_s
    sizes = [c.n_frames for c in plan_chunks("v", frames_per_video, 1.0, chunk_frames)] * int(n_videos)
    return {int(c): makespan([s * spf + extra for s in sizes], int(c)) / 3600 for c in cores}


def frames_of(video: str) -> tuple[int | None, float | None, str | None]:
    """(frames, fps, note) of a video without fetching it: a ``synthetic://`` spec or a local file's
    container; a URL not fetched yet is unknown."""
    if is_synthetic_url(video):
        spec = parse_synthetic_url(video)
        return int(spec.n_frames), float(spec.fps), None
    if "://" in video:
        return None, None, "a URL: its length is known once fetched"
    try:
        info = probe(Path(video))
    except Exception as exc:  # noqa: BLE001 - a plan notes it; the run records it as unfetchable
        return None, None, f"cannot be opened: {type(exc).__name__}"
    fps = float(info.fps)
    n = info.reported_frames or (round(info.duration * fps) if info.duration and fps else None)
    return n, fps, None


def plan_catalogue(catalogue, config: AnnotateConfig | None = None, *, chunk_frames: int = DEFAULT_CHUNK_FRAMES,
                   cores=CORES, rates: dict | None = None, overhead_s: float | None = None) -> CataloguePlan:
    """The plan of a catalogue (its rows checked as a run checks them; nothing fetched or annotated);
    ``rates`` / ``overhead_s``: instead of :data:`RATES` / :data:`CHUNK_OVERHEAD_S`."""
    base = config or AnnotateConfig()
    extra = CHUNK_OVERHEAD_S if overhead_s is None else overhead_s
    if not cores or any(int(c) < 1 for c in cores):
        raise InvalidInputError(f"cores must be integers >= 1; got {cores!r}")
    videos, chunk_seconds = [], []
    for row in read_catalogue(catalogue, base):
        cfg = row.config(base)
        spf = seconds_per_frame(cfg, rates)["total"]
        n, fps, note = frames_of(row.video)
        sizes = None
        if n is not None:
            sizes = tuple(c.n_frames for c in plan_chunks(row.name, n, fps, chunk_frames, start=cfg.start,
                                                          end=cfg.end))
            chunk_seconds += [s * spf + extra for s in sizes]
            n = sum(sizes)
        videos.append(VideoPlan(row.name, row.video, n, sizes, spf, note))
    return CataloguePlan(videos, {int(c): makespan(chunk_seconds, int(c)) / 3600 for c in cores})
