"""Exceptions raised by orbit-dataset.

Every error derives from :class:`OrbitError`, and each subclass also derives
from the built-in exception a caller would naturally catch (``ValueError``,
``FileNotFoundError``, ...), so ``except ValueError`` keeps working. Messages
name the offending value and say how to fix it.
"""

from __future__ import annotations

from enum import StrEnum


class OrbitError(Exception):
    """Base class of every error raised by orbit-dataset."""


class InvalidInputError(OrbitError, ValueError):
    """An argument has the wrong shape, range or type (the message names it)."""


class ConventionError(InvalidInputError):
    """A pose, rotation or intrinsics matrix violates the declared conventions
    (not orthonormal, not finite, wrong shape)."""


class OrbitFileNotFoundError(OrbitError, FileNotFoundError):
    """A file the caller named does not exist."""


class VideoError(OrbitError, OSError):
    """A video could not be opened, decoded or encoded."""


class FrameNotFoundError(OrbitError, LookupError):
    """No decoded frame lies within the tolerance of a requested timestamp."""


class TrajectoryFormatError(InvalidInputError):
    """A trajectory file (TUM, KITTI, EuRoC, COLMAP images.txt, .npy/.npz) could
    not be parsed; the message names the file, the line and the expected layout."""


class AssociationError(InvalidInputError):
    """No pose of an estimate lies within the time tolerance of the reference
    timestamps (wrong time unit or offset, or a too small ``max_diff``)."""


class DegenerateTrajectoryError(InvalidInputError):
    """A metric is undefined for this input: too few poses, a ground truth that
    never moves, or no usable relative motion. The message says which and why."""


class SamplerVersionError(InvalidInputError):
    """A clip spec names a view-trajectory sampler version that this installation
    does not implement (install the orbit-dataset release that wrote it)."""


class TrajectoryMismatchError(OrbitError, ValueError):
    """A re-synthesized view trajectory does not match the hash stored with its
    clip: the sampler or a numerical library drifted, and the clip must not be
    rendered from it."""


class MissingDependencyError(OrbitError, ImportError):
    """An optional dependency is not installed; the message names the extra to
    install (e.g. ``pip install 'orbit-dataset[plot]'``)."""


class SfmError(OrbitError, RuntimeError):
    """Structure from motion (pycolmap) could not run or produced nothing usable; the message
    says which stage and what to try."""


class BaselineError(OrbitError, RuntimeError):
    """A baseline method (``orbit baseline``) could not run on a clip, or its output could not be read
    back; the message names the clip, the method and what to check."""


class SyntheticURLError(InvalidInputError):
    """A ``synthetic://`` source URL or a synthetic-world spec is malformed or out
    of range; the message names the key or value and the accepted form."""


class SourceError(OrbitError):
    """A source video could not be fetched, or is not the video the release describes.

    ``status`` is the source's entry in a build's availability manifest
    (:data:`SOURCE_STATUSES`); every subclass sets its own. ``source_id`` names the
    source when the raiser knows it.
    """

    status = "error"

    def __init__(self, message: str = "", *, source_id: str | None = None):
        super().__init__(message)
        self.source_id = source_id


class UnsupportedSourceError(SourceError, InvalidInputError):
    """A release names a source whose URL this installation cannot fetch (unknown
    scheme, or a provider whose optional extra is missing); the message says how to
    provide the file locally instead (``--source-dir``)."""

    status = "unsupported"


class SchemeNotAllowedError(UnsupportedSourceError):
    """A source URL's kind is not in the build's allowed kinds (e.g. ``file://`` in a release
    fetched from the Hub, or plain ``http://`` to a non-loopback host)."""

    status = "not-allowed"


class SourceUnavailableError(SourceError, OSError):
    """A source could not be fetched. Subclasses say why; the message carries the
    server's or downloader's own error text."""

    status = "unavailable"


class SourceRemovedError(SourceUnavailableError, FileNotFoundError):
    """The source is gone: HTTP 404/410, a removed or terminated video, a missing Hub file."""

    status = "removed"


class SourcePrivateError(SourceUnavailableError, PermissionError):
    """The source exists but needs an account: HTTP 401/403, a private or members-only video
    (a cookies file may help: ``--cookies``)."""

    status = "private"


class GeoBlockedError(SourceUnavailableError, PermissionError):
    """The source is not available from this country (HTTP 451, a geo-restricted video)."""

    status = "geo-blocked"


class RateLimitedError(SourceUnavailableError, ConnectionError):
    """The host refused more requests for now (HTTP 429, a bot check); retry later, slower."""

    status = "rate-limited"


