"""What a build did with each clip and source: an enum status and a structured cause, never a message to parse.

:class:`ClipStatus` is the one thing summaries, ``orbit status`` and the CLI's advice look at;
:class:`Cause` says why (the stage, the exception's type and message, a worker's exit code or
signal, the source's availability status and its provider). The human text of a cause is
derived from those fields (:meth:`Cause.describe`). :func:`outcome_to_json` /
:func:`outcome_from_json` carry a :class:`GroupOutcome` across the worker boundary.
"""

from __future__ import annotations

import dataclasses
import errno
import signal as _signal
from dataclasses import dataclass, field
from enum import StrEnum

from orbit_builder.render.clip_check import ClipCheck
from orbit_dataset.errors import DiskFullError, OrbitError, SourceAvailability, source_status


class ClipStatus(StrEnum):
    """What happened to one selected clip."""

    RENDERED = "rendered"  # built by this run and verified
    FRAMES = "frames"  # built before; this run added its image folder
    SKIPPED = "skipped"  # complete and verified before: nothing done
    MISSING_SOURCE = "missing-source"  # its source could not be fetched (removed, private, unreachable, ...)
    TIMED_OUT = "timed-out"  # fetching its source timed out after every retry
    SOURCE_REFUSED = "source-refused"  # its source was fetched but is not the release's video (or is damaged)
    REFUSED = "refused"  # rendered, but the video failed its verification (moved to .orbit/rejected)
    FAILED = "failed"  # an error while rendering (a full disk, an unexpected exception)
    CRASHED = "crashed"  # the worker process rendering its source died (a signal, an exit without a result)

    @property
    def ok(self) -> bool:
        return self in (ClipStatus.RENDERED, ClipStatus.FRAMES, ClipStatus.SKIPPED)

    @property
    def missing(self) -> bool:
        """The clip is missing because of its source (a rerun alone does not bring it)."""
        return self in (ClipStatus.MISSING_SOURCE, ClipStatus.TIMED_OUT, ClipStatus.SOURCE_REFUSED)


#: What to tell a user about clips of each failing status (``{dir}``: the dataset folder).
ADVICE = {
    ClipStatus.MISSING_SOURCE: "their source could not be fetched (`orbit status {dir}` says why); a file you have "
                               "can be given with --source-dir",
    ClipStatus.TIMED_OUT: "fetching their source timed out; re-run later, or give a file you have with --source-dir",
    ClipStatus.SOURCE_REFUSED: "their source was fetched but is not usable as the release's video (`orbit status "
                               "{dir}` says why)",
    ClipStatus.REFUSED: "their rendered video failed its verification (kept in .orbit/rejected); re-run to retry "
                        "them, and report it if it fails again",
    ClipStatus.FAILED: "an error stopped their render; re-run to retry them",
    ClipStatus.CRASHED: "the worker process rendering their source crashed; re-run to retry them (what finished "
                        "is kept)",
}

#: Source availability statuses of a source that could not be fetched (a file the user has can stand in).
_A = SourceAvailability
FETCH_FAILURES = (_A.REMOVED, _A.PRIVATE, _A.GEO_BLOCKED, _A.RATE_LIMITED, _A.UNREACHABLE, _A.UNAVAILABLE,
                  _A.FORMAT_UNAVAILABLE, _A.UNSUPPORTED, _A.NOT_ALLOWED, _A.MISSING_LOCAL)


def status_of_source(availability: SourceAvailability) -> ClipStatus:
    """The status of a clip whose source ended with availability status ``availability``."""
    if availability == _A.TIMEOUT:
        return ClipStatus.TIMED_OUT
    if availability in FETCH_FAILURES:
        return ClipStatus.MISSING_SOURCE
    if availability in (_A.DISK_FULL, _A.ERROR):
        return ClipStatus.FAILED
    return ClipStatus.SOURCE_REFUSED


#: How a stage reads in a sentence about a worker that died in it.
_WHEN = {"worker": "before it reported any progress", "fetch": "while fetching its source",
         "render": "while rendering", "verify": "while verifying its clips"}


