"""``orbit build --plan``: what a build will decode and download, and how long it should take.

From a release's metadata alone (nothing is fetched or decoded): per source, the decode
plan of its selected clips (:func:`orbit_builder.render.decode_plan.plan_decode`, with the
keyframe interval the source is assumed to have, since its real keyframes are known only
once it is downloaded), the bytes to download (the release's recorded ``size_bytes``, else
an estimate from an assumed bit rate), and a predicted wall time from per-frame costs
measured on this machine.

Costs (:class:`Costs`) are milliseconds of one core per frame: decoding a source frame per
megapixel, by codec; projecting, encoding and verifying (decode back + fingerprint) a clip
frame per output megapixel; plus a fixed cost per source (open, probe, fingerprint check)
and per seek. ``benchmarks/release_scale.py`` measures them and writes them to
``~/.cache/orbit/build_costs.json`` (or ``$ORBIT_BUILD_COSTS``); without that file the
defaults below (measured on a 2-core x86_64 machine, docs/benchmarks.md) are used.

Wall time: every source group is one unit of work; groups start largest first on
``workers`` slots (one per core by default), each running on the cores it is given,
capped by how many cores one group can use (``group_parallelism``: decoder threads, the
renderer and the encoders overlap; measured by the benchmark). The prediction is the
makespan of that schedule.
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from orbit_builder.render.decode_plan import assumed_keyframes, plan_decode
from orbit_dataset.errors import InvalidInputError
from orbit_dataset.synthetic.spec import is_synthetic_url

#: Where :func:`load_costs` looks first (the benchmark writes here).
COSTS_ENV = "ORBIT_BUILD_COSTS"


def default_costs_path() -> Path:
    env = os.environ.get(COSTS_ENV)
    return Path(env) if env else Path.home() / ".cache" / "orbit" / "build_costs.json"


@dataclass
class Costs:
    """Per-frame costs in milliseconds of one core (see the module docstring)."""

    decode_ms_per_mpx: dict = field(default_factory=lambda: {"h264": 9.5, "vp9": 11.0, "av1": 14.0})
    project_ms_per_out_mpx: float = 14.0
    encode_ms_per_out_mpx: float = 13.0
    verify_ms_per_out_mpx: float = 10.0
    source_overhead_s: float = 1.0
    seek_ms: float = 30.0
    group_parallelism: float = 1.6
    synthesize_ms_per_mpx: float = 120.0  # a synthetic:// source is rendered (and encoded) before its clips
    measured_on: str = "defaults (2-core x86_64)"

    def decode_ms(self, codec: str, width: int, height: int) -> float:
        per = self.decode_ms_per_mpx.get(codec, self.decode_ms_per_mpx.get("h264", 9.5))
        return per * width * height / 1e6

    def save(self, path=None) -> Path:
        p = Path(path) if path is not None else default_costs_path()
        p.parent.mkdir(parents=True, exist_ok=True)
        tmp = p.with_name(f".{p.name}.{os.getpid()}.partial")
        tmp.write_text(json.dumps(asdict(self), indent=1, sort_keys=True))
        os.replace(tmp, p)
        return p


def load_costs(path=None) -> Costs:
    """The costs stored by the benchmark at ``path`` (default :func:`default_costs_path`), or the defaults."""
    p = Path(path) if path is not None else default_costs_path()
    if not p.is_file():
        return Costs()
    try:
        data = json.loads(p.read_text())
        return Costs(**{k: v for k, v in data.items() if k in Costs.__dataclass_fields__})
    except (ValueError, TypeError) as exc:
        raise InvalidInputError(f"build costs file {p} is not valid ({exc}); delete it or re-run "
                                "benchmarks/release_scale.py") from None


@dataclass
class SourcePlan:
    source_id: str
    codec: str
    width: int
    height: int
    clips: int
    frames_matched: int
    frames_decoded: int
    seeks: int
    clip_frames: int
    clip_mpx: float  # sum over clip frames of output megapixels
    bytes: int
    bytes_known: bool
    core_seconds: float


@dataclass
class CostPlan:
    """What a build of the selected clips will do, and the predicted wall time on ``workers`` slots."""

    release: str
    sources: list[SourcePlan]
    workers: int
    cores: int
    predicted_s: float
    costs: Costs
    keyframe_interval_s: float

    @property
    def frames_decoded(self) -> int:
        return sum(s.frames_decoded for s in self.sources)

    @property
    def frames_matched(self) -> int:
        return sum(s.frames_matched for s in self.sources)

    @property
    def bytes(self) -> int:
        return sum(s.bytes for s in self.sources)

    def summary(self) -> str:
        unknown = sum(not s.bytes_known for s in self.sources)
        lines = [f"plan for {self.release}: {len(self.sources)} sources, "
                 f"{sum(s.clips for s in self.sources)} clips, {sum(s.clip_frames for s in self.sources)} clip frames",
                 f"  source frames: {self.frames_matched} matched, {self.frames_decoded} to decode "
                 f"(keyframe every {self.keyframe_interval_s:g} s assumed)",
                 f"  download: {_size(self.bytes)}" + (f" ({unknown} source size(s) estimated)" if unknown else ""),
                 f"  predicted wall time: {_duration(self.predicted_s)} on {self.cores} cores, {self.workers} workers "
                 f"(costs: {self.costs.measured_on})"]
        for s in sorted(self.sources, key=lambda s: -s.core_seconds):
            lines.append(f"    {s.source_id}: {s.codec} {s.width}x{s.height}, {s.clips} clips, "
                         f"{s.frames_decoded} frames to decode ({s.seeks} seeks), {_size(s.bytes)}, "
                         f"{s.core_seconds:.0f} core-s")
        return "\n".join(lines)


def _size(n: int) -> str:
    for unit, f in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= f:
            return f"{n / f:.1f} {unit}"
    return f"{n} B"


def _duration(s: float) -> str:
    if s >= 3600:
        return f"{s / 3600:.1f} h"
    return f"{s / 60:.1f} min" if s >= 120 else f"{s:.1f} s"


def _codec_of(source) -> str:
    codec = getattr(source, "codec", None)
    if codec:
        return str(codec)
    return "vp9" if str(source.url).endswith(".webm") else "h264"


def source_plan(source, clips, costs: Costs, *, keyframe_interval_s: float = 2.0,
                bits_per_pixel: float = 0.1) -> SourcePlan:
    """The plan of one source's clips (``clips``: release clips with ``source_times``,
    ``width``, ``height``)."""
    times = np.concatenate([np.asarray(c.source_times, dtype=np.float64) for c in clips])
    duration = float(source.duration_s or times.max())
    plan = plan_decode(times, float(source.fps), assumed_keyframes(duration, keyframe_interval_s),
                       seek_cost_frames=costs.seek_ms / max(costs.decode_ms("h264", source.width, source.height), 1e-3))
    codec = _codec_of(source)
    clip_frames = sum(len(c.source_times) for c in clips)
    clip_mpx = sum(len(c.source_times) * c.width * c.height / 1e6 for c in clips)
    size = getattr(source, "size_bytes", None)
    known = bool(size)
    if not known:
        size = int(bits_per_pixel * source.width * source.height * float(source.fps) * duration / 8)
    synth_ms = 0.0
    if is_synthetic_url(str(source.url)):  # rendered whole, locally, then decoded like a download
        synth_ms = float(source.fps) * duration * source.width * source.height / 1e6 * costs.synthesize_ms_per_mpx
        size, known = 0, True  # nothing is downloaded
    core_ms = synth_ms + (plan.frames_decoded * costs.decode_ms(codec, source.width, source.height)
               + len(plan.seek_at) * costs.seek_ms
               + clip_mpx * (costs.project_ms_per_out_mpx + costs.encode_ms_per_out_mpx + costs.verify_ms_per_out_mpx))
    return SourcePlan(source.id, codec, int(source.width), int(source.height), len(clips), plan.frames_matched,
                      plan.frames_decoded, len(plan.seek_at) + 1, clip_frames, clip_mpx, int(size), known,
                      core_ms / 1000 + costs.source_overhead_s)


def makespan(core_seconds, cores: int, workers: int, parallelism: float) -> float:
    """Wall time of groups of ``core_seconds`` started largest first on ``workers`` slots sharing
    ``cores`` cores equally, each group using at most ``parallelism`` cores."""
    todo = sorted((float(c) for c in core_seconds), reverse=True)
    running: list[float] = []  # remaining core-seconds
    t = 0.0
    while todo or running:
        while todo and len(running) < workers:
            running.append(todo.pop(0))
        rate = min(parallelism, cores / len(running))
        step = min(running) / rate
        t += step
        running = [r - step * rate for r in running if r - step * rate > 1e-9]
    return t


def plan_build(release, clips=None, *, workers: int | None = None, cores: int | None = None,
               costs: Costs | None = None, keyframe_interval_s: float = 2.0) -> CostPlan:
    """Plan a build of ``clips`` (default: all) of ``release``, nothing fetched or decoded."""
    costs = costs or load_costs()
    clips = list(release.clips if clips is None else clips)
    if cores is None:
        cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    by_source: dict[str, list] = {}
    for c in clips:
        by_source.setdefault(c.source_id, []).append(c)
    plans = [source_plan(release.sources[sid], cl, costs, keyframe_interval_s=keyframe_interval_s)
             for sid, cl in sorted(by_source.items())]
    workers = max(1, min(workers or cores, len(plans) or 1))
    wall = makespan([p.core_seconds for p in plans], cores, workers, costs.group_parallelism)
    return CostPlan(release.name, plans, workers, cores, wall, costs, keyframe_interval_s)
