"""``orbit build``: render the selected clips of a release into a local Hugging Face dataset folder.

1. select clips (challenge / id / split filters apply to metadata: nothing is decoded
   for a clip that is not selected); skip those already complete and verified;
2. group the rest by source; per source (``workers`` sources at once, in threads):
   fetch and check it (:mod:`orbit_builder.sources`), render all its clips in one decode
   pass (:func:`orbit_builder.render.pipeline.render_source`, frames matched by timestamp,
   each clip file appears atomically), decode each new clip back and check its frame
   count, timestamps and frame fingerprints, then record it in the manifest;
3. write the rows of every verified clip as parquet shards (``datasets`` features in
   the schema) into a folder named by the render fingerprint, then the dataset card
   (:mod:`orbit_builder.assemble.writer`).

Render keys (what decides a clip's pixels) are in :mod:`orbit_builder.assemble.render_keys`; this
module re-exports them and the dataset-file functions.

Resumable and safe: see :mod:`orbit_builder.assemble.state` (lock, manifest, switch by card).
Library code: never prints; progress goes to a callback (:class:`BuildEvent`) or, with
``progress=True``, to tqdm bars on stderr.

Conventions: :mod:`orbit_dataset.conventions` (poses world_from_camera, K pixel
centres at integer coordinates).
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import ssl
import threading
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable

import numpy as np

from orbit_builder.assemble.gallery import write_gallery
from orbit_builder.assemble.ray_engine import run_groups_on_ray
from orbit_builder.assemble.state import FolderLock, clean_partials
from orbit_builder.assemble.writer import store_release, write_dataset
from orbit_builder.progress import BuildEvent, reporter
from orbit_builder.render.group import (
    GroupTask,
    crashed_group,
    render_group,
    reset_workers,
    run_subprocess,
    stop_workers,
    video_rel,
)
from orbit_builder.sources.cache import clean_stale_partials
from orbit_builder.sources.fetch import REMOTE_RELEASE_KINDS, FetchOptions, discard_unneeded_download
from orbit_builder.sources.hub import fetch_release
from orbit_dataset.dataset.layout import (
    DATA_DIR,
    FRAMES_DIR,
    MANIFEST_NAME,
    STATE_DIR,
    VIDEO_DIR,
    Manifest,
    state_dir,
    stored_releases_dir,
)
from orbit_dataset.dataset.render_keys import RenderSettings, clip_key, entry_is_complete
from orbit_dataset.errors import BuildError, InvalidInputError, OrbitFileNotFoundError, UnsafeIdError
from orbit_dataset.media.frame_record import frame_record_path
from orbit_dataset.release.io import load_release
from orbit_dataset.release.schema import id_problem

FORMATS = ("video", "frames")
ENGINES = ("local", "ray")


@dataclass
class ClipResult:
    """What the build did with one selected clip: status "skipped" (complete and verified
    before), "rendered", "frames" (only its image folder was added) or "failed" (``error``)."""

    clip_id: str
    status: str
    error: str | None = None
    seconds: float = 0.0
    match_fraction: float | None = None
    source_id: str | None = None


@dataclass
class BuildReport:
    """Summary of :func:`build`. ``render_fingerprint`` is the config's (in the card);
    ``sources`` holds the availability record of each source this build fetched (status
    "ok" or why not, see :data:`orbit_dataset.errors.SOURCE_STATUSES`); ``origin`` says where
    the release came from (``{"ref", "commit", "pinned"}`` for ``hf://``)."""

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

    @property
    def unavailable(self) -> dict:
        """Source id -> record, for the sources that could not be used."""
        return {k: v for k, v in self.sources.items() if v.get("status") != "ok"}

    @property
    def missing(self) -> list[ClipResult]:
        """The failed clips whose source could not be used (a rerun fixes them only if the source
        comes back or is provided with ``--source-dir``)."""
        bad = self.unavailable
        return [r for r in self.failed if r.source_id in bad]

    def _with(self, status):
        return [r for r in self.results if r.status == status]

    @property
    def rendered(self) -> list[ClipResult]:
        return self._with("rendered")

    @property
    def skipped(self) -> list[ClipResult]:
        return self._with("skipped")

    @property
    def failed(self) -> list[ClipResult]:
        return self._with("failed")

    @property
    def ok(self) -> bool:
        return not self.failed

    def summary(self) -> str:
        n_missing = len(self.missing)  # their source could not be used: "missing", never "failed"
        missing = f", {n_missing} missing" if n_missing else ""
        lines = [f"{self.config} -> {self.out}: {len(self.rendered)} rendered, {len(self.skipped)} already built, "
                 f"{len(self._with('frames'))} image folders added, {len(self.failed) - n_missing} failed{missing}; "
                 f"{self.rows} rows; "
                 f"{self.source_frames} source frames matched ({self.decoded_frames} decoded), "
                 f"{self.clip_frames} clip frames written in "
                 f"{self.seconds:.1f} s; render fingerprint {self.render_fingerprint[:16]}"]
        if self.unavailable:
            lines.append(f"  {len(self.unavailable)} of {len(self.sources)} sources could not be used (their clips "
                         "are missing):")
            lines += [f"    {sid}: {rec['status']}: {_first_line(rec.get('error'))}"
                      for sid, rec in sorted(self.unavailable.items())]
        bad_sources = set(self.unavailable)
        lines += [f"  FAILED {r.clip_id}: {r.error}" for r in self.failed
                  if not any(f"source {s} [" in (r.error or "") for s in bad_sources)]
        return "\n".join(lines)

    def raise_for_failures(self) -> None:
        if self.failed:
            raise BuildError(self.summary())


def _first_line(text) -> str:
    text = str(text or "")
    return text.splitlines()[0] if text else ""


# --------------------------------------------------------------------------- release and keys


def resolve_release(release):
    """A release object as is, or ``orbit_dataset.release.load_release(name_or_path)``
    (``hf://ORG/REPO@REVISION[/folder]`` is fetched first: :func:`open_release`)."""
    return open_release(release)[0]


def open_release(release, *, hub_endpoint: str | None = None):
    """(release, origin): ``origin`` is None for an object, an embedded name or a local folder
    (``{"ref": folder}``), and ``{"ref", "repo_id", "commit", "pinned"}`` for a release fetched
    from the Hub (:func:`orbit_builder.sources.hub.fetch_release`, honouring ``HF_HUB_OFFLINE``)."""
    if hasattr(release, "clips") and hasattr(release, "sources"):
        return release, None

    ref = str(release)
    if ref.startswith("hf://"):
        hub = fetch_release(ref, endpoint=hub_endpoint)
        origin = {"ref": ref, "repo_id": hub.repo_id, "commit": hub.commit_sha, "pinned": bool(hub.pinned),
                  "pinned_url": hub.pinned_url, "from_cache": bool(hub.from_cache), "folder": str(hub.folder)}
        return load_release(hub.folder), origin
    rel = load_release(ref)
    folder = Path(ref)
    return rel, ({"ref": str(folder.resolve())} if folder.is_dir() else None)


# --------------------------------------------------------------------------- build


def _record(manifest: Manifest, release, settings: RenderSettings, outcome) -> None:
    """Record a verified clip in the manifest (the parent process is its only writer)."""
    check = outcome.check
    manifest.config(release.name)["clips"][outcome.clip_id] = {
        "key": clip_key(release, release.clip(outcome.clip_id), settings),
        "video": video_rel(release.name, outcome.clip_id), "video_size": outcome.video_size,
        "video_mtime_ns": outcome.video_mtime_ns, "video_sha256": outcome.video_sha256,
        "n_frames": check.n_frames, "frames_dir": outcome.frames_dir, "match_fraction": check.match_fraction,
        "max_distance": check.max_distance}


def _run_groups(root: Path, release, tasks: list[GroupTask], workers: int, emit, on_done, engine: str = "local",
                address: str | None = None) -> None:
    """Run the source groups in this process (workers == 1), in up to ``workers`` child processes,
    or as Ray tasks (``engine="ray"``: :mod:`orbit_builder.assemble.ray_engine`)."""
    if engine == "ray":
        run_groups_on_ray(store_release(root, release), tasks, workers, emit, on_done, address=address)
        clean_partials(root, release.name)  # what killed tasks left half-written (all tasks are done)
        return
    if workers == 1 or len(tasks) <= 1:
        for task in tasks:
            on_done(render_group(release, task, emit))
        return

    release_dir = store_release(root, release)  # the children load the release from this copy
    lock = threading.Lock()

    def safe_emit(ev):
        with lock:
            emit(ev)

    reset_workers()
    pool = ThreadPoolExecutor(max_workers=min(workers, len(tasks)), thread_name_prefix="orbit-worker")
    futures = {pool.submit(run_subprocess, release_dir, t, safe_emit): t for t in tasks}
    try:
        for fut in as_completed(futures):
            try:
                group = fut.result()
            except Exception as exc:  # noqa: BLE001 - a crashed worker fails its own source only
                group = crashed_group(futures[fut], exc)
            on_done(group)  # recorded at once: an interrupted build keeps what finished
    except BaseException:  # Ctrl-C: start no queued source, stop the running ones, keep what is recorded
        pool.shutdown(wait=False, cancel_futures=True)
        stop_workers()
        raise
    pool.shutdown()


def _cost(release, source_id: str, clips: list) -> float:
    """Rough work of a source group (pixels decoded + rendered), to start the largest first."""
    s = release.sources[source_id]
    n_src = len(np.unique(np.concatenate([c.source_times for c in clips]))) if clips else 0
    return n_src * s.width * s.height + sum(c.n_frames * c.width * c.height * 8 for c in clips)


def default_workers(n_groups: int) -> int:
    """Worker processes when not given: the cores this process may use, at most one per source."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return max(1, min(cores, n_groups))


def build(release, out: str | os.PathLike = "orbit", *, challenges: Iterable[str] | None = None,
          clip_ids: Iterable[str] | None = None, split: str | None = None, workers: int | None = None,
          format: str = "video", cache_dir=None, local_dir=None, settings: RenderSettings | None = None,
          wait: bool = False, prune: bool = False, progress=None, decoder_threads: int = 0,
          fetch=None, engine: str = "local", address: str | None = None) -> BuildReport:
    """Render the selected clips of ``release`` into the dataset folder ``out`` and (re)write its rows and card.

    Args:
        release: a release object or ``load_release`` argument (``"mini"``, a release folder).
        out: the dataset folder (created; default ``./orbit``).
        challenges: keep clips with any of these tags; clip_ids: only these; split: only this split.
        workers: sources rendered at once, each in its own child process (None: one per core, at
            most one per source; 1: everything in this process).
        format: ``"video"``, or ``"frames"`` to also write a PNG folder per clip.
        cache_dir: source cache (default ``out/.orbit/sources``); local_dir: folder of
            ``<source_id>.mp4`` files to use instead of the URLs.
        settings: encoder settings (part of each clip's key).
        wait: wait for another build's lock instead of raising ``BuildLockedError``.
        prune: drop the clips of this release that are not selected (rows and files). The clips
            asked for are recorded in the manifest (``selected``: accumulated over builds, the
            current selection with ``prune``), so that ``orbit status`` tells clips no build asked
            for from missing ones.
        progress: None, True (tqdm bars on stderr) or a callable taking :class:`BuildEvent`.
        fetch: :class:`orbit_builder.sources.FetchOptions` (allowed URL kinds, keep_sources,
            cookies, downloader settings). A release from ``hf://`` may not use ``file://``
            sources unless ``fetch.allowed_kinds`` says so.
        engine: ``"local"`` (worker processes on this machine) or ``"ray"`` (one Ray task per
            source; ``address`` names a running cluster, None starts a local one with ``workers``
            CPUs). The driver (this process) alone writes the manifest, rows and card either way.

    Returns:
        :class:`BuildReport`; failed clips are listed there (``raise_for_failures()``), the
        others are built and in the rows.
    """

    t0 = time.perf_counter()
    fetch = fetch or FetchOptions()
    release, origin = open_release(release, hub_endpoint=fetch.hub_endpoint)
    if origin and "commit" in origin and fetch.allowed_kinds is None:
        fetch = dataclasses.replace(fetch, allowed_kinds=REMOTE_RELEASE_KINDS)
    release_dir = origin.get("folder", origin["ref"]) if origin else None
    if engine not in ENGINES:
        raise InvalidInputError(f"engine must be one of {ENGINES}; got {engine!r}")
    if format not in FORMATS:
        raise InvalidInputError(f"format must be one of {FORMATS}; got {format!r}")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise InvalidInputError(f"workers must be an integer >= 1 or None (one per core); got {workers!r}")
    challenges = [challenges] if isinstance(challenges, str) else (None if challenges is None else list(challenges))
    selected = release.select(challenges=challenges, clip_ids=clip_ids, split=split)
    if not selected:
        raise InvalidInputError(f"no clip of release {release.name!r} matches challenges={challenges!r}, "
                                f"clip_ids={clip_ids!r}, split={split!r}")
    root = Path(out)
    settings = settings or RenderSettings()
    emit = reporter(progress)
    cache_dir = Path(cache_dir) if cache_dir is not None else state_dir(root) / "sources"
    report = BuildReport(out=root, config=release.name, origin=origin)
    _check_safe_names(release, selected)
    _check_fetch_inputs(local_dir, fetch)
    _check_folder(root)
    try:
        with FolderLock(root, wait=wait):
            clean_partials(root, release.name)
            clean_stale_partials(cache_dir)
            manifest = Manifest.load(root)
            cfg = manifest.config(release.name)
            entries = cfg["clips"]
            if not (stored_releases_dir(root) / release.name).is_dir():
                store_release(root, release)  # a first build: `orbit status` can report it while it runs
            want_frames = format == "frames"
            todo: dict[str, list] = {}
            frames_only: dict[str, list] = {}
            recorded = json.dumps(entries, sort_keys=True)
            asked_before = cfg.get("selected")
            # Every clip a build of this folder was asked for (orbit status tells "not selected" from
            # "missing"); an older manifest without the list: the clips it has built were asked for.
            asked = {c.id for c in selected} | (set() if prune else set(entries if asked_before is None else
                                                                            asked_before))
            cfg["selected"] = sorted(asked)
            for clip in selected:
                key = clip_key(release, clip, settings)
                entry = entries.get(clip.id)
                if entry_is_complete(root, entry, key, want_frames):
                    report.results.append(ClipResult(clip.id, "skipped", source_id=clip.source_id))
                elif want_frames and entry_is_complete(root, entry, key):
                    frames_only.setdefault(clip.source_id, []).append(clip)
                else:
                    entries.pop(clip.id, None)
                    todo.setdefault(clip.source_id, []).append(clip)
            if json.dumps(entries, sort_keys=True) != recorded or cfg["selected"] != asked_before:
                manifest.save()  # mtimes refreshed after a copy; the selection recorded
            n_work = sum(map(len, todo.values())) + sum(map(len, frames_only.values()))
            emit(BuildEvent("plan", total=n_work, done=len(report.results)))
            tasks = [GroupTask(str(root), sid, [c.id for c in todo.get(sid, [])],
                               [c.id for c in frames_only.get(sid, [])], want_frames, settings.job_kwargs(),
                               str(cache_dir), None if local_dir is None else str(local_dir), decoder_threads,
                               fetch.to_dict(), release_dir)
                     for sid in sorted(set(todo) | set(frames_only), key=lambda k: -_cost(release, k, todo.get(k, [])))]

            if origin:
                cfg["origin"] = {k: v for k, v in origin.items() if k != "folder"}
            sources_rec = cfg.setdefault("sources", {})

            def on_done(group) -> None:
                if group.source:
                    n_sel = sum(c.source_id == group.source_id for c in selected)
                    rec = {**group.source, "url": release.sources[group.source_id].url, "checked": _now(),
                           "clips_selected": n_sel}
                    sources_rec[group.source_id] = report.sources[group.source_id] = rec
                report.source_frames += group.source_frames
                report.decoded_frames += group.decoded_frames
                report.clip_frames += group.clip_frames
                for o in group.outcomes:
                    if o.status != "failed":
                        _record(manifest, release, settings, o)
                    report.results.append(ClipResult(o.clip_id, o.status, o.error, o.seconds,
                                                     o.check.match_fraction if o.check else None,
                                                     group.source_id))
                manifest.save()

            n_workers = workers if workers is not None else default_workers(len(tasks))
            _run_groups(root, release, tasks, n_workers, emit, on_done, engine, address)
            if not fetch.keep_sources:  # bounded disk: downloads whose selected clips are all built go
                for sid in sorted({c.source_id for c in selected}):
                    if all(c.id in entries for c in selected if c.source_id == sid):
                        discard_unneeded_download(release.sources[sid], cache_dir)
            if prune:
                keep = {c.id for c in selected}
                for cid in [c for c in entries if c not in keep]:
                    _remove_clip_files(root, entries.pop(cid))
            emit(BuildEvent("write"))
            report.render_fingerprint, report.rows = write_dataset(root, release, manifest, settings)
            write_gallery(root)  # gallery/index.html: a view of the folder, not part of the verified clip bytes
    finally:
        getattr(emit, "close", lambda: None)()  # progress bars end before anything else is printed
    report.seconds = time.perf_counter() - t0
    return report


def _now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())


def _check_fetch_inputs(local_dir, fetch) -> None:
    """Refuse a --source-dir that is no folder, a missing --cookies file or a negative offset
    range at once, before anything is fetched (not as one failed source after another)."""

    if local_dir is not None and not Path(local_dir).is_dir():
        raise OrbitFileNotFoundError(f"--source-dir {str(local_dir)!r} is not a folder; pass the folder that holds "
                                     "your videos (<source_id>.mp4, or their downloaded file names)")
    if fetch.cookies and not Path(fetch.cookies).is_file():
        raise OrbitFileNotFoundError(f"--cookies {fetch.cookies!r} does not exist; export a Netscape cookies.txt "
                                     "from your browser (see yt-dlp's FAQ on cookies)")
    ca = (fetch.http or {}).get("ca_bundle")
    if ca:
        try:
            ssl.create_default_context().load_verify_locations(cafile=str(ca))
        except (OSError, ssl.SSLError) as exc:
            raise InvalidInputError(f"--ca-bundle {ca!r} is not a readable PEM file of CA certificates ({exc}); "
                                    "pass the mirror's CA certificate file") from None
    if isinstance(fetch.max_offset_frames, bool) or not isinstance(fetch.max_offset_frames, int) or \
            fetch.max_offset_frames < 0:
        raise InvalidInputError(f"max_offset_frames must be an integer >= 0; got {fetch.max_offset_frames!r}")


def _check_safe_names(release, clips) -> None:
    """Refuse ids that would put a file outside the dataset folder (a release object made in
    code skips the checks ``load_release`` runs)."""

    for what, value in [("release name", release.name)] + [("clip id", c.id) for c in clips] + \
            [("source id", c.source_id) for c in clips]:
        problem = id_problem(value)
        if problem:
            raise UnsafeIdError(f"{what} {value!r} {problem}; nothing was written", where=what, field="id",
                                value=value, fix="use a safe id (orbit_dataset.release.schema.suggest_id)")


#: Names a dataset folder may hold before its first build has recorded anything.
_OWN_NAMES = {".lock", STATE_DIR, VIDEO_DIR, FRAMES_DIR, DATA_DIR, "exports"}


def _check_folder(root: Path) -> None:
    """Refuse to write into a folder that holds other things (its README.md would be replaced)."""
    if root.exists() and not root.is_dir():
        raise InvalidInputError(f"--out {str(root)!r} is a file, not a folder; name a new or empty folder for the "
                                "dataset")
    if not root.is_dir() or (state_dir(root) / MANIFEST_NAME).is_file():
        return
    others = sorted(p.name for p in root.iterdir() if p.name not in _OWN_NAMES)
    if others:
        raise InvalidInputError(f"{root} is not an ORBIT dataset folder and is not empty (it holds "
                                f"{', '.join(others[:5])}); build into a new or empty folder (--out)")


def _remove_clip_files(root: Path, entry: dict) -> None:
    (root / entry["video"]).unlink(missing_ok=True)
    frame_record_path(root / entry["video"]).unlink(missing_ok=True)
    if entry.get("frames_dir"):
        shutil.rmtree(root / entry["frames_dir"], ignore_errors=True)