class NetworkError(SourceUnavailableError, ConnectionError):
    """The host could not be reached or kept failing (refused, reset, 5xx) after every retry."""

    status = "unreachable"


class DownloadTimeoutError(NetworkError, TimeoutError):
    """The host stopped sending data for longer than the timeout, after every retry."""

    status = "timeout"


class FormatUnavailableError(SourceUnavailableError, LookupError):
    """The host offers no format of the source that the release can use (resolution, frame
    rate or projection), or the one it offers does not cover the clips' times."""

    status = "format-unavailable"


class CorruptSourceError(SourceError, OSError):
    """A fetched source file cannot be decoded (truncated, not a video, broken stream)."""

    status = "corrupt"


class DiskFullError(SourceError, OSError):
    """Not enough free disk space for a download or a render; the message says how much is
    needed and where (free space, or ``--cache-dir`` on another disk)."""

    status = "disk-full"


class SourceMismatchError(SourceError, ValueError):
    """A fetched source video does not match its release metadata (frame fingerprints,
    duration): it is another video, another edit, or offset by more than can be corrected."""

    status = "mismatch"


class ChecksumMismatchError(SourceMismatchError):
    """A fetched file's SHA-256 is not the one the release gives."""

    status = "checksum-mismatch"


class WrongProjectionError(SourceMismatchError):
    """A source is not a 2:1 equirectangular video and is no cubemap layout that can be
    converted (the message names the size found and the layouts accepted)."""

    status = "wrong-projection"


class NotFullSphereError(InvalidInputError):
    """A video (or panorama) is not the whole sphere stored equirectangular: spherical metadata
    names another projection, a stereo layout or a crop, or its frames fail the full-sphere
    test (:mod:`orbit_dataset.media.projection`). ``defects`` holds what was seen, as data; the
    message names it and the fix (convert it, or ``--projection equirectangular`` when it is
    the whole sphere after all)."""

    status = "not-full-sphere"

    def __init__(self, message: str, defects: tuple = ()):
        super().__init__(message)
        self.defects = tuple(defects)


class SourceAvailability(StrEnum):
    """Every availability status a build records for a source: "ok", or why it could not be used
    (each :class:`SourceError` subclass's ``status``). Compares equal to its string value."""

    OK = "ok"
    ERROR = "error"
    UNSUPPORTED = "unsupported"
    NOT_ALLOWED = "not-allowed"
    UNAVAILABLE = "unavailable"
    REMOVED = "removed"
    PRIVATE = "private"
    GEO_BLOCKED = "geo-blocked"
    RATE_LIMITED = "rate-limited"
    UNREACHABLE = "unreachable"
    TIMEOUT = "timeout"
    FORMAT_UNAVAILABLE = "format-unavailable"
    CORRUPT = "corrupt"
    DISK_FULL = "disk-full"
    MISMATCH = "mismatch"
    CHECKSUM_MISMATCH = "checksum-mismatch"
    WRONG_PROJECTION = "wrong-projection"
    MISSING_LOCAL = "missing-local"


#: The values of :class:`SourceAvailability`.
SOURCE_STATUSES = tuple(s.value for s in SourceAvailability)


def source_status(exc: BaseException) -> SourceAvailability:
    """The availability status of a fetch error (``"missing-local"`` for a local file that is absent)."""
    if isinstance(exc, SourceError):
        return SourceAvailability(exc.status)
    if isinstance(exc, FileNotFoundError):
        return SourceAvailability.MISSING_LOCAL
    return SourceAvailability.ERROR


class ClipVerificationError(OrbitError, ValueError):
    """A rendered clip does not match its release (frame count, timestamps or
    frame fingerprints); the message names the clip and the first bad frame."""


class BuildLockedError(OrbitError, RuntimeError):
    """Another ``orbit build`` holds the lock of the dataset folder; the message
    names the folder and the process holding it."""


class BuildError(OrbitError, RuntimeError):
    """A build finished with clips that could not be rendered or verified; the
    message lists them with their causes."""


class NotABuildError(OrbitFileNotFoundError):
    """A folder is not an ORBIT dataset folder built by ``orbit build`` (no
    ``.orbit/manifest.json``), or does not hold the release or clip asked for."""


class DamagedClipError(NotABuildError):
    """Built clips whose videos changed since their build (another size or other bytes than the
    build verified): ``clip_ids`` names them; ``orbit build`` renders them again."""

    def __init__(self, message: str, *, clip_ids=()):
        super().__init__(message)
        self.clip_ids = tuple(clip_ids)


