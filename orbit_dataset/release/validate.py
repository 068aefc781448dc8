"""Validation rules of a release; each rule raises its own :class:`~orbit_dataset.errors.ReleaseError`.

Every message names where the problem is (release, source or clip id), the
field, the offending value and the fix. The rules (docs/release-format.md,
"Validation"):

================================  =====================================================
rule                              error
================================  =====================================================
schema version supported          :class:`~orbit_dataset.errors.SchemaVersionError`
ids safe as file names            :class:`~orbit_dataset.errors.UnsafeIdError`
ids unique                        :class:`~orbit_dataset.errors.DuplicateIdError`
numbers finite                    :class:`~orbit_dataset.errors.NonFiniteValueError`
poses are rigid (orthonormal)     :class:`~orbit_dataset.errors.NotOrthonormalError`
times strictly increasing, inside :class:`~orbit_dataset.errors.TimestampError`
frame counts consistent           :class:`~orbit_dataset.errors.FrameCountError`
tags from the vocabulary          :class:`~orbit_dataset.errors.UnknownTagError`
clips name existing sources       :class:`~orbit_dataset.errors.UnknownSourceError`
URL scheme supported              :class:`~orbit_dataset.errors.SourceURLError`
fingerprints well formed          :class:`~orbit_dataset.errors.FingerprintFormatError`
rotation spec readable, agrees    :class:`~orbit_dataset.errors.RotationSpecError`
values in range / allowed set     :class:`~orbit_dataset.errors.FieldValueError`
(optional) trajectory hash        :class:`~orbit_dataset.errors.TrajectoryMismatchError`
================================  =====================================================

The functions read attributes only (duck typing), so they validate the
dataclasses of :mod:`orbit_dataset.release` while those are being built.
Conventions: :mod:`orbit_dataset.conventions`; times in seconds, poses metres.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from orbit_dataset.errors import (
    DuplicateIdError,
    FieldValueError,
    FingerprintFormatError,
    FrameCountError,
    InvalidInputError,
    NonFiniteValueError,
    NotOrthonormalError,
    ReleaseError,
    RotationSpecError,
    SchemaVersionError,
    SourceURLError,
    TimestampError,
    UnknownSourceError,
    UnknownTagError,
    UnsafeIdError,
)
from orbit_dataset.geometry.rotations import rigid_defect
from orbit_dataset.media.fingerprint import FINGERPRINT_RE
from orbit_dataset.release.schema import (
    ID_PATTERN,
    PROJECTIONS,
    SHA256_RE,
    SUPPORTED_SCHEMA_VERSIONS,
    TAG_PATTERN,
    TAG_RE,
    VERSION_RE,
    id_problem,
    suggest_id,
    url_kind,
)
from orbit_dataset.synthetic.spec import parse_synthetic_url
from orbit_dataset.views.sampler import ClipSpec
from orbit_dataset.views.sampler import verify_trajectory as _verify

#: Slack (s) allowed when a clip's times are compared with its source's duration.
TIME_SLACK_S = 1e-6


class Plain(str):
    """A value shown as is in messages (a count such as "39 poses"), not as a quoted repr."""


def _short(value, limit: int = 80) -> str:
    text = str(value) if isinstance(value, Plain) else repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def fail(cls: type[ReleaseError], where: str, field: str, value, problem: str, fix: str):
    """Raise ``cls`` with the standard message ``"<where>: <field> = <value> <problem>. Fix: <fix>"``."""
    raise cls(f"{where}: {field} = {_short(value)} {problem}. Fix: {fix}", where=where, field=field,
              value=value, fix=fix)


def _is_int(x) -> bool:
    return isinstance(x, (numbers.Integral, np.integer)) and not isinstance(x, (bool, np.bool_))


def _is_real(x) -> bool:
    return isinstance(x, (numbers.Real, np.floating, np.integer)) and not isinstance(x, (bool, np.bool_))


def check_id(value, where: str, field: str = "id") -> None:
    """:class:`UnsafeIdError` unless ``value`` is a safe id (:data:`~orbit_dataset.release.schema.ID_PATTERN`)."""
    problem = id_problem(value)
    if problem:
        fail(UnsafeIdError, where, field, value, problem,
             f"rename it, e.g. to {suggest_id(value)!r} (pattern {ID_PATTERN}, no '..')")


def check_finite_number(value, where: str, field: str, *, positive: bool = True) -> float:
    """A finite real (> 0 if ``positive``): NonFiniteValueError / FieldValueError otherwise."""
    if not _is_real(value):
        fail(FieldValueError, where, field, value, "is not a number", "store a float")
    v = float(value)
    if not math.isfinite(v):
        fail(NonFiniteValueError, where, field, value, "is not finite", "store a finite number")
    if positive and v <= 0:
        fail(FieldValueError, where, field, value, "must be > 0", "store a positive number")
    return v


def check_vocabulary(vocabulary, where: str) -> tuple[str, ...]:
    """The tag vocabulary as a tuple, after checking names and uniqueness (UnknownTagError)."""
    vocab = tuple(vocabulary) if isinstance(vocabulary, (list, tuple)) else vocabulary
    if not isinstance(vocab, tuple) or not vocab:
        fail(UnknownTagError, where, "tag_vocabulary", vocabulary, "must be a non-empty list of tag names",
             "list the challenge tags the clips may use, e.g. orbit_dataset.release.CHALLENGE_TAGS")
    for tag in vocab:
        if not isinstance(tag, str) or not TAG_RE.match(tag):
            fail(UnknownTagError, where, "tag_vocabulary", tag, f"is not a valid tag name ({TAG_PATTERN})",
                 "use lower-case names such as 'crowd' or 'night-rain'")
    dup = sorted({t for t in vocab if vocab.count(t) > 1})
    if dup:
        fail(UnknownTagError, where, "tag_vocabulary", dup, "appear more than once", "list each tag once")
    return vocab


def check_release_meta(name, version, schema_version, description, citation, tag_vocabulary) -> None:
    """Rules on the release as a whole (release.json)."""
    where = f"release {name!r}"
    if not _is_int(schema_version) or int(schema_version) not in SUPPORTED_SCHEMA_VERSIONS:
        fail(SchemaVersionError, where, "schema_version", schema_version,
             f"is not supported by this orbit-dataset (it reads schema versions {list(SUPPORTED_SCHEMA_VERSIONS)})",
             "upgrade orbit-dataset (pip install -U orbit-dataset), or re-author the release with this version")
    check_id(name, where, "name")
    if not isinstance(version, str) or not VERSION_RE.match(version):
        fail(FieldValueError, where, "version", version, "is not a version string (e.g. '1.0.0')",
             "give the release a version such as '1.0.0'")
    for field, value in (("description", description), ("citation", citation)):
        if not isinstance(value, str):
            fail(FieldValueError, where, field, value, "must be a string", "store text (it may be empty)")
    check_vocabulary(tag_vocabulary, where)


def check_source(src) -> None:
    """Rules on one source (sources.parquet row)."""
    check_id(src.id, f"source {src.id!r}")
    where = f"source {src.id!r}"
    try:
        kind = url_kind(src.url)
    except ValueError as exc:
        fail(SourceURLError, where, "url", src.url, f"is not a supported source URL: {exc}",
             "use https://..., https://www.youtube.com/watch?v=<id>, youtube://<id>, hf://<repo>/<path>, "
             "file://<path> or synthetic://<name>?...")
    for field in ("license", "attribution"):
        value = getattr(src, field)
        if not isinstance(value, str) or not value.strip():
            fail(FieldValueError, where, field, value, "must be a non-empty string",
                 "record the source's licence (SPDX id or text) and the credit line its author asks for")
    if src.projection not in PROJECTIONS:
        fail(FieldValueError, where, "projection", src.projection, f"is not one of {list(PROJECTIONS)}",
             "convert the source to equirectangular or leave it out")
    for field in ("width", "height"):
        value = getattr(src, field)
        if not _is_int(value) or value <= 0:
            fail(FieldValueError, where, field, value, "must be a positive integer", "store the frame size in pixels")
    for field in ("width", "height"):
        if getattr(src, field) < 2:
            fail(FieldValueError, where, field, getattr(src, field), "is below 2 pixels",
                 "store the decoded (stored) frame size: any W x H of the whole sphere, 2:1 or not")
    check_finite_number(src.fps, where, "fps")
    duration = check_finite_number(src.duration_s, where, "duration_s")
    times = np.asarray(src.fingerprint_times, dtype=np.float64)
    fps_list = list(src.fingerprints)
    if times.ndim != 1 or times.size == 0:
        fail(FingerprintFormatError, where, "fingerprint_times", src.fingerprint_times,
             "must list at least one time", "fingerprint a few source frames (orbit_builder.authoring.author does)")
    if len(fps_list) != times.size:
        fail(FingerprintFormatError, where, "fingerprints", Plain(f"{len(fps_list)} fingerprints"),
             f"do not match the {times.size} fingerprint_times", "store one fingerprint per time")
    _check_times(times, where, "fingerprint_times", duration)
    for k, fp in enumerate(fps_list):
        if not isinstance(fp, str) or not FINGERPRINT_RE.match(fp):
            fail(FingerprintFormatError, where, f"fingerprints[{k}]", fp, "is not 16 lower-case hex digits",
                 "store orbit_dataset.media.fingerprint.frame_fingerprint of the frame")
    if src.sha256 is not None and (not isinstance(src.sha256, str) or not SHA256_RE.match(src.sha256)):
        fail(FieldValueError, where, "sha256", src.sha256, "is not 64 lower-case hex digits or null",
             "store hashlib.sha256 of the file, or null")
    size = src.size_bytes
    if size is not None and (isinstance(size, bool) or not isinstance(size, (int, np.integer)) or int(size) <= 0):
        fail(FieldValueError, where, "size_bytes", size, "is not a positive integer or null",
             "store os.path.getsize of the authored file, or null")
    if kind == "synthetic":
        spec = parse_synthetic_url(src.url)
        for field, want in (("width", spec.width), ("height", spec.height), ("fps", spec.fps),
                            ("duration_s", spec.n_frames / spec.fps)):
            if not math.isclose(float(getattr(src, field)), float(want), rel_tol=1e-9, abs_tol=1e-9):
                fail(FieldValueError, where, field, getattr(src, field), f"disagrees with its synthetic URL ({want!r})",
                     "store the values the URL implies (width=w, height=h, fps, duration_s=frames/fps)")


def _check_times(times: np.ndarray, where: str, field: str, duration: float) -> None:
    if not np.all(np.isfinite(times)):
        k = int(np.flatnonzero(~np.isfinite(times))[0])
        fail(NonFiniteValueError, where, f"{field}[{k}]", float(times[k]), "is not finite", "store finite seconds")
    steps = np.diff(times)
    if np.any(steps <= 0):
        k = int(np.flatnonzero(steps <= 0)[0])
        fail(TimestampError, where, f"{field}[{k + 1}]", float(times[k + 1]),
             f"is not after {field}[{k}] = {float(times[k])!r} (times must be strictly increasing)",
             "sort the frames by time and drop duplicates")
    if times[0] < -TIME_SLACK_S or times[-1] > duration + TIME_SLACK_S:
        bad = float(times[0]) if times[0] < -TIME_SLACK_S else float(times[-1])
        fail(TimestampError, where, field, bad, f"lies outside the source's timeline [0, {duration!r}] s",
             "use times of the source video (seconds from its first frame), or fix the source's duration_s")


def check_clip(clip, sources, vocabulary, *, verify_trajectory: bool = False) -> None:
    """Rules on one clip (clips.parquet row); ``sources`` maps id -> source."""
    check_id(clip.id, f"clip {clip.id!r}")
    where = f"clip {clip.id!r}"
    if not isinstance(clip.source_id, str) or clip.source_id not in sources:
        known = ", ".join(sorted(sources)) or "none"
        fail(UnknownSourceError, where, "source_id", clip.source_id, f"names no source of the release (sources: {known})",
             "add the source to sources.parquet or correct the id")
    source = sources[clip.source_id]
    check_id(clip.split, where, "split")
    check_finite_number(clip.fps, where, "fps")
    check_finite_number(clip.scale_factor, where, "scale_factor")
    times = np.asarray(clip.source_times)
    if times.dtype.kind not in "fiu" or times.ndim != 1:
        fail(FieldValueError, where, "source_times", times.shape, "must be a 1-D array of seconds",
             "store one source time per frame")
    n = times.size
    if n < 2:
        fail(FrameCountError, where, "source_times", Plain(f"{n} frame(s)"), "are too few (a clip needs at least 2 frames)",
             "cut a longer clip")
    poses = np.asarray(clip.world_from_rig)
    if poses.ndim != 3 or poses.shape[1:] != (4, 4) or poses.dtype.kind not in "fiu":
        fail(FieldValueError, where, "world_from_rig", poses.shape, "must be an (N, 4, 4) array",
             "store one 4x4 world_from_rig pose per frame")
    if poses.shape[0] != n:
        fail(FrameCountError, where, "world_from_rig", Plain(f"{poses.shape[0]} poses"), f"for {n} source_times",
             "store exactly one pose per frame time")
    fingerprints = list(clip.frame_fingerprints)
    if len(fingerprints) != n:
        fail(FrameCountError, where, "frame_fingerprints", Plain(f"{len(fingerprints)} fingerprints"), f"for {n} frames",
             "re-author the clip (orbit_builder.authoring.author fingerprints every rendered frame)")
    _check_times(times.astype(np.float64), where, "source_times", float(source.duration_s))
    _check_poses(poses.astype(np.float64), where)
    _check_tags(clip.tags, vocabulary, where)
    for k, fp in enumerate(fingerprints):
        if not isinstance(fp, str) or not FINGERPRINT_RE.match(fp):
            fail(FingerprintFormatError, where, f"frame_fingerprints[{k}]", fp, "is not 16 lower-case hex digits",
                 "store orbit_dataset.media.fingerprint.frame_fingerprint of the rendered frame")
    spec = _check_rotation(clip, where)
    if spec.n_frames != n:
        fail(FrameCountError, where, "rotation.n_frames", spec.n_frames, f"differs from the clip's {n} frames",
             "re-sample the rotation spec with n_frames = len(source_times)")
    if verify_trajectory:
        _verify(spec, clip.trajectory_hash)  # TrajectoryMismatchError


def _check_poses(poses: np.ndarray, where: str) -> None:
    defect = rigid_defect(poses)
    if defect is None:
        return
    k = defect.index
    if defect.problem == "nonfinite":
        fail(NonFiniteValueError, where, f"world_from_rig[{k}]", poses[k].tolist(), "contains NaN or inf",
             "drop the frame or interpolate its pose")
    if defect.problem == "last_row":
        fail(NotOrthonormalError, where, f"world_from_rig[{k}] last row", poses[k, 3].tolist(),
             "is not (0, 0, 0, 1)", "store rigid 4x4 poses [R | t; 0 0 0 1]")
    fail(NotOrthonormalError, where, f"world_from_rig[{k}] rotation", poses[k, :3, :3].round(6).tolist(),
         defect.describe(),
         "orthonormalise it (orbit_dataset.geometry.rotations.nearest_rotation) before authoring; a scale must go into "
         "the translations, not the rotation")


def _check_tags(tags, vocabulary, where: str) -> None:
    tags = list(tags)
    for tag in tags:
        if tag not in vocabulary:
            fail(UnknownTagError, where, "tags", tag, f"is not in the release's tag vocabulary {list(vocabulary)}",
                 "use a tag of the vocabulary, or add it to the release's tag_vocabulary")
    dup = sorted({t for t in tags if tags.count(t) > 1})
    if dup:
        fail(FieldValueError, where, "tags", dup, "appear more than once", "list each tag once")


def _check_rotation(clip, where: str):
    if not isinstance(clip.rotation, dict):
        fail(RotationSpecError, where, "rotation", clip.rotation, "is not a dict", "store ClipSpec.to_dict()")
    try:
        spec = ClipSpec.from_dict(clip.rotation)
    except (InvalidInputError, TypeError) as exc:
        fail(RotationSpecError, where, "rotation", clip.rotation.get("seed"), f"is not a readable ClipSpec: {exc}",
             "store orbit_dataset.views.sampler.ClipSpec.to_dict() of the clip (re-author it with this orbit-dataset)")
    if not math.isclose(spec.fps, float(clip.fps), rel_tol=1e-12):
        fail(RotationSpecError, where, "rotation.fps", spec.fps, f"differs from the clip's fps {clip.fps!r}",
             "sample the rotation spec at the clip's output frame rate")
    if not isinstance(clip.trajectory_hash, str) or not SHA256_RE.match(clip.trajectory_hash):
        fail(RotationSpecError, where, "trajectory_hash", clip.trajectory_hash, "is not 64 lower-case hex digits",
             "store orbit_dataset.views.sampler.synthesize(spec).hash")
    return spec


def check_unique(ids, what: str, where: str) -> None:
    """:class:`DuplicateIdError` if an id appears twice."""
    seen: set = set()
    for i in ids:
        if i in seen:
            fail(DuplicateIdError, where, f"{what} id", i, "appears more than once", f"give every {what} its own id")
        seen.add(i)


def validate_release(release, *, verify_trajectories: bool = False) -> None:
    """Apply every rule to a :class:`~orbit_dataset.release.Release` (raises the first violation).

    Args:
        release: the release (attributes as in :class:`orbit_dataset.release.Release`).
        verify_trajectories: also re-synthesize every clip's rotations and compare its
            trajectory hash (:class:`~orbit_dataset.errors.TrajectoryMismatchError`).
    """
    check_release_meta(release.name, release.version, release.schema_version, release.description,
                       release.citation, release.tag_vocabulary)
    where = f"release {release.name!r}"
    for key, src in release.sources.items():
        if key != src.id:
            fail(FieldValueError, where, "sources key", key, f"differs from the source's id {src.id!r}",
                 "key the sources mapping by source id")
        check_source(src)
    if not release.clips:
        fail(FieldValueError, where, "clips", [], "is empty", "a release needs at least one clip")
    check_unique([c.id for c in release.clips], "clip", where)
    for clip in release.clips:
        check_clip(clip, release.sources, release.tag_vocabulary, verify_trajectory=verify_trajectories)
