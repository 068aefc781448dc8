"""Release authoring: from sources, ground truth and challenge labels to a validated release.

This is how the benchmark maintainers produce an ORBIT release, and how users
derive variants of one (new rotation seeds, other field-of-view ranges):

1. every clip gets a rotation seed drawn from a *master seed*
   (:func:`draw_seed`: stream ``author/clip-seed/<clip id>`` of
   :mod:`orbit_dataset.rng`, so adding or removing a clip never changes
   another clip's seed), unless the request fixes one;
2. its base cube face follows the paper (Sec. 3.3): the face where the GT
   cross-validation of SLAM failed (``ClipRequest.failed_faces``; one drawn by
   :func:`choose_base_face` if several failed), else the front;
3. :func:`orbit_dataset.synthesis.sample_clip_spec` resolves its mode, noise,
   frame format and HFOV (each forced where the request says so);
4. the clip's frames are GT frames of its source, matched by *timestamp*;
5. every clip is rendered ONCE with :func:`orbit_builder.pipeline.render_source`
   (one decode pass per source, H.264 at the builder's default settings,
   :func:`render_settings`) into a
   temporary folder, decoded, and every RGB frame fingerprinted
   (:func:`orbit_dataset.fingerprint.reference_fingerprint`: frames too flat to
   verify are stored as ``FLAT_FINGERPRINT``); a few source frames are
   fingerprinted too (:func:`~orbit_dataset.fingerprint.frame_fingerprint`), to
   verify downloads;
6. the :class:`~orbit_dataset.release.Release` is built (which validates it)
   and, if asked, written.

Inputs: :class:`SourceInput` (URL, licence, GT ``world_from_rig`` in metres at
source timestamps, challenge tags, a local copy of the video or a URL the
builder can fetch) and :class:`ClipRequest` (id, source, first GT time and frame
count or explicit times, failed cube faces, forced components). A JSON recipe
(:func:`load_recipe`) spells the same out for the command line.

Conventions: :mod:`orbit_dataset.conventions`: poses ``world_from_rig`` 4x4 in
metres, times in seconds on the source timeline, angles in degrees.
"""

from __future__ import annotations

import json
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from orbit_dataset.conventions import CUBE_FACES
from orbit_dataset.errors import InvalidInputError
from orbit_dataset.fingerprint import frame_fingerprint, reference_fingerprint
from orbit_dataset.release import CHALLENGE_TAGS, SCHEMA_VERSION, Clip, Release, Source, write_release
from orbit_dataset.rng import stream
from orbit_dataset.synthesis import sample_clip_spec, synthesize

#: Cube faces, in the order the paper cross-validates them (the front initialises the rig SfM).
CROSS_VALIDATED_FACES = ("right", "back", "left")
#: Source frames fingerprinted per source (evenly spaced over its GT frames).
DEFAULT_SOURCE_FINGERPRINTS = 5
#: Slack when a requested start time is matched to a GT timestamp (s).
TIME_MATCH_S = 1e-6

#: ``progress(total=..., desc=..., unit=...)`` -> object with ``update(n)`` and ``close()`` (e.g. ``tqdm.tqdm``).
ProgressFactory = Callable[..., object]


