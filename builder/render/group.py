"""Render the clips of one source: fetch it, one decode pass, verify each new clip.

:func:`render_group` is self-contained so that :func:`orbit_builder.assemble.build` can run
several sources at once in worker processes (:mod:`orbit_builder.render.transport`), as Ray
tasks, or in its own process; it touches only the files of its own clips and returns what the
parent records in the manifest (the parent is the only writer of the manifest, rows and card).
Every clip ends with a :class:`~orbit_builder.render.outcome.ClipStatus` and, when it did not
succeed, a :class:`~orbit_builder.render.outcome.Cause`.
"""

from __future__ import annotations

import os
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from orbit_builder.progress import BuildEvent
from orbit_builder.render.clip_check import ClipCheck, check_clip_video
from orbit_builder.render.outcome import (
    FETCH_FAILURES,
    Cause,
    ClipOutcome,
    ClipStatus,
    GroupOutcome,
    failure_of,
)
from orbit_builder.render.pipeline import ClipJob, render_source
from orbit_builder.sources.cache import discard_source
from orbit_builder.sources.fetch import FetchRequest, acquire_source, provider_for, source_dir_candidates
from orbit_builder.sources.options import FetchOptions
from orbit_dataset.canonical import sha256_file
from orbit_dataset.dataset.layout import FRAMES_DIR, STATE_DIR, VIDEO_DIR
from orbit_dataset.dataset.render_keys import RenderSettings
from orbit_dataset.errors import OrbitError


def video_rel(config: str, clip_id: str) -> str:
    """Path of a clip's video relative to the dataset folder."""
    return f"{VIDEO_DIR}/{config}/{clip_id}.mp4"


def frames_rel(config: str, clip_id: str) -> str:
    """Path of a clip's image folder relative to the dataset folder."""
    return f"{FRAMES_DIR}/{config}/{clip_id}"


@dataclass
class GroupTask:
    """The clips of one source to render (``todo``) or to give an image folder (``frames_only``)."""

    root: str
    source_id: str
    todo: list[str]
    frames_only: list[str]
    want_frames: bool
    settings: RenderSettings
    cache_dir: str
    local_dir: str | None
    decoder_threads: int = 0
    fetch: FetchOptions = field(default_factory=FetchOptions)
    release_dir: str | None = None  # for file:// paths relative to the release folder


def render_group(release, task: GroupTask, emit: Callable[[BuildEvent], None]) -> GroupOutcome:
    """Fetch ``task.source_id``, render ``task.todo`` in one decode pass, verify them (and the
    ``frames_only`` clips' videos), and return every clip's :class:`ClipOutcome`."""
    return _GroupRun(release, task, emit).run()


