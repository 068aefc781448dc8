"""Render the clips of one source: fetch it, one decode pass, verify each new clip (runs in a worker).

:func:`render_group` is self-contained so that :func:`orbit_builder.assemble.build` can run
several sources at once in worker processes (``workers > 1``) or in its own process;
it touches only the files of its own clips and returns what the parent records in the
manifest (the parent is the only writer of the manifest, rows and card).
"""

from __future__ import annotations

import ctypes
import dataclasses
import errno
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from orbit_builder.progress import BuildEvent
from orbit_builder.render.clip_check import ClipCheck, check_clip_video
from orbit_builder.render.pipeline import ClipJob, render_source
from orbit_builder.sources.cache import discard_source
from orbit_builder.sources.fetch import acquire_source, provider_for, source_dir_candidates
from orbit_builder.sources.options import FetchOptions, options_from_dict, options_to_dict
from orbit_dataset.canonical import sha256_file
from orbit_dataset.dataset.layout import FRAMES_DIR, STATE_DIR, VIDEO_DIR
from orbit_dataset.dataset.render_keys import RenderSettings
from orbit_dataset.errors import ClipVerificationError, DiskFullError, OrbitError, source_status
from orbit_dataset.release.io import load_release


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


def task_to_json(task: GroupTask) -> dict:
    """``task`` as JSON-able data (the process boundary: the one place options become dicts)."""
    return {**dataclasses.asdict(task), "settings": options_to_dict(task.settings),
            "fetch": options_to_dict(task.fetch)}


def task_from_json(data: dict) -> GroupTask:
    """The inverse of :func:`task_to_json` (options validated again as they are built)."""
    return GroupTask(**{**data, "settings": options_from_dict(RenderSettings, data["settings"]),
                        "fetch": options_from_dict(FetchOptions, data["fetch"])})


@dataclass
class ClipOutcome:
    """One clip's result; for a success also what the manifest records about its video."""

    clip_id: str
    status: str  # "rendered", "frames" or "failed"
    error: str | None = None
    seconds: float = 0.0
    check: ClipCheck | None = None
    frames_dir: str | None = None
    video_size: int = 0
    video_mtime_ns: int = 0
    video_sha256: str = ""


@dataclass
class GroupOutcome:
    """A source group's result; ``source`` is its availability record (``status``, ``error``,
    ``provider``, and what the check found: projection, size, fps, time offset, warnings)."""

    source_id: str
    outcomes: list[ClipOutcome] = field(default_factory=list)
    source_frames: int = 0  # source frames matched to clips
    clip_frames: int = 0
    source: dict = field(default_factory=dict)
    decoded_frames: int = 0  # source frames the decoder produced (matched + decoded to reach them)

    def fail(self, clips, message: str) -> None:
        """Record every clip of ``clips`` as failed with ``message``."""
        self.outcomes.extend(ClipOutcome(c.id, "failed", message) for c in clips)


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


def render_group(release, task: GroupTask, emit: Callable[[BuildEvent], None]) -> GroupOutcome:
    """Fetch ``task.source_id``, render ``task.todo`` in one decode pass, verify them (and the
    ``frames_only`` clips' videos), and return every clip's :class:`ClipOutcome`."""

    t0 = time.perf_counter()
    sid = task.source_id
    out = GroupOutcome(sid)
    todo = [release.clip(c) for c in task.todo]
    frames_only = [release.clip(c) for c in task.frames_only]
    options = task.fetch
    source = release.sources[sid]
    if not todo:  # only image folders of clips already built: their videos suffice, the source is not needed
        _frames_only(release, task, frames_only, out, emit, t0)
        return out
    emit(BuildEvent("fetch", source_id=sid))
    needed = (min(float(c.source_times[0]) for c in todo), max(float(c.source_times[-1]) for c in todo))

    def on_bytes(done, total):
        emit(BuildEvent("download", source_id=sid, done=int(done), total=total))

    def on_rendered(done, total):
        emit(BuildEvent("synthesize", source_id=sid, done=int(done), total=int(total)))

    try:
        fetched = acquire_source(source, Path(task.cache_dir), local_dir=task.local_dir, options=options,
                                 needed_until_s=needed[1], needed_from_s=needed[0], release_dir=task.release_dir,
                                 progress=on_bytes, hold=True, render_progress=on_rendered,
                                 notify=lambda text: emit(BuildEvent("note", source_id=sid, message=text)))
    except Exception as exc:  # noqa: BLE001 - one source's failure (even a downloader's bug) must not end the build
        exc = as_orbit_error(exc)
        status, text = source_status(exc), str(exc)
        if status in _FETCH_FAILURES and "--source-dir" in text:
            text += f" (in that folder as {_source_dir_names(source)})"
        out.source = {"status": status, "error": text, "provider": _provider_or_none(source)}
        emit(BuildEvent("unavailable", source_id=sid, status=status, message=text))
        out.fail(todo, f"source {sid} [{status}]: {text}")
        for clip in todo:
            emit(BuildEvent("clip", clip_id=clip.id, status="missing"))
        if frames_only:  # already built: their image folders come from their own videos
            _frames_only(release, task, frames_only, out, emit, t0)
        return out
    out.source = fetched.record()
    try:
        with fetched:  # the shared lease: no other build deletes the download while this one renders
            _render_and_verify(release, task, fetched, todo, frames_only, out, emit, t0)
    except Exception as exc:  # noqa: BLE001 - e.g. a full disk or an OpenCV error: fail this source's clips only
        exc = as_orbit_error(exc)
        done = {o.clip_id for o in out.outcomes}
        out.fail([c for c in todo if c.id not in done], f"rendering from source {sid}: {exc}")
        rest = [c for c in frames_only if c.id not in done]
        if rest:
            _frames_only(release, task, rest, out, emit, t0)
    if fetched.downloaded and not options.keep_sources:
        out.source["deleted"] = discard_source(fetched)  # bounded disk: a rerun fetches it again if needed
    return out


