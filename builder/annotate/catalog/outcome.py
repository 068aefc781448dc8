"""What ``orbit annotate --catalog`` did with each chunk and video: an enum status and a structured
cause, never a message to parse (as :mod:`orbit_builder.render.outcome` does for a build).

:class:`ChunkStatus` is what the catalogue, the summary and the exit status look at;
:class:`ChunkCause` says why a chunk is not done: the stage, the exception's type and message, the
refusal's kind (:attr:`orbit_dataset.errors.AnnotationRefusedError.reason`: ``static``, ``cut``,
``too_short``, ``too_dark``; ``not-full-sphere``), a source's availability status
(:class:`~orbit_dataset.errors.SourceAvailability`), a dead worker's exit code and signal.
"""

from __future__ import annotations

import signal as _signal
from dataclasses import asdict, dataclass
from enum import StrEnum

from orbit_dataset.errors import AnnotationRefusedError, NotFullSphereError, SourceError, source_status


class ChunkStatus(StrEnum):
    """What happened to one chunk."""

    PENDING = "pending"  # planned, not finished (yet: the run is going on, or was stopped)
    DONE = "done"  # annotated by this run
    SKIPPED = "skipped"  # annotated by an earlier run with the same options: kept
    REFUSED = "refused"  # annotate refused it (static camera, a cut, too short, too dark, not the whole sphere)
    FAILED = "failed"  # an error stopped it (nothing reconstructed, an unexpected error)
    CRASHED = "crashed"  # the worker process died (killed, out of memory) and its retries were spent
    UNFETCHABLE = "unfetchable"  # its video could not be fetched, or is not the file its checksum names

    @property
    def ok(self) -> bool:
        return self in (ChunkStatus.DONE, ChunkStatus.SKIPPED)

    @property
    def final(self) -> bool:
        """A verdict a rerun keeps (without ``--force``): done, or refused for what the video is."""
        return self in (ChunkStatus.DONE, ChunkStatus.SKIPPED, ChunkStatus.REFUSED)


class VideoStatus(StrEnum):
    """A video's status, from its chunks'."""

    DONE = "done"  # every chunk done
    PARTIAL = "partial"  # some chunks done, others not
    REFUSED = "refused"  # every chunk refused
    FAILED = "failed"  # no chunk done (failed, crashed, or refused and failed)
    UNFETCHABLE = "unfetchable"  # the video could not be fetched (or its checksum is not the catalogue's)
    EMPTY = "empty"  # its range holds no frame


def video_status(chunks: list[ChunkStatus]) -> VideoStatus:
    if not chunks:
        return VideoStatus.EMPTY
    if all(s.ok for s in chunks):
        return VideoStatus.DONE
    if any(s.ok for s in chunks):
        return VideoStatus.PARTIAL
    if all(s == ChunkStatus.UNFETCHABLE for s in chunks):
        return VideoStatus.UNFETCHABLE
    if all(s == ChunkStatus.REFUSED for s in chunks):
        return VideoStatus.REFUSED
    return VideoStatus.FAILED


@dataclass(frozen=True)
class ChunkCause:
    """Why a chunk (or a video) is not done.

    Attributes:
        stage: ``"fetch"`` (fetching or checking the video), ``"annotate"`` or ``"worker"`` (the
            worker process itself).
        error_type: the exception's class name (None for a worker that died).
        message: the exception's message.
        refusal: the refusal's kind (``static``, ``cut``, ``too_short``, ``too_dark``, ``not-full-sphere``).
        source_status: the video's availability (``removed``, ``checksum-mismatch``, ...).
        exit_code, signal: a dead worker's exit status (negative: a signal) and the signal's name.
    """

    stage: str
    error_type: str | None = None
    message: str | None = None
    refusal: str | None = None
    source_status: str | None = None
    exit_code: int | None = None
    signal: str | None = None

    def describe(self) -> str:
        """One line, from the fields alone."""
        if self.error_type is None and (self.exit_code is not None or self.signal):
            how = f"killed by {self.signal}" if self.signal else f"exited with status {self.exit_code}"
            text = f"the worker process annotating it was {how}"
            return f"{text}: {self.message}" if self.message else text
        head = (f"refused ({self.refusal})" if self.refusal else
                f"{self.stage} [{self.source_status}]" if self.source_status else self.stage)
        return f"{head}: {self.message}" if self.message else head

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict | None) -> "ChunkCause | None":
        return None if not data else cls(**data)

    @classmethod
    def worker_died(cls, exit_code: int | None, message: str | None = None) -> "ChunkCause":
        sig = None
        if exit_code is not None and exit_code < 0:
            try:
                sig = _signal.Signals(-exit_code).name
            except ValueError:
                sig = f"signal {-exit_code}"
        return cls("worker", None, message, exit_code=exit_code, signal=sig)


def failure_of(exc: BaseException, stage: str) -> tuple[ChunkStatus, ChunkCause]:
    """The status and cause of a chunk (or video) stopped by ``exc`` at ``stage`` (by its type)."""
    kind = type(exc).__name__
    if isinstance(exc, AnnotationRefusedError):
        return ChunkStatus.REFUSED, ChunkCause(stage, kind, str(exc), refusal=exc.reason)
    if isinstance(exc, NotFullSphereError):
        return ChunkStatus.REFUSED, ChunkCause(stage, kind, str(exc), refusal=NotFullSphereError.status)
    if stage == "fetch" or isinstance(exc, SourceError):
        return ChunkStatus.UNFETCHABLE, ChunkCause("fetch", kind, str(exc), source_status=str(source_status(exc)))
    return ChunkStatus.FAILED, ChunkCause(stage, kind, str(exc))


#: What to tell a user about chunks of each status that is not done.
ADVICE = {
    ChunkStatus.REFUSED: "annotate refused them for what the video is (the cause says what was measured); pick "
                         "another range of the video (start/end) or drop it",
    ChunkStatus.FAILED: "an error stopped them (the cause says which); re-run to retry them, or change the options",
    ChunkStatus.CRASHED: "their worker process died (killed, out of memory); re-run to redo them (what is done "
                         "is kept)",
    ChunkStatus.UNFETCHABLE: "their video could not be fetched or is not the file its sha256 names; fix the row "
                             "and re-run",
}