class _GroupRun:
    """One call of :func:`render_group`: the task, where it writes, and the outcome it builds."""

    def __init__(self, release, task: GroupTask, emit):
        self.release, self.task, self.emit = release, task, emit
        self.root, self.config, self.sid = Path(task.root), release.name, task.source_id
        self.source = release.sources[task.source_id]
        self.out = GroupOutcome(task.source_id)
        self.t0 = time.perf_counter()

    def run(self) -> GroupOutcome:
        todo = [self.release.clip(c) for c in self.task.todo]
        frames_only = [self.release.clip(c) for c in self.task.frames_only]
        if todo:  # else only image folders of clips already built: their videos suffice
            fetched = self._fetch(todo)
            if fetched is not None:
                try:
                    with fetched:  # the shared lease: no other build deletes the download while this one renders
                        self._verify_all(self._render(fetched, todo), ClipStatus.RENDERED)
                finally:
                    if fetched.downloaded and not self.task.fetch.keep_sources:
                        self.out.source["deleted"] = discard_source(fetched)  # a rerun fetches it again if needed
        self._verify_all(frames_only, ClipStatus.FRAMES)
        return self.out

    # ------------------------------------------------------------------ fetch

    def _fetch(self, todo):
        """The fetched source, or None with every clip of ``todo`` recorded as not built."""
        sid, emit = self.sid, self.emit
        emit(BuildEvent("fetch", source_id=sid))
        needed = (min(float(c.source_times[0]) for c in todo), max(float(c.source_times[-1]) for c in todo))
        try:
            fetched = acquire_source(self.source, Path(self.task.cache_dir), FetchRequest(
                local_dir=self.task.local_dir, options=self.task.fetch, needed_from_s=needed[0],
                needed_until_s=needed[1], release_dir=self.task.release_dir, hold=True, notify=self._note,
                progress=lambda done, total: emit(BuildEvent("download", source_id=sid, done=int(done), total=total)),
                render_progress=lambda d, n: emit(BuildEvent("synthesize", source_id=sid, done=int(d), total=int(n)))))
        except Exception as exc:  # noqa: BLE001 - one source's failure (even a downloader's bug) must not end the build
            status, cause = failure_of(exc, "fetch", sid)
            message = cause.message
            if cause.source_status in FETCH_FAILURES:
                message += f" (a file you have can stand in, in --source-dir under {_source_dir_names(self.source)})"
            provider = _provider_or_none(self.source)
            cause = Cause(cause.stage, cause.error_type, message, source_status=cause.source_status,
                          provider=provider, source_id=sid)
            self.out.source = {"status": cause.source_status, "error": message, "provider": provider}
            emit(BuildEvent("unavailable", source_id=sid, status=cause.source_status, message=message))
            self.out.fail([c.id for c in todo], status, cause)
            for clip in todo:
                emit(BuildEvent("clip", clip_id=clip.id, status=status))
            return None
        self.out.source = fetched.record()
        return fetched

    def _note(self, text: str) -> None:
        self.out.notes.append(text)
        self.emit(BuildEvent("note", source_id=self.sid, message=text))

    # ------------------------------------------------------------------ render

    def _render(self, fetched, todo) -> list:
        """Render ``todo`` from the fetched source in one decode pass (times shifted by the
        detected offset); returns the clips whose video was written (the others are recorded)."""
        jobs, clips = [], []
        for clip in todo:
            try:
                jobs.append(ClipJob.with_settings(
                    self.root / video_rel(self.config, clip.id), clip.K, clip.width, clip.height,
                    clip.source_times + fetched.time_offset_s, clip.rig_from_view(), fps=clip.fps,
                    settings=self.task.settings))
                clips.append(clip)
            except OrbitError as exc:
                self.out.fail([clip.id], ClipStatus.FAILED, Cause.of(exc, "render", source_id=self.sid))
        if not jobs:
            return []
        self.emit(BuildEvent("source", source_id=self.sid,
                             total=len(np.unique(np.concatenate([j.source_times for j in jobs])))))
        decoded = [0]

        def on_frame(_written):
            decoded[0] += 1
            self.emit(BuildEvent("frames", source_id=self.sid, done=decoded[0]))

        try:
            stats = render_source(fetched.path, jobs, decoder_threads=self.task.decoder_threads, on_frame=on_frame)
        except Exception as exc:  # noqa: BLE001 - e.g. a full disk or an OpenCV error: this source's clips only
            status, cause = failure_of(exc, "render", self.sid)
            self.out.fail([c.id for c in clips], status, cause)
            for clip in clips:
                self.emit(BuildEvent("clip", clip_id=clip.id, status=status))
            return []
        finally:
            self.emit(BuildEvent("source_done", source_id=self.sid))
        self.out.source_frames, self.out.clip_frames = stats.source_frames, stats.clip_frames
        self.out.decoded_frames = stats.decoded_frames
        return clips

    # ------------------------------------------------------------------ verify

    def _verify_all(self, clips, status: ClipStatus) -> None:
        for clip in clips:
            self.out.outcomes.append(self._verify(clip, status))
            self.emit(BuildEvent("clip", clip_id=clip.id, status=self.out.outcomes[-1].status))

    def _verify(self, clip, status: ClipStatus) -> ClipOutcome:
        """Decode-verify one clip's video (and write its image folder when frames are wanted)."""
        video = self.root / video_rel(self.config, clip.id)
        stage = "verify" if status == ClipStatus.RENDERED else "frames"
        try:
            check, rel = _check_and_publish(self.root, self.config, clip, video, self.task.want_frames)
        except Exception as exc:  # noqa: BLE001 - an unreadable video or a full disk: this clip only
            failed, cause = failure_of(exc, stage, self.sid)
            return ClipOutcome(clip.id, failed, cause)
        if not check.ok:
            if status == ClipStatus.RENDERED:  # a frames-only clip's video was verified before: it stays
                _reject(self.root, self.config, video)
            return ClipOutcome(clip.id, ClipStatus.REFUSED, Cause(stage, "ClipVerificationError",
                                                                  f"clip {clip.id}: {check.problem}",
                                                                  source_id=self.sid))
        st = video.stat()
        return ClipOutcome(clip.id, status, seconds=time.perf_counter() - self.t0, check=check, frames_dir=rel,
                           video_size=st.st_size, video_mtime_ns=st.st_mtime_ns, video_sha256=sha256_file(video))


def _check_and_publish(root: Path, config: str, clip, video: Path, want_frames: bool) -> tuple[ClipCheck, str | None]:
    """Decode-verify ``video``; with frames wanted, write its image folder atomically."""
    if not want_frames:
        return check_clip_video(video, clip), None
    rel = frames_rel(config, clip.id)
    final = root / rel
    tmp = final.with_name(f".{final.name}.{os.getpid()}.partial")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    try:
        check = check_clip_video(video, clip, frames_dir=tmp)
        if check.ok:
            shutil.rmtree(final, ignore_errors=True)
            os.replace(tmp, final)
            return check, rel
        return check, None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _reject(root: Path, config: str, video: Path) -> None:
    dest = root / STATE_DIR / "rejected" / config / video.name
    dest.parent.mkdir(parents=True, exist_ok=True)
    if video.exists():
        os.replace(video, dest)


def _source_dir_names(source) -> str:
    """How a file in --source-dir may be named for ``source`` (any name when the release records its SHA-256:
    it is then found by its content)."""

    if getattr(source, "sha256", None):
        return f"any name: it is found by its SHA-256 {source.sha256[:12]}..."
    names = source_dir_candidates(source)
    other = [n for n in names if not n.startswith(f"{source.id}.")]
    return f"{source.id}.mp4" + (f" or {other[0]}" if other else "")


def _provider_or_none(source) -> str | None:
    try:
        return provider_for(source)
    except OrbitError:
        return None