@dataclass(frozen=True)
class SourceInput:
    """A 360° source to author clips from.

    Attributes:
        id, url, license, attribution: as in :class:`orbit_dataset.release.Source`.
        timestamps: (M,) GT frame times, seconds on the source timeline, strictly increasing.
        world_from_rig: (M, 4, 4) GT rig poses, metres (``scale_factor`` already applied).
        scale_factor: the SfM-to-metric factor that was applied (1.0 for synthetic sources).
        tags: challenge labels of the source (clips inherit them unless a request says otherwise).
        projection: "equirectangular".
        video: a local copy of the video; None = fetch it with
            :func:`orbit_builder.sources.fetch_source` (``synthetic://`` is rendered, cached).
        sha256: SHA-256 of the file users will download, when it is stable (else None).
        n_fingerprints: how many source frames to fingerprint.
    """

    id: str
    url: str
    license: str
    attribution: str
    timestamps: np.ndarray
    world_from_rig: np.ndarray
    scale_factor: float = 1.0
    tags: tuple[str, ...] = ()
    projection: str = "equirectangular"
    video: Path | None = None
    sha256: str | None = None
    n_fingerprints: int = DEFAULT_SOURCE_FINGERPRINTS

    def __post_init__(self):
        t = np.array(self.timestamps, dtype=np.float64)
        w = np.array(self.world_from_rig, dtype=np.float64)
        if t.ndim != 1 or t.size < 2 or w.shape != (t.size, 4, 4):
            raise InvalidInputError(f"source {self.id!r}: need (M,) timestamps and (M, 4, 4) world_from_rig with "
                                    f"M >= 2; got {t.shape} and {w.shape}")
        if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
            raise InvalidInputError(f"source {self.id!r}: GT timestamps must be finite and strictly increasing")
        object.__setattr__(self, "timestamps", t)
        object.__setattr__(self, "world_from_rig", w)
        object.__setattr__(self, "tags", tuple(self.tags))
        if self.video is not None:
            object.__setattr__(self, "video", Path(self.video))

    @classmethod
    def synthetic(cls, id: str, url: str, *, license: str = "CC0-1.0",
                  attribution: str = "orbit-dataset synthetic 360° world", tags: Sequence[str] | None = None,
                  **kwargs) -> SourceInput:
        """A ``synthetic://`` source with its exact GT (:func:`orbit_dataset.synthetic.trajectory`);
        tags default to the world's simulated challenges."""
        from orbit_dataset.synthetic import parse_synthetic_url, trajectory

        spec = parse_synthetic_url(url)
        t, w = trajectory(spec)
        return cls(id=id, url=url, license=license, attribution=attribution, timestamps=t, world_from_rig=w,
                   tags=tuple(spec.tags) if tags is None else tuple(tags), **kwargs)


@dataclass(frozen=True)
class ClipRequest:
    """One clip to cut from a source.

    Attributes:
        id: clip id (safe as a file name).
        source_id: the :class:`SourceInput` it is cut from.
        start_s: source time of the first frame: the first GT frame at or after it.
        n_frames: number of frames.
        stride: take every ``stride``-th GT frame (output fps = source GT rate / stride).
        frame_times: explicit source times instead of (start_s, n_frames, stride); each
            must be a GT timestamp (within 1 microsecond).
        fps: output frame rate (default: the source's GT frame rate divided by ``stride``).
        split: "test" for the benchmark.
        tags: challenge tags; None = the source's.
        failed_faces: cube faces where GT cross-validation (SLAM on that face) failed;
            the clip starts from one of them, else from the front (paper Sec. 3.3).
        base_face: force the base face instead.
        mode, noise, frame_format, hfov_deg: force that component of the rotation spec.
        seed: force the rotation seed (default: :func:`draw_seed` from the master seed).
    """

    id: str
    source_id: str
    start_s: float = 0.0
    n_frames: int | None = None
    stride: int = 1
    frame_times: tuple[float, ...] | None = None
    fps: float | None = None
    split: str = "test"
    tags: tuple[str, ...] | None = None
    failed_faces: tuple[str, ...] = ()
    base_face: str | None = None
    mode: str | None = None
    noise: str | None = None
    frame_format: str | None = None
    hfov_deg: float | None = None
    seed: int | None = None

    def __post_init__(self):
        object.__setattr__(self, "failed_faces", tuple(self.failed_faces))
        if self.tags is not None:
            object.__setattr__(self, "tags", tuple(self.tags))
        if self.frame_times is not None:
            object.__setattr__(self, "frame_times", tuple(float(t) for t in self.frame_times))
        bad = [f for f in self.failed_faces if f not in CUBE_FACES]
        if bad or (self.base_face is not None and self.base_face not in CUBE_FACES):
            raise InvalidInputError(f"clip {self.id!r}: cube faces must be among {list(CUBE_FACES)}; got "
                                    f"failed_faces={self.failed_faces}, base_face={self.base_face!r}")
        if self.frame_times is None and (self.n_frames is None or self.n_frames < 2):
            raise InvalidInputError(f"clip {self.id!r}: give n_frames >= 2 (or frame_times); got {self.n_frames!r}")
        if int(self.stride) != self.stride or self.stride < 1:
            raise InvalidInputError(f"clip {self.id!r}: stride must be an integer >= 1; got {self.stride!r}")


