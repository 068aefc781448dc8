"""What a build did: one :class:`ClipResult` per selected clip (a status and a cause), and the
:class:`BuildReport` that sums them up. Summaries and advice are derived from the statuses alone."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from orbit_builder.render.outcome import Cause, ClipStatus
from orbit_dataset.dataset.layout import SourceRecord
from orbit_dataset.errors import BuildError


@dataclass
class ClipResult:
    """What the build did with one selected clip: its :class:`ClipStatus` and, when it did not
    succeed, its :class:`Cause`."""

    clip_id: str
    status: ClipStatus
    cause: Cause | None = None
    seconds: float = 0.0
    match_fraction: float | None = None
    source_id: str | None = None

    @property
    def error(self) -> str | None:
        return None if self.cause is None else self.cause.describe()


@dataclass
class BuildReport:
    """Summary of :func:`build`. ``render_fingerprint`` is the config's (in the card);
    ``sources`` holds the availability record of each source this build fetched (status
    "ok" or why not, see :data:`orbit_dataset.errors.SOURCE_STATUSES`); ``origin`` says where
    the release came from (``{"ref", "commit", "pinned"}`` for ``hf://``); ``notes``: things the
    build did on the way that are worth a line (a damaged cache entry fetched again)."""

    out: Path
    config: str
    results: list[ClipResult] = field(default_factory=list)
    render_fingerprint: str = ""
    source_frames: int = 0  # source frames matched to clips
    clip_frames: int = 0
    decoded_frames: int = 0  # source frames actually decoded (matched + decoded only to reach them)
    seconds: float = 0.0
    rows: int = 0
    sources: dict = field(default_factory=dict)
    origin: dict | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def unavailable(self) -> dict:
        """Source id -> record, for the sources that could not be used."""
        return {k: v for k, v in self.sources.items() if v.get("status") != "ok"}

    def with_status(self, status: ClipStatus) -> list[ClipResult]:
        return [r for r in self.results if r.status == status]

    @property
    def missing(self) -> list[ClipResult]:
        """The clips not built because of their source (a rerun fixes them only if the source
        comes back or is provided with ``--source-dir``)."""
        return [r for r in self.results if r.status.missing]

    @property
    def rendered(self) -> list[ClipResult]:
        return self.with_status(ClipStatus.RENDERED)

    @property
    def skipped(self) -> list[ClipResult]:
        return self.with_status(ClipStatus.SKIPPED)

    @property
    def failed(self) -> list[ClipResult]:
        """Every clip that is not built (missing, refused, failed or crashed)."""
        return [r for r in self.results if not r.status.ok]

    @property
    def ok(self) -> bool:
        return not self.failed

    def counts(self) -> dict[ClipStatus, int]:
        """Clips per status that did not succeed, in :class:`ClipStatus` order."""
        return {s: n for s in ClipStatus if not s.ok and (n := len(self.with_status(s)))}

    def summary(self) -> str:
        bad = ", ".join(f"{n} {s}" for s, n in self.counts().items()) or "0 failed"
        lines = [f"{self.config} -> {self.out}: {len(self.rendered)} rendered, {len(self.skipped)} already built, "
                 f"{len(self.with_status(ClipStatus.FRAMES))} image folders added, {bad}; {self.rows} rows; "
                 f"{self.source_frames} source frames matched ({self.decoded_frames} decoded), "
                 f"{self.clip_frames} clip frames written in "
                 f"{self.seconds:.1f} s; render fingerprint {self.render_fingerprint[:16]}"]
        lines += [f"  note: {n}" for n in self.notes]
        if self.unavailable:
            lines.append(f"  {len(self.unavailable)} of {len(self.sources)} sources could not be used (their clips "
                         "are missing):")
            lines += [f"    {sid}: {rec['status']}: {_first_line(rec.get('error'))}"
                      for sid, rec in sorted(self.unavailable.items())]
        lines += [f"  {str(r.status).upper()} {r.clip_id}: {r.error}" for r in self.failed if not r.status.missing]
        return "\n".join(lines)

    def add_group(self, group, source: SourceRecord | None) -> None:
        """Count a finished source group in the report (``source``: its recorded availability)."""
        if source is not None and group.source:
            self.sources[group.source_id] = source.to_json()
        self.source_frames += group.source_frames
        self.decoded_frames += group.decoded_frames
        self.clip_frames += group.clip_frames
        self.notes += group.notes
        self.results += [ClipResult(o.clip_id, o.status, o.cause, o.seconds,
                                    o.check.match_fraction if o.check else None, group.source_id)
                         for o in group.outcomes]

    def raise_for_failures(self) -> None:
        if self.failed:
            raise BuildError(self.summary())


def _first_line(text) -> str:
    text = str(text or "")
    return text.splitlines()[0] if text else ""
