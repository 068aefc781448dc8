"""What a release is authored from, and each clip's resolved plan (part of
:mod:`orbit_builder.authoring.author`, which re-exports every public name here).

:class:`SourceInput` (a 360° source with its GT ``world_from_rig`` in metres at
source timestamps) and :class:`ClipRequest` (one clip to cut from it) are the
inputs. :func:`plan_clip` resolves a request without rendering anything: its GT
frames (matched by *timestamp*), its rotation seed (:func:`draw_seed`, from the
master seed), its base cube face (:func:`choose_base_face`, paper Sec. 3.3), an
HFOV from a variant's range (:func:`draw_hfov`), and the
:func:`orbit_dataset.views.sampler.sample_clip_spec` spec and trajectory.

Conventions: :mod:`orbit_dataset.conventions`: poses ``world_from_rig`` 4x4 in
metres, times in seconds on the source timeline, angles in degrees.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import numpy as np

from orbit_dataset.conventions import CUBE_FACES
from orbit_dataset.errors import InvalidInputError
from orbit_dataset.media.projection import OVERRIDES
from orbit_dataset.rng import stream
from orbit_dataset.synthetic import trajectory
from orbit_dataset.synthetic.spec import parse_synthetic_url
from orbit_dataset.views.sampler import sample_clip_spec, synthesize

#: Cube faces, in the order the paper cross-validates them (the front initialises the rig SfM).
CROSS_VALIDATED_FACES = ("right", "back", "left")
#: Source frames fingerprinted per source (evenly spaced over its GT frames).
DEFAULT_SOURCE_FINGERPRINTS = 5
#: Slack when a requested start time is matched to a GT timestamp (s).
TIME_MATCH_S = 1e-6


@dataclass(frozen=True)
class SourceInput:
    """A 360° source to author clips from.

    Attributes:
        id, url, license, attribution: as in :class:`orbit_dataset.release.Source`.
        timestamps: (M,) GT frame times, seconds on the source timeline, strictly increasing.
        world_from_rig: (M, 4, 4) GT rig poses, metres (``scale_factor`` already applied).
        scale_factor: the SfM-to-metric factor that was applied (1.0 for synthetic sources).
        tags: challenge labels of the source (clips inherit them unless a request says otherwise).
        projection: None (the default): the video must be the whole sphere by the rule annotate applies
            (:func:`orbit_dataset.media.full_sphere.require_full_sphere`: its spherical metadata, else a
            test on a few frames of the GT's time range), checked before anything is rendered;
            ``"equirectangular"``: declared so (the override, as ``orbit annotate --projection``), not
            tested. The release records ``"equirectangular"`` either way.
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
    projection: str | None = None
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
        if self.projection is not None and self.projection not in OVERRIDES:
            raise InvalidInputError(f"source {self.id!r}: projection {self.projection!r} is not one of "
                                    f"{list(OVERRIDES)}; leave it out to have the video tested, or convert the video")
        if self.video is not None:
            object.__setattr__(self, "video", Path(self.video))

    @classmethod
    def synthetic(cls, id: str, url: str, *, license: str = "CC0-1.0",
                  attribution: str = "orbit-dataset synthetic 360° world", tags: Sequence[str] | None = None,
                  **kwargs) -> SourceInput:
        """A ``synthetic://`` source with its exact GT (:func:`orbit_dataset.synthetic.trajectory`);
        tags default to the world's simulated challenges."""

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
class PlannedClip:
    request: ClipRequest
    source_times: np.ndarray
    world_from_rig: np.ndarray
    spec: object
    trajectory: object
    tags: tuple[str, ...]
    fps: float


def gt_rate(src: SourceInput) -> float:
    """The source's GT frame rate (median step), snapped to a nominal rate (:func:`snap_rate`)."""
    return snap_rate(1.0 / float(np.median(np.diff(src.timestamps))))


def snap_rate(rate: float) -> float:
    """``rate`` (frames/s) as the nearest fraction with a denominator of at most 1001 (30, 25,
    30000/1001 ...) when it is that within 1e-9 relative, else unchanged: a rate measured from
    float timestamps (1 / median step) is 30.000000000000107, not 30, and would carry the error
    into every clip's metadata and timestamps."""
    nominal = float(Fraction(rate).limit_denominator(1001))
    return nominal if abs(nominal - rate) <= 1e-9 * abs(rate) else rate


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
              hfov_range: tuple[float, float] | None = None) -> PlannedClip:
    """Resolve one request: its GT frames, seed, base face and rotation spec (no rendering)."""
    idx = _frame_indices(req, src)
    fps = float(req.fps) if req.fps is not None else gt_rate(src) / req.stride
    seed = draw_seed(master_seed, req.id) if req.seed is None else int(req.seed)
    base_face = req.base_face or choose_base_face(master_seed, req.id, req.failed_faces)
    hfov = req.hfov_deg
    if hfov is None and hfov_range is not None:
        hfov = draw_hfov(seed, hfov_range)
    spec = sample_clip_spec(seed, int(idx.size), fps, base_face=base_face, mode=req.mode, noise=req.noise,
                            frame_format=req.frame_format, hfov_deg=hfov)
    tags = src.tags if req.tags is None else req.tags
    return PlannedClip(req, src.timestamps[idx], src.world_from_rig[idx], spec, synthesize(spec), tuple(tags), fps)