def render_settings() -> dict:
    """The settings of the fingerprinting render: :class:`orbit_builder.pipeline.ClipJob`'s defaults
    (H.264), which are the builder's defaults too."""
    import dataclasses

    from .pipeline import ClipJob

    return {"codec": "h264", **{f.name: f.default for f in dataclasses.fields(ClipJob)
                                if f.name in ("crf", "preset", "gop", "antialias")}}


def draw_seed(master_seed: int, clip_id: str) -> int:
    """The rotation seed of clip ``clip_id``: the first raw word of stream
    ``(master_seed, "author/clip-seed/<clip_id>")`` shifted right by one bit (so it fits in
    [0, 2**63), a signed 64-bit integer everywhere)."""
    return int(stream(master_seed, f"author/clip-seed/{clip_id}").raw(1)[0]) >> 1


def choose_base_face(master_seed: int, clip_id: str, failed_faces: Sequence[str] = ()) -> str:
    """The base cube face (paper Sec. 3.3): the failed face; if several failed, one of them
    (uniform, stream ``(master_seed, "author/base-face/<clip_id>")``); "front" if none."""
    faces = [f for f in CROSS_VALIDATED_FACES + ("front",) if f in set(failed_faces)]
    if not faces:
        return "front"
    if len(faces) == 1:
        return faces[0]
    return stream(master_seed, f"author/base-face/{clip_id}").choice(faces)


def draw_hfov(seed: int, hfov_range: tuple[float, float]) -> float:
    """HFOV (degrees) uniform on ``hfov_range`` from stream ``(seed, "author/hfov")`` (for variants
    with another field-of-view range; the resolved value is stored in the clip's spec)."""
    lo, hi = float(hfov_range[0]), float(hfov_range[1])
    if not (1.0 <= lo <= hi <= 179.0):
        raise InvalidInputError(f"hfov_range must satisfy 1 <= low <= high <= 179 degrees; got {hfov_range!r}")
    return stream(seed, "author/hfov").uniform(lo, hi)


@dataclass
class _Planned:
    request: ClipRequest
    source_times: np.ndarray
    world_from_rig: np.ndarray
    spec: object
    trajectory: object
    tags: tuple[str, ...]
    fps: float


def _gt_rate(src: SourceInput) -> float:
    return 1.0 / float(np.median(np.diff(src.timestamps)))


def _frame_indices(req: ClipRequest, src: SourceInput) -> np.ndarray:
    ts = src.timestamps
    if req.frame_times is not None:
        want = np.asarray(req.frame_times)
        idx = np.clip(np.searchsorted(ts, want), 0, ts.size - 1)
        prev = np.clip(idx - 1, 0, ts.size - 1)
        idx = np.where(np.abs(ts[prev] - want) < np.abs(ts[idx] - want), prev, idx)
        off = np.abs(ts[idx] - want)
        if np.any(off > TIME_MATCH_S):
            k = int(np.argmax(off))
            raise InvalidInputError(f"clip {req.id!r}: frame time {want[k]!r} s is not a GT timestamp of source "
                                    f"{src.id!r} (nearest {ts[idx[k]]!r} s)")
        return idx
    i0 = int(np.searchsorted(ts, req.start_s - TIME_MATCH_S))
    idx = i0 + req.stride * np.arange(req.n_frames)
    if idx[-1] >= ts.size:
        raise InvalidInputError(
            f"clip {req.id!r}: {req.n_frames} frames (stride {req.stride}) from t = {req.start_s} s need GT frames up "
            f"to index {idx[-1]}, but source {src.id!r} has {ts.size} GT frames ({ts[0]:.3f}-{ts[-1]:.3f} s); "
            "start earlier or cut fewer frames")
    return idx