def _frames_only(release, task: GroupTask, frames_only, out: GroupOutcome, emit, t0) -> None:
    """Image folders for clips whose videos are already built (no source needed); a failure fails
    those clips only."""
    try:
        _render_and_verify(release, task, None, [], frames_only, out, emit, t0)
    except Exception as exc:  # noqa: BLE001 - as in render_group
        done = {o.clip_id for o in out.outcomes}
        out.fail([c for c in frames_only if c.id not in done], f"image folder: {as_orbit_error(exc)}")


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


#: Statuses of a source that could not be fetched (a file the user has can stand in for it).
_FETCH_FAILURES = ("removed", "private", "geo-blocked", "rate-limited", "unreachable", "timeout", "unavailable",
                   "format-unavailable", "unsupported", "not-allowed")


def _source_dir_names(source) -> str:
    """How a file in --source-dir may be named for ``source``."""

    names = source_dir_candidates(source)
    other = [n for n in names if not n.startswith(f"{source.id}.")]
    return f"{source.id}.mp4" + (f" or {other[0]}" if other else "")


def _provider_or_none(source) -> str | None:
    try:
        return provider_for(source)
    except OrbitError:
        return None


def _render_and_verify(release, task: GroupTask, fetched, todo, frames_only, out: GroupOutcome, emit, t0) -> None:
    """Render ``todo`` from the fetched source in one decode pass (times shifted by the detected
    offset), then decode-verify every clip (and the ``frames_only`` clips' videos)."""

    root, config, sid = Path(task.root), release.name, task.source_id
    path, offset = (fetched.path, fetched.time_offset_s) if fetched is not None else (None, 0.0)
    jobs, clips = [], []
    for clip in todo:
        try:
            jobs.append(ClipJob.with_settings(root / video_rel(config, clip.id), clip.K, clip.width, clip.height,
                                              clip.source_times + offset, clip.rig_from_view(), fps=clip.fps,
                                              settings=task.settings))
            clips.append(clip)
        except OrbitError as exc:
            out.fail([clip], str(exc))
    if jobs:
        n_unique = len(np.unique(np.concatenate([j.source_times for j in jobs])))
        emit(BuildEvent("source", source_id=sid, total=n_unique))
        decoded = [0]

        def on_frame(_written):
            decoded[0] += 1
            emit(BuildEvent("frames", source_id=sid, done=decoded[0]))

        try:
            stats = render_source(path, jobs, decoder_threads=task.decoder_threads, on_frame=on_frame)
            out.source_frames, out.clip_frames = stats.source_frames, stats.clip_frames
            out.decoded_frames = stats.decoded_frames
        except OrbitError as exc:
            out.fail(clips, f"rendering from source {sid}: {exc}")
            clips = []  # the frames-only clips below still get their image folders from their videos
        emit(BuildEvent("source_done", source_id=sid))
    for clip, status in [(c, "rendered") for c in clips] + [(c, "frames") for c in frames_only]:
        video = root / video_rel(config, clip.id)
        try:
            check, rel = _check_and_publish(root, config, clip, video, task.want_frames)
            error = check.problem
        except OrbitError as exc:
            check, rel, error = None, None, str(exc)
        if check is not None and check.ok:
            st = video.stat()
            out.outcomes.append(ClipOutcome(clip.id, status, seconds=time.perf_counter() - t0, check=check,
                                            frames_dir=rel, video_size=st.st_size, video_mtime_ns=st.st_mtime_ns,
                                            video_sha256=sha256_file(video)))
        else:
            if status == "rendered":  # a frames-only clip's video was verified before: it stays
                _reject(root, config, video)
            out.outcomes.append(ClipOutcome(clip.id, "failed", str(ClipVerificationError(f"clip {clip.id}: {error}"))))
        emit(BuildEvent("clip", clip_id=clip.id, status=out.outcomes[-1].status))