@dataclass(frozen=True)
class Cause:
    """Why a clip or source did not succeed.

    Attributes:
        stage: ``"fetch"``, ``"render"``, ``"verify"``, ``"frames"`` (image folder) or ``"worker"``
            (the worker process itself).
        error_type: the exception's class name (None for a worker that died).
        message: the exception's message (or the worker's last stderr line).
        exit_code: a dead worker's exit status (negative: killed by a signal).
        signal: the signal's name (``"SIGSEGV"``) when a signal killed it.
        source_status: the source's availability (:class:`orbit_dataset.errors.SourceAvailability`).
        provider: the provider that fetched (or failed to fetch) the source.
        source_id: the source.
    """

    stage: str
    error_type: str | None = None
    message: str | None = None
    exit_code: int | None = None
    signal: str | None = None
    source_status: str | None = None
    provider: str | None = None
    source_id: str | None = None

    def __post_init__(self):
        if self.source_status is not None and not isinstance(self.source_status, SourceAvailability):
            object.__setattr__(self, "source_status", SourceAvailability(self.source_status))  # e.g. from JSON

    @classmethod
    def of(cls, exc: BaseException, stage: str, **kw) -> "Cause":
        return cls(stage, type(exc).__name__, str(exc), **kw)

    @classmethod
    def worker_died(cls, exit_code: int | None, stage: str | None, last_line: str | None, source_id: str) -> "Cause":
        sig = None
        if exit_code is not None and exit_code < 0:
            try:
                sig = _signal.Signals(-exit_code).name
            except ValueError:
                sig = f"signal {-exit_code}"
        return cls(stage or "worker", None, last_line or None, exit_code, sig, source_id=source_id)

    @property
    def crashed(self) -> bool:
        return self.error_type is None and self.exit_code is not None

    def describe(self) -> str:
        """One line saying what happened, from the fields alone."""
        if self.crashed:
            how = (f"was killed by {self.signal} (exit {self.exit_code})" if self.signal else
                   f"exited with status {self.exit_code} without a result")
            when = _WHEN.get(self.stage, f"in stage {self.stage}")
            text = f"the worker process rendering source {self.source_id} {how} {when}"
            return f"{text}: {self.message}" if self.message else text
        head = f"source {self.source_id} [{self.source_status}]" if self.source_status else self.stage
        return f"{head}: {self.message}" if self.message else head


@dataclass
class ClipOutcome:
    """One clip's result; for a success also what the manifest records about its video."""

    clip_id: str
    status: ClipStatus
    cause: Cause | None = None
    seconds: float = 0.0
    check: ClipCheck | None = None
    frames_dir: str | None = None
    video_size: int = 0
    video_mtime_ns: int = 0
    video_sha256: str = ""

    @property
    def error(self) -> str | None:
        return None if self.cause is None else self.cause.describe()


@dataclass
class GroupOutcome:
    """A source group's result; ``source`` is its availability record (``status``, ``error``,
    ``provider``, and what the check found: projection, size, fps, time offset, warnings), empty
    when this run learnt nothing about the source (a worker that died)."""

    source_id: str
    outcomes: list[ClipOutcome] = field(default_factory=list)
    source_frames: int = 0  # source frames matched to clips
    clip_frames: int = 0
    source: dict = field(default_factory=dict)
    decoded_frames: int = 0  # source frames the decoder produced (matched + decoded to reach them)
    notes: list[str] = field(default_factory=list)  # things done on the way worth a line (a cache entry healed)

    def fail(self, clip_ids, status: ClipStatus, cause: Cause) -> None:
        """Record every clip of ``clip_ids`` with ``status`` and ``cause``."""
        self.outcomes.extend(ClipOutcome(c, status, cause) for c in clip_ids)


def crashed_group(task, cause: Cause) -> GroupOutcome:
    """The outcome of a group whose worker died: every clip of it crashed with ``cause``; the
    source's availability is not touched (nothing says it is unusable). Clip videos that were
    complete stay on disk, unrecorded: the next build re-renders and verifies them."""
    out = GroupOutcome(task.source_id)
    out.fail(task.todo + task.frames_only, ClipStatus.CRASHED, cause)
    return out


def as_orbit_error(exc: BaseException) -> OrbitError:
    """``exc`` as an :class:`OrbitError`, message kept; a full disk anywhere in its cause chain
    (e.g. an encoder's write while converting a cubemap) as :class:`DiskFullError`."""
    if isinstance(exc, DiskFullError):
        return exc
    cause = exc
    while cause is not None:
        if isinstance(cause, OSError) and cause.errno in (errno.ENOSPC, errno.EDQUOT, errno.EFBIG):
            return DiskFullError(f"{exc}: the disk is full; free space (or use --cache-dir / --out on another "
                                 "disk) and re-run: what is built is kept")
        cause = cause.__cause__ or cause.__context__
    if isinstance(exc, OrbitError):
        return exc
    return OrbitError(f"{type(exc).__name__}: {exc} (unexpected; please report it)")


def failure_of(exc: BaseException, stage: str, source_id: str) -> tuple[ClipStatus, Cause]:
    """The status and cause of clips stopped by ``exc`` at ``stage`` (a full disk reads as such)."""
    mapped = as_orbit_error(exc)
    status = ClipStatus.FAILED
    if stage == "fetch":
        status = status_of_source(source_status(mapped))
    return status, Cause(stage, type(exc).__name__, str(mapped), source_status=source_status(mapped)
                         if stage == "fetch" or isinstance(mapped, DiskFullError) else None, source_id=source_id)


def outcome_to_json(group: GroupOutcome) -> dict:
    return dataclasses.asdict(group)


def outcome_from_json(data: dict) -> GroupOutcome:
    outcomes = []
    for o in data["outcomes"]:
        o = dict(o)
        o["status"] = ClipStatus(o["status"])
        o["check"] = ClipCheck(**o["check"]) if o.get("check") else None
        o["cause"] = Cause(**o["cause"]) if o.get("cause") else None
        outcomes.append(ClipOutcome(**o))
    return GroupOutcome(data["source_id"], outcomes, data["source_frames"], data["clip_frames"], data.get("source", {}),
                        data.get("decoded_frames", 0), list(data.get("notes", [])))