def plan_clip(req: ClipRequest, src: SourceInput, master_seed: int,
              hfov_range: tuple[float, float] | None = None) -> _Planned:
    """Resolve one request: its GT frames, seed, base face and rotation spec (no rendering)."""
    idx = _frame_indices(req, src)
    fps = float(req.fps) if req.fps is not None else _gt_rate(src) / req.stride
    seed = draw_seed(master_seed, req.id) if req.seed is None else int(req.seed)
    base_face = req.base_face or choose_base_face(master_seed, req.id, req.failed_faces)
    hfov = req.hfov_deg
    if hfov is None and hfov_range is not None:
        hfov = draw_hfov(seed, hfov_range)
    spec = sample_clip_spec(seed, int(idx.size), fps, base_face=base_face, mode=req.mode, noise=req.noise,
                            frame_format=req.frame_format, hfov_deg=hfov)
    tags = src.tags if req.tags is None else req.tags
    return _Planned(req, src.timestamps[idx], src.world_from_rig[idx], spec, synthesize(spec), tuple(tags), fps)


def _source_video(src: SourceInput, cache_dir: Path, local_dir) -> Path:
    if src.video is not None:
        if not src.video.is_file():
            raise InvalidInputError(f"source {src.id!r}: video {str(src.video)!r} does not exist")
        return src.video
    from .sources import fetch_source

    stub = Source(id=src.id, url=src.url, license=src.license, attribution=src.attribution,
                  projection=src.projection, width=0, height=0, fps=0.0, duration_s=0.0,
                  fingerprint_times=(), fingerprints=(), sha256=src.sha256)
    return Path(fetch_source(stub, cache_dir, local_dir=local_dir, verify=False))


def _source_format(src: SourceInput, video: Path) -> tuple[int, int, float, float]:
    """(width, height, fps, duration_s) the release promises for the source."""
    if src.url.startswith("synthetic://"):
        from orbit_dataset.synthetic import parse_synthetic_url

        spec = parse_synthetic_url(src.url)
        return spec.width, spec.height, float(spec.fps), spec.n_frames / spec.fps
    from orbit_dataset.video import probe

    info = probe(video)
    fps = float(info.fps) if info.fps else _gt_rate(src)
    duration = float(info.duration) if info.duration else float(src.timestamps[-1] + 1.0 / fps)
    return int(info.width), int(info.height), fps, duration


def _fingerprint_source(src: SourceInput, video: Path, fps: float) -> tuple[tuple[float, ...], tuple[str, ...]]:
    from orbit_dataset.video import VideoReader

    n = max(1, min(int(src.n_fingerprints), src.timestamps.size))
    idx = np.unique(np.linspace(0, src.timestamps.size - 1, n).round().astype(int))
    times = src.timestamps[idx]
    with VideoReader(video) as reader:
        prints = [frame_fingerprint(f.data) for f in reader.frames_at(times, tolerance=0.5 / fps, format="rgb24")]
    return tuple(float(t) for t in times), tuple(prints)


def _fingerprint_clips(video: Path, plans: list[_Planned], workdir: Path, progress: ProgressFactory | None,
                       desc: str) -> list[tuple[str, ...]]:
    """Render the plans' clips in one decode pass, decode each back, fingerprint every frame."""
    from orbit_dataset.video import VideoReader

    from .pipeline import ClipJob, render_source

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
        job.output.unlink()
        out.append(prints)
    return out


