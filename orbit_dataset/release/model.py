"""Releases: the metadata the package distributes instead of videos.

A release is a folder::
    release.json      name, version, schema version, description, citation, tag vocabulary,
                      provenance, counts, and the content fingerprint
    sources.parquet   one row per 360° source video (URL, licence, expected format, fingerprints)
    clips.parquet     one row per clip (source times, GT world_from_rig, rotation seed and spec,
                      tags, per-frame fingerprints of the expected render)
    SUMMARY.md        the same, summarised for people (clips per tag, mode, noise, format)

Every field is documented in ``docs/release-format.md`` (and in
:data:`orbit_dataset.release.schema.SOURCE_COLUMNS` / ``CLIP_COLUMNS``).
:func:`load_release` validates on load (one typed error per rule, see
:mod:`orbit_dataset.release.validate`); a :class:`Release` object is always
valid, because its constructor runs the same rules. Reading, writing and
summaries live in :mod:`orbit_dataset.release.io` and are re-exported here.

Conventions: :mod:`orbit_dataset.conventions`. Poses are ``world_from_rig`` 4x4
in metres (the SfM-to-metric ``scale_factor`` already applied); a view's pose is
``world_from_camera = world_from_rig @ rig_from_view``; times are seconds, on the
source timeline for ``source_times`` and ``i / fps`` for clip frame ``i``;
angles are degrees. Pure NumPy / pyarrow: this module never imports PyAV.
"""

from __future__ import annotations

import copy
import functools
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

import numpy as np

from orbit_dataset.canonical import canonical_hash, canonical_json
from orbit_dataset.errors import DuplicateIdError, FieldValueError, ReleaseLookupError, UnknownTagError
from orbit_dataset.geometry.camera import intrinsics_from_hfov
from orbit_dataset.messages import preview
from orbit_dataset.release.schema import (
    orientation_of,
    url_kind,
)
from orbit_dataset.release.validate import fail, validate_release
from orbit_dataset.views.sampler import ClipSpec, verify_trajectory

_FINGERPRINT_TAG = b"orbit-dataset/release/v1\x00"