class ReleaseError(OrbitError, ValueError):
    """A release (the metadata the package distributes instead of videos) is invalid.

    Every validation rule has its own subclass. Attributes say where the problem is:
    ``where`` (e.g. ``"clip 'mini-003'"``), ``field`` (the field or column), ``value``
    (the offending value, shortened) and ``fix`` (what to do); the message names all four.
    """

    def __init__(self, message: str, *, where: str | None = None, field: str | None = None,
                 value: object = None, fix: str | None = None):
        super().__init__(message)
        self.where, self.field, self.value, self.fix = where, field, value, fix


class ReleaseNotFoundError(ReleaseError, FileNotFoundError):
    """No release of that name is embedded in the package and no release folder exists at that path."""


class ReleaseFormatError(ReleaseError):
    """A release file is missing, unreadable, or lacks a column / key, or has one of the wrong type."""


class SchemaVersionError(ReleaseError):
    """The release was written with a schema version this installation does not read."""


class UnsafeIdError(ReleaseError):
    """A release, source or clip id (or a split name) is not safe as a file name."""


class DuplicateIdError(ReleaseError):
    """Two sources or two clips share an id."""


class NonFiniteValueError(ReleaseError):
    """A number of the release (time, pose, frame rate, scale) is NaN or infinite."""


class NotOrthonormalError(ReleaseError):
    """A ground-truth pose's rotation block is not a proper rotation, or its last row is not (0, 0, 0, 1)."""


class TimestampError(ReleaseError):
    """Timestamps are not strictly increasing, lie outside the source, or disagree with the clip's start/end."""


class FrameCountError(ReleaseError):
    """A clip's per-frame fields (times, poses, fingerprints, rotation spec) disagree on the number of frames."""


class UnknownTagError(ReleaseError):
    """A challenge tag is not in the release's tag vocabulary (or the vocabulary itself is malformed)."""


class UnknownSourceError(ReleaseError):
    """A clip names a source id that the release does not define."""


class SourceURLError(ReleaseError):
    """A source URL has an unsupported scheme or is malformed."""


class FingerprintFormatError(ReleaseError):
    """A frame fingerprint is not 16 hex digits, or a source's fingerprints and fingerprint times differ in number."""


class RotationSpecError(ReleaseError):
    """A clip's rotation spec cannot be read, names an unsupported sampler version, or disagrees with the
    clip's other columns (mode, noise, HFOV, format, fps, trajectory hash format)."""


class FieldValueError(ReleaseError):
    """A field has a value outside its allowed set or range (projection, size, fps, duration, scale, split)."""


class ReleaseIntegrityError(ReleaseError):
    """The release's content no longer matches the content fingerprint recorded in its release.json."""


class ReleaseLookupError(OrbitError, LookupError):
    """A clip id (or source id) asked for is not in the release."""


class ReleaseExistsError(OrbitError, FileExistsError):
    """The output folder of a release already exists (pass overwrite=True to replace it)."""


class UnscaledGroundTruthError(InvalidInputError):
    """A recipe's source has ground truth at SfM scale (``scale_method: "none"``): no metric scale was
    found; author it anyway with ``accept_unscaled=True`` (``--accept-unscaled``), which records it."""


class NotPublishableError(ReleaseError):
    """A folder cannot be published as a release: it is not a valid release, or it holds files
    other than the release's own (videos, renders): only metadata is ever uploaded."""


class PublishError(OrbitError, RuntimeError):
    """Publishing a release to the Hugging Face Hub failed (the message keeps the Hub's answer)."""


class HubAuthError(PublishError, PermissionError):
    """The Hub refused the credentials: no token, an invalid one, or one without write access
    to the repo (HTTP 401/403); the message says how to log in."""


class AnnotationRefusedError(OrbitError, ValueError):
    """``orbit annotate`` refuses a video it cannot give trustworthy ground truth; ``reason`` is one of
    ``static``, ``cut``, ``too_short``, ``too_dark`` and the message says what was measured and what to do."""

    reason = "refused"


class StaticCameraError(AnnotationRefusedError):
    """The camera does not move (no baseline: SfM cannot triangulate a trajectory)."""

    reason = "static"


class ShotCutError(AnnotationRefusedError):
    """The video is a concatenation of shots (a cut between two frames); annotate each shot on its own."""

    reason = "cut"


class VideoTooShortError(AnnotationRefusedError):
    """Too few frames (or keyframes) in the requested range to reconstruct a trajectory."""

    reason = "too_short"


class VideoTooDarkError(AnnotationRefusedError):
    """The frames are too dark for features to be found."""

    reason = "too_dark"