def author_release(name: str, sources: Sequence[SourceInput], clips: Sequence[ClipRequest], *, master_seed: int,
                   version: str = "1.0.0", description: str = "", citation: str = "",
                   tag_vocabulary: Sequence[str] = CHALLENGE_TAGS, hfov_range: tuple[float, float] | None = None,
                   cache_dir=None, local_dir=None, workdir=None, out=None, overwrite: bool = False,
                   provenance: dict | None = None, progress: ProgressFactory | None = None) -> Release:
    """Author a release: seeds and specs per clip, fingerprints by rendering, validation, and (if ``out``) writing.

    Args:
        name, version, description, citation, tag_vocabulary: the release's metadata.
        sources: the :class:`SourceInput` s (GT, tags, URL).
        clips: the :class:`ClipRequest` s, in release order.
        master_seed: integer in [0, 2**64); fixes every clip's rotation seed (and base face choice).
        hfov_range: draw HFOVs from U(low, high) degrees instead of the sampler's U(30, 120).
        cache_dir: where sources are fetched / rendered (default: a folder in ``workdir``).
        local_dir: folder of hand-downloaded sources (``<source id>.mp4``), for non-synthetic URLs.
        workdir: scratch folder for the fingerprinting renders (default: a temporary folder).
        out: write the release there (atomically; ``overwrite`` replaces an existing release).
        provenance: extra entries for release.json's ``provenance`` (the tool, master seed,
            HFOV range and render settings are recorded anyway).
        progress: progress-bar factory (e.g. ``tqdm.tqdm``), called once per source.

    Returns:
        The validated :class:`~orbit_dataset.release.Release`.

    Raises:
        InvalidInputError: a request names an unknown source, asks for frames the GT
            does not have, or duplicates an id.
        ReleaseError: the assembled release breaks a rule (e.g. a tag not in the vocabulary).
    """
    by_id = {}
    for s in sources:
        if s.id in by_id:
            raise InvalidInputError(f"two sources have id {s.id!r}; give each its own id")
        by_id[s.id] = s
    seen: set[str] = set()
    for c in clips:
        if c.id in seen:
            raise InvalidInputError(f"two clip requests have id {c.id!r}; give each its own id")
        seen.add(c.id)
        if c.source_id not in by_id:
            raise InvalidInputError(f"clip {c.id!r} names source {c.source_id!r}, which is not among the sources "
                                    f"{sorted(by_id)}")
    plans = [plan_clip(c, by_id[c.source_id], master_seed, hfov_range) for c in clips]

    with tempfile.TemporaryDirectory(prefix="orbit-author-") as tmp:
        scratch = Path(workdir) if workdir is not None else Path(tmp)
        scratch.mkdir(parents=True, exist_ok=True)
        cache = Path(cache_dir) if cache_dir is not None else scratch / "cache"
        release_sources, prints_of = [], {}
        stage = progress(total=len(sources), desc="sources", unit="source") if progress else None
        for src in sources:
            mine = [p for p in plans if p.request.source_id == src.id]
            if hasattr(stage, "set_description"):
                stage.set_description(f"source {src.id}")
            video = _source_video(src, cache, local_dir)
            width, height, fps, duration = _source_format(src, video)
            times, prints = _fingerprint_source(src, video, fps)
            release_sources.append(Source(id=src.id, url=src.url, license=src.license, attribution=src.attribution,
                                          projection=src.projection, width=width, height=height, fps=fps,
                                          duration_s=duration, fingerprint_times=times, fingerprints=prints,
                                          sha256=src.sha256))
            if mine:
                render_dir = scratch / "renders" / src.id
                render_dir.mkdir(parents=True, exist_ok=True)
                for plan, fp in zip(mine, _fingerprint_clips(video, mine, render_dir, progress, f"render {src.id}")):
                    prints_of[plan.request.id] = fp
            if stage is not None:
                stage.update(1)
        if stage is not None:
            stage.close()

    release_clips = [
        Clip(id=p.request.id, source_id=p.request.source_id, split=p.request.split, source_times=p.source_times,
             world_from_rig=p.world_from_rig, scale_factor=by_id[p.request.source_id].scale_factor,
             rotation=p.spec.to_dict(), trajectory_hash=p.trajectory.hash, tags=p.tags,
             frame_fingerprints=prints_of[p.request.id], fps=p.fps)
        for p in plans]
    record = {"tool": "orbit_builder.author", "master_seed": int(master_seed),
              "hfov_range_deg": list(hfov_range) if hfov_range else None,
              "fingerprint_render": render_settings(), **(provenance or {})}
    release = Release(name=name, version=version, schema_version=SCHEMA_VERSION, description=description,
                      citation=citation, tag_vocabulary=tuple(tag_vocabulary), sources=release_sources,
                      clips=tuple(release_clips), provenance=record)
    if out is not None:
        write_release(release, out, overwrite=overwrite)
    return release


# ----------------------------------------------------------------------------- variants