def _readonly(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


# ----------------------------------------------------------------------------- dataclasses


@dataclass(frozen=True)
class Source:
    """One 360° source video (a row of sources.parquet).

    Attributes:
        id: safe as a file name (``release_schema.ID_PATTERN``).
        url: where to get it: ``https://``, YouTube (``https://www.youtube.com/watch?v=...``
            or ``youtube://<id>``), ``hf://<repo>/<path>``, ``file://<path>``, ``synthetic://...``.
        license, attribution: the source's licence and the credit line it asks for.
        projection: "equirectangular".
        width, height, fps, duration_s: what a correct download decodes to (pixels, frames/s, s);
            width x height is the stored frame size, any ratio (2:1, the sphere stretched to 16:9,
            640 x 322 with a non-square sample aspect): longitude spans the width and latitude the
            height, so a build renders the same pixels from a file of that size.
        fingerprint_times: (K,) source times in seconds of the fingerprinted frames.
        fingerprints: K :func:`~orbit_dataset.media.fingerprint.frame_fingerprint` of the decoded
            RGB source frames at those times (verify a download with them).
        sha256: SHA-256 of the expected file, or None (re-encoded downloads differ).
        size_bytes: byte size of the file the release was authored from, or None (releases
            authored before it was recorded, synthetic sources). A direct download whose
            ``Content-Length`` or final size differs is refused before any decoding.
    """

    id: str
    url: str
    license: str
    attribution: str
    projection: str
    width: int
    height: int
    fps: float
    duration_s: float
    fingerprint_times: tuple[float, ...]
    fingerprints: tuple[str, ...]
    sha256: str | None = None
    size_bytes: int | None = None

    def __post_init__(self):
        object.__setattr__(self, "fingerprint_times", tuple(float(t) for t in self.fingerprint_times))
        object.__setattr__(self, "fingerprints", tuple(self.fingerprints))

    @property
    def url_kind(self) -> str:
        """"https", "youtube", "hf", "file" or "synthetic" (:func:`~orbit_dataset.release.schema.url_kind`)."""
        return url_kind(self.url)

    def to_dict(self) -> dict:
        """JSON-able dict of every field (tuples as lists)."""
        return {"id": self.id, "url": self.url, "license": self.license, "attribution": self.attribution,
                "projection": self.projection, "width": int(self.width), "height": int(self.height),
                "fps": float(self.fps), "duration_s": float(self.duration_s),
                "fingerprint_times": list(self.fingerprint_times), "fingerprints": list(self.fingerprints),
                "sha256": self.sha256,
                **({} if self.size_bytes is None else {"size_bytes": int(self.size_bytes)})}


@dataclass(frozen=True, eq=False)
class Clip:
    """One benchmark clip (a row of clips.parquet); N frames.

    Attributes:
        id: safe as a file name.
        source_id: the :class:`Source` it is cut from.
        split: "test" for the benchmark (others allowed).
        source_times: (N,) float64 seconds on the source timeline, strictly increasing;
            the renderer decodes the source frame nearest each (frames match by time).
        world_from_rig: (N, 4, 4) float64 ground-truth rig poses, metres (metric scale applied).
        scale_factor: the SfM-to-metric factor that was applied (1.0 for synthetic sources).
        rotation: ``ClipSpec.to_dict()`` (seed, sampler version, mode, noise, base face and
            angles, HFOV, frame format, every mode parameter).
        trajectory_hash: ``synthesize(spec).hash``; checked before rendering.
        tags: challenge tags (a subset of the release's vocabulary).
        frame_fingerprints: N fingerprints of the expected rendered RGB frames.
        fps: output frame rate; clip frame i is at i / fps.

    Arrays are read-only copies. Equality compares every field.
    """

    id: str
    source_id: str
    split: str
    source_times: np.ndarray
    world_from_rig: np.ndarray
    scale_factor: float
    rotation: dict
    trajectory_hash: str
    tags: tuple[str, ...]
    frame_fingerprints: tuple[str, ...]
    fps: float

    def __post_init__(self):
        try:
            times = np.array(self.source_times, dtype=np.float64)
            poses = np.array(self.world_from_rig, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise FieldValueError(f"clip {self.id!r}: source_times / world_from_rig are not numeric arrays ({exc}). "
                                  "Fix: pass (N,) seconds and (N, 4, 4) poses", where=f"clip {self.id!r}") from exc
        object.__setattr__(self, "source_times", _readonly(times))
        object.__setattr__(self, "world_from_rig", _readonly(poses))
        object.__setattr__(self, "rotation", copy.deepcopy(dict(self.rotation)) if isinstance(self.rotation, Mapping)
                           else self.rotation)
        object.__setattr__(self, "tags", (self.tags,) if isinstance(self.tags, str) else tuple(self.tags))
        object.__setattr__(self, "frame_fingerprints", tuple(self.frame_fingerprints))

    # -- derived -------------------------------------------------------------------------
    @functools.cached_property
    def spec(self):
        """The :class:`~orbit_dataset.views.sampler.ClipSpec` of :attr:`rotation`."""

        return ClipSpec.from_dict(self.rotation)

    @property
    def n_frames(self) -> int:
        return int(self.source_times.shape[0])

    @property
    def hfov_deg(self) -> float:
        return float(self.spec.hfov_deg)

    @property
    def width(self) -> int:
        return int(self.spec.width)

    @property
    def height(self) -> int:
        return int(self.spec.height)

    @property
    def frame_format(self) -> str:
        return self.spec.frame_format

    @property
    def orientation(self) -> str:
        """"landscape" or "portrait"."""
        return orientation_of(self.width, self.height)

    @property
    def mode(self) -> str:
        return self.spec.mode

    @property
    def noise(self) -> str:
        """Handheld noise level: "none", "medium" or "large"."""
        return self.spec.noise_level

    @property
    def seed(self) -> int:
        return int(self.spec.seed)

    @property
    def base_face(self) -> str:
        return self.spec.base_face

    @property
    def K(self) -> np.ndarray:
        """(3, 3) intrinsics (pixel centres at integer coordinates)."""
        return intrinsics_from_hfov(self.width, self.height, self.hfov_deg)

    @property
    def timestamps(self) -> np.ndarray:
        """(N,) clip times ``i / fps`` in seconds."""
        return np.arange(self.n_frames, dtype=np.float64) / float(self.fps)

    @property
    def source_start_s(self) -> float:
        """Source time of the first frame."""
        return float(self.source_times[0])

    @property
    def source_end_s(self) -> float:
        """Source time of the last frame."""
        return float(self.source_times[-1])

    def rig_from_view(self) -> np.ndarray:
        """(N, 3, 3) view rotations, re-synthesized from the spec after checking the trajectory hash.

        Raises:
            TrajectoryMismatchError: the sampler drifted; the clip must not be rendered.
        """

        return verify_trajectory(self.spec, self.trajectory_hash).rig_from_view

    def world_from_camera(self) -> np.ndarray:
        """(N, 4, 4) camera poses ``world_from_rig @ rig_from_view`` (OpenCV camera axes, metres)."""
        pose = np.zeros((self.n_frames, 4, 4))
        pose[:, :3, :3] = self.rig_from_view()
        pose[:, 3, 3] = 1.0
        return self.world_from_rig @ pose

    def to_dict(self) -> dict:
        """JSON-able dict of every field (arrays as nested lists; floats exact)."""
        return {"id": self.id, "source_id": self.source_id, "split": self.split, "fps": float(self.fps),
                "scale_factor": float(self.scale_factor), "source_times": self.source_times.tolist(),
                "world_from_rig": self.world_from_rig.tolist(), "rotation": self.rotation,
                "trajectory_hash": self.trajectory_hash, "tags": list(self.tags),
                "frame_fingerprints": list(self.frame_fingerprints)}

    def __setstate__(self, state):  # unpickled arrays come back writeable: make them read-only again
        self.__dict__.update(state)
        for name in ("source_times", "world_from_rig"):
            self.__dict__[name].setflags(write=False)

    def __eq__(self, other):
        if not isinstance(other, Clip):
            return NotImplemented
        return canonical_json(self.to_dict()) == canonical_json(other.to_dict())

    __hash__ = None  # mutable arrays inside: not hashable


@dataclass(frozen=True, eq=False)
class Release:
    """A validated release: sources, clips and what describes them.

    Attributes:
        name: safe id (e.g. "mini", "orbit"); version: e.g. "1.0.0".
        schema_version: layout version (:data:`SCHEMA_VERSION`).
        description, citation: text.
        tag_vocabulary: tags clips may carry (default :data:`CHALLENGE_TAGS`; extensible).
        sources: id -> :class:`Source` (a sequence of sources is accepted and keyed by id).
        clips: the clips, in release order.
        provenance: how it was authored (tool, recipe, master seed); not part of
            :meth:`fingerprint`.

    The constructor validates (:func:`orbit_dataset.release.validate.validate_release`).
    """

    name: str
    version: str
    schema_version: int
    description: str
    citation: str
    tag_vocabulary: tuple[str, ...]
    sources: dict[str, Source]
    clips: tuple[Clip, ...]
    provenance: dict = field(default_factory=dict)

    def __post_init__(self):
        if isinstance(self.tag_vocabulary, (list, tuple)):
            object.__setattr__(self, "tag_vocabulary", tuple(self.tag_vocabulary))
        sources = self.sources
        if not isinstance(sources, Mapping):
            sources = list(sources)
            ids = [s.id for s in sources]
            dup = sorted({i for i in ids if ids.count(i) > 1})
            if dup:
                fail(DuplicateIdError, f"release {self.name!r}", "source id", dup[0], "appears more than once",
                     "give every source its own id")
            sources = {s.id: s for s in sources}
        object.__setattr__(self, "sources", dict(sources))
        object.__setattr__(self, "clips", tuple(self.clips))
        object.__setattr__(self, "provenance", copy.deepcopy(dict(self.provenance or {})))
        validate_release(self)

    # -- queries -------------------------------------------------------------------------
    def clip(self, clip_id: str) -> Clip:
        """The clip with this id (:class:`~orbit_dataset.errors.ReleaseLookupError` if none)."""
        for c in self.clips:
            if c.id == clip_id:
                return c
        raise ReleaseLookupError(f"release {self.name!r} has no clip {clip_id!r}; its clips are "
                                 f"{preview([c.id for c in self.clips])}")

    def source(self, source_id: str) -> Source:
        """The source with this id (:class:`~orbit_dataset.errors.ReleaseLookupError` if none)."""
        try:
            return self.sources[source_id]
        except KeyError:
            raise ReleaseLookupError(f"release {self.name!r} has no source {source_id!r}; its sources are "
                                     f"{preview(list(self.sources))}") from None

    def select(self, challenges: Iterable[str] | str | None = None, clip_ids: Iterable[str] | None = None,
               split: str | None = None) -> list[Clip]:
        """Clips, in release order, that carry any of ``challenges``, are in ``clip_ids`` and in ``split``.

        Each filter left at None selects everything. Unknown tags raise
        :class:`~orbit_dataset.errors.UnknownTagError`, unknown clip ids
        :class:`~orbit_dataset.errors.ReleaseLookupError`.
        """
        wanted_tags = None
        if challenges is not None:
            wanted_tags = {challenges} if isinstance(challenges, str) else set(challenges)
            unknown = sorted(wanted_tags - set(self.tag_vocabulary))
            if unknown:
                raise UnknownTagError(f"release {self.name!r}: challenge(s) {unknown} are not in its tag vocabulary "
                                      f"{list(self.tag_vocabulary)}. Fix: choose from the vocabulary",
                                      where=f"release {self.name!r}", field="challenges", value=unknown)
        wanted_ids = None
        if clip_ids is not None:
            wanted_ids = {clip_ids} if isinstance(clip_ids, str) else set(clip_ids)
            missing = sorted(wanted_ids - {c.id for c in self.clips})
            if missing:
                raise ReleaseLookupError(f"release {self.name!r} has no clip(s) {missing}")
        return [c for c in self.clips
                if (wanted_tags is None or wanted_tags & set(c.tags))
                and (wanted_ids is None or c.id in wanted_ids)
                and (split is None or c.split == split)]

    @property
    def n_frames(self) -> int:
        """Frames over all clips."""
        return sum(c.n_frames for c in self.clips)

    def validate(self, verify_trajectories: bool = True) -> None:
        """Re-run every rule; with ``verify_trajectories`` also re-synthesize and hash each clip's rotations."""
        validate_release(self, verify_trajectories=verify_trajectories)

    def _canonical(self) -> dict:
        return {"schema_version": int(self.schema_version), "name": self.name, "version": self.version,
                "description": self.description, "citation": self.citation,
                "tag_vocabulary": list(self.tag_vocabulary),
                "sources": [s.to_dict() for s in self.sources.values()],
                "clips": [c.to_dict() for c in self.clips]}

    def fingerprint(self) -> str:
        """SHA-256 (hex) of the canonical content: every field of the release, its sources
        and clips (floats exact, in order), except :attr:`provenance`."""
        return canonical_hash(self._canonical(), tag=_FINGERPRINT_TAG)