# --------------------------------------------------------------------------- worker processes
#
# ``python -m orbit_builder.render.group RELEASE_DIR TASK_JSON`` renders one group in its own
# process (``build(workers > 1)``): it prints ``EVENT {json}`` lines while it works and one
# ``RESULT {json}`` line at the end. A plain subprocess, not multiprocessing, so that a
# user's script calling ``build`` needs no ``if __name__ == "__main__"`` guard.


def _die_with_parent() -> None:
    """End this worker when the build process dies (even by ``kill -9``), so that no orphan keeps
    writing into a folder whose lock is gone: Linux ``PR_SET_PDEATHSIG``, plus a watchdog thread."""
    ppid = os.getppid()
    try:
        ctypes.CDLL(None).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
    if os.getppid() != ppid:
        os._exit(1)

    def watch():
        while os.getppid() == ppid:
            time.sleep(0.2)
        os._exit(1)

    threading.Thread(target=watch, name="orbit-parent-watch", daemon=True).start()


def crashed_group(task: GroupTask, exc: BaseException) -> GroupOutcome:
    """The outcome of a group whose worker process died (segfault, OOM kill, ...): every clip of
    it failed with the worker's error, its source recorded as "error" (its clip videos that were
    complete stay on disk, unrecorded: the next build re-renders and verifies them)."""
    out = GroupOutcome(task.source_id)
    msg = f"source {task.source_id}: {exc}"
    out.source = {"status": "error", "error": msg, "provider": None}
    out.outcomes = [ClipOutcome(c, "failed", msg) for c in task.todo + task.frames_only]
    return out


def outcome_to_json(group: GroupOutcome) -> dict:
    return dataclasses.asdict(group)


def outcome_from_json(data: dict) -> GroupOutcome:
    outcomes = []
    for o in data["outcomes"]:
        o = dict(o)
        o["check"] = ClipCheck(**o["check"]) if o["check"] else None
        outcomes.append(ClipOutcome(**o))
    return GroupOutcome(data["source_id"], outcomes, data["source_frames"], data["clip_frames"], data.get("source", {}),
                        data.get("decoded_frames", 0))


#: Worker processes running now (so that an interrupted build can stop them at once), and
#: whether the build is stopping (a worker started after that is stopped at once too).
_CHILDREN: set = set()
_CHILDREN_LOCK = threading.Lock()
_STOPPING = threading.Event()


def stop_workers() -> None:
    """Terminate every running worker process (an interrupted build: Ctrl-C, an error), and any
    that a pool thread starts afterwards; :func:`reset_workers` clears the flag for the next build."""
    with _CHILDREN_LOCK:
        _STOPPING.set()
        procs = list(_CHILDREN)
    for proc in procs:
        if proc.poll() is None:
            proc.terminate()


def reset_workers() -> None:
    """Allow worker processes again (called when a build starts its pool)."""
    _STOPPING.clear()


def run_subprocess(release_dir: Path, task: GroupTask, emit: Callable[[BuildEvent], None]) -> GroupOutcome:
    """Run :func:`render_group` for ``task`` in a child Python process (see above)."""
    cmd = [sys.executable, "-m", "orbit_builder.render.group", str(release_dir), json.dumps(task_to_json(task))]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    with _CHILDREN_LOCK:
        _CHILDREN.add(proc)
        if _STOPPING.is_set():  # started after the build was interrupted
            proc.terminate()
    result = None
    stderr: list[str] = []
    drain = threading.Thread(target=lambda: stderr.extend(proc.stderr), daemon=True)
    drain.start()
    try:
        for line in proc.stdout:
            if line.startswith("EVENT "):
                emit(BuildEvent(**json.loads(line[6:])))
            elif line.startswith("RESULT "):
                result = outcome_from_json(json.loads(line[7:]))
    finally:
        rc = proc.wait()
        drain.join(timeout=5)
        with _CHILDREN_LOCK:
            _CHILDREN.discard(proc)
    if rc != 0 or result is None:
        tail = "".join(stderr)[-2000:]
        raise OrbitError(f"the worker rendering source {task.source_id} failed (exit {rc}):\n{tail}")
    return result


def _main(argv: list[str]) -> int:
    _die_with_parent()

    release = load_release(argv[0])
    task = task_from_json(json.loads(argv[1]))
    lock = threading.Lock()

    def emit(ev: BuildEvent) -> None:
        with lock:
            print("EVENT " + json.dumps(dataclasses.asdict(ev)), flush=True)

    out = render_group(release, task, emit)
    print("RESULT " + json.dumps(outcome_to_json(out)), flush=True)
    return 0


if __name__ == "__main__":  # pragma: no cover - run by run_subprocess
    sys.exit(_main(sys.argv[1:]))