def inputs_from_release(release: Release, *, videos: dict[str, Path] | None = None,
                        keep_seeds: bool = False) -> tuple[list[SourceInput], list[ClipRequest]]:
    """Turn a release back into authoring inputs (to derive a variant of it).

    Each source's GT is the union of its clips' frames (times and poses); each clip
    request keeps the clip's id, frame times, fps, split, tags and base face, and
    (unless ``keep_seeds``) leaves the seed, mode, noise, format and HFOV to be drawn again.

    Args:
        videos: source id -> local video (default: fetched from the URL).
        keep_seeds: keep every clip's seed (then a variant changes only what you force).
    """
    videos = videos or {}
    sources = []
    for src in release.sources.values():
        mine = [c for c in release.clips if c.source_id == src.id]
        if not mine:
            continue
        times = np.concatenate([c.source_times for c in mine])
        poses = np.concatenate([c.world_from_rig for c in mine])
        times, first = np.unique(times, return_index=True)
        sources.append(SourceInput(id=src.id, url=src.url, license=src.license, attribution=src.attribution,
                                   timestamps=times, world_from_rig=poses[first],
                                   scale_factor=mine[0].scale_factor, tags=(), projection=src.projection,
                                   video=videos.get(src.id), sha256=src.sha256,
                                   n_fingerprints=len(src.fingerprint_times)))
    clips = [ClipRequest(id=c.id, source_id=c.source_id, frame_times=tuple(c.source_times.tolist()), fps=c.fps,
                         split=c.split, tags=c.tags, base_face=c.base_face, seed=c.seed if keep_seeds else None)
             for c in release.clips]
    return sources, clips


def derive_release(release: Release, *, master_seed: int, name: str | None = None, version: str | None = None,
                   hfov_range: tuple[float, float] | None = None, force: dict | None = None,
                   videos: dict[str, Path] | None = None, **kwargs) -> Release:
    """A variant of ``release``: same sources, GT, clips and tags; new seeds from ``master_seed``.

    Args:
        master_seed: the variant's master seed.
        name, version: of the variant (default ``<name>-seed<master_seed>`` and the same version).
        hfov_range: draw HFOVs from this range (degrees).
        force: components to force on every clip (``{"mode": "orbit"}``, ``{"noise": "none"}``, ...).
        videos: source id -> local video file.
        kwargs: passed to :func:`author_release` (``out``, ``cache_dir``, ``local_dir``, ``progress``, ...).
    """
    sources, clips = inputs_from_release(release, videos=videos)
    if force:
        allowed = {"mode", "noise", "frame_format", "hfov_deg"}
        if set(force) - allowed:
            raise InvalidInputError(f"force may set {sorted(allowed)}; got {sorted(force)}")
        clips = [replace(c, **force) for c in clips]
    derived = name or f"{release.name}-seed{int(master_seed)}"
    provenance = {"derived_from": {"name": release.name, "version": release.version,
                                   "content_fingerprint": release.fingerprint()}, "force": force or {}}
    provenance.update(kwargs.pop("provenance", {}) or {})
    return author_release(derived, sources, clips, master_seed=master_seed, version=version or release.version,
                          description=release.description, citation=release.citation,
                          tag_vocabulary=release.tag_vocabulary, hfov_range=hfov_range, provenance=provenance,
                          **kwargs)


# ----------------------------------------------------------------------------- JSON recipes


@dataclass(frozen=True)
class Recipe:
    """Everything :func:`author_release` needs, as read from a JSON recipe."""

    name: str
    master_seed: int
    sources: list[SourceInput]
    clips: list[ClipRequest]
    version: str = "1.0.0"
    description: str = ""
    citation: str = ""
    tag_vocabulary: tuple[str, ...] = CHALLENGE_TAGS
    hfov_range: tuple[float, float] | None = None
    provenance: dict = field(default_factory=dict)

    def author(self, **kwargs) -> Release:
        """:func:`author_release` of this recipe (``kwargs``: out, cache_dir, progress, ...)."""
        return author_release(self.name, self.sources, self.clips, master_seed=self.master_seed,
                              version=self.version, description=self.description, citation=self.citation,
                              tag_vocabulary=self.tag_vocabulary, hfov_range=self.hfov_range,
                              provenance={**self.provenance, **kwargs.pop("provenance", {})}, **kwargs)


_RECIPE_KEYS = {"name", "version", "description", "citation", "master_seed", "tag_vocabulary", "hfov_range",
                "sources", "clips"}
_SOURCE_KEYS = {"id", "url", "license", "attribution", "trajectory", "trajectory_format", "fps", "scale_factor",
                "tags", "projection", "video", "sha256", "n_fingerprints"}
_CLIP_KEYS = {f for f in ClipRequest.__dataclass_fields__}


def load_recipe(path) -> Recipe:
    """Read a JSON recipe (docs/release-format.md, "Authoring").

    Layout::

        {"name": "orbit", "version": "1.0.0", "master_seed": 2025, "description": "...", "citation": "...",
         "tag_vocabulary": [...], "hfov_range": [30, 120],                     (both optional)
         "sources": [{"id": "...", "url": "https://...", "license": "...", "attribution": "...",
                      "trajectory": "gt/src.txt",   (TUM/KITTI/EuRoC/COLMAP/npz; world_from_rig, metres)
                      "scale_factor": 1.0, "tags": ["crowd"], "video": "videos/src.mp4"}, ...]
         "clips": [{"id": "...", "source_id": "...", "start_s": 12.0, "n_frames": 300,
                    "failed_faces": ["left"], "mode": null, ...}, ...]}

    A ``synthetic://`` source may omit ``trajectory`` (its GT is exact). Relative paths
    are relative to the recipe's folder.
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise InvalidInputError(f"recipe {path}: cannot be read as JSON ({exc})") from exc
    if not isinstance(data, dict):
        raise InvalidInputError(f"recipe {path}: must be a JSON object")
    _keys(data, _RECIPE_KEYS, {"name", "master_seed", "sources", "clips"}, f"recipe {path}")
    base = path.parent
    sources = []
    for k, s in enumerate(data["sources"]):
        _keys(s, _SOURCE_KEYS, {"id", "url", "license", "attribution"}, f"recipe {path}: sources[{k}]")
        extra = {key: s[key] for key in ("scale_factor", "projection", "sha256", "n_fingerprints") if key in s}
        if "tags" in s:
            extra["tags"] = tuple(s["tags"])
        if s.get("video"):
            extra["video"] = base / s["video"]
        if "trajectory" in s:
            from orbit_dataset.trajectory_io import read_trajectory

            traj = read_trajectory(base / s["trajectory"], s.get("trajectory_format"), fps=s.get("fps"))
            sources.append(SourceInput(id=s["id"], url=s["url"], license=s["license"], attribution=s["attribution"],
                                       timestamps=traj.timestamps, world_from_rig=traj.poses, **extra))
        elif str(s["url"]).startswith("synthetic://"):
            sources.append(SourceInput.synthetic(s["id"], s["url"], license=s["license"],
                                                 attribution=s["attribution"], **extra))
        else:
            raise InvalidInputError(f"recipe {path}: sources[{k}] ({s['id']!r}) needs a 'trajectory' file "
                                    "(only synthetic:// sources come with their own ground truth)")
    clips = []
    for k, c in enumerate(data["clips"]):
        _keys(c, _CLIP_KEYS, {"id", "source_id"}, f"recipe {path}: clips[{k}]")
        clips.append(ClipRequest(**{key: tuple(v) if isinstance(v, list) else v for key, v in c.items()}))
    hfov = data.get("hfov_range")
    return Recipe(name=data["name"], master_seed=int(data["master_seed"]), sources=sources, clips=clips,
                  version=data.get("version", "1.0.0"), description=data.get("description", ""),
                  citation=data.get("citation", ""),
                  tag_vocabulary=tuple(data.get("tag_vocabulary", CHALLENGE_TAGS)),
                  hfov_range=tuple(hfov) if hfov else None, provenance={"recipe": str(path.name)})


def _keys(obj, allowed: set, required: set, where: str) -> None:
    if not isinstance(obj, dict):
        raise InvalidInputError(f"{where}: must be a JSON object")
    missing, unknown = sorted(required - set(obj)), sorted(set(obj) - allowed)
    if missing or unknown:
        raise InvalidInputError(f"{where}: missing keys {missing}, unknown keys {unknown} (allowed: {sorted(allowed)})")
