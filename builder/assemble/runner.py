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

The steps are separate: :func:`orbit_builder.assemble.steps.plan` decides what to do (pure:
it reads, never writes), the source groups execute it (:mod:`orbit_builder.render`, each in a
worker process, a Ray task or this process), and recording (:func:`~orbit_builder.assemble.steps.record_plan`,
:func:`~orbit_builder.assemble.steps.record_group`) writes the typed manifest records
(:mod:`orbit_dataset.dataset.layout`), from this process only. What the build did is a
:class:`~orbit_builder.assemble.report.BuildReport` of clip statuses and causes. Render keys
(what decides a clip's pixels) are in :mod:`orbit_dataset.dataset.render_keys`.

Resumable and safe: see :mod:`orbit_builder.assemble.state` (lock, clean-up; switch by card).
Library code: never prints; progress goes to a callback (:class:`BuildEvent`) or, with
``progress=True``, to tqdm bars on stderr.

Conventions: :mod:`orbit_dataset.conventions` (poses world_from_camera, K pixel
centres at integer coordinates).
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import ssl
import threading
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path

from orbit_builder.assemble.gallery import write_gallery
from orbit_builder.assemble.ray_engine import run_groups_on_ray
from orbit_builder.assemble.report import BuildReport, ClipResult
from orbit_builder.assemble.state import FolderLock, clean_partials
from orbit_builder.assemble.steps import plan, record_group, record_plan
from orbit_builder.assemble.writer import store_release, write_dataset
from orbit_builder.progress import BuildEvent, reporter
from orbit_builder.render.group import GroupTask, render_group
from orbit_builder.render.outcome import Cause, ClipStatus, crashed_group
from orbit_builder.render.transport import run_subprocess
from orbit_builder.render.watchdog import reset_workers, stop_workers
from orbit_builder.sources.cache import clean_stale_partials
from orbit_builder.sources.fetch import discard_unneeded_download
from orbit_builder.sources.hub import fetch_release
from orbit_builder.sources.options import REMOTE_RELEASE_KINDS, FetchOptions, typed_options
from orbit_dataset.dataset.layout import (
    DATA_DIR,
    FRAMES_DIR,
    MANIFEST_NAME,
    STATE_DIR,
    VIDEO_DIR,
    ClipRecord,
    Manifest,
    state_dir,
    stored_releases_dir,
)
from orbit_dataset.dataset.render_keys import RenderSettings
from orbit_dataset.errors import InvalidInputError, OrbitFileNotFoundError, UnsafeIdError
from orbit_dataset.media.frame_record import frame_record_path
from orbit_dataset.release.io import load_release
from orbit_dataset.release.schema import id_problem

FORMATS = ("video", "frames")
ENGINES = ("local", "ray")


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
                task = futures[fut]
                group = crashed_group(task, Cause.of(exc, "worker", source_id=task.source_id))
            on_done(group)  # recorded at once: an interrupted build keeps what finished
    except BaseException:  # Ctrl-C: start no queued source, stop the running ones, keep what is recorded
        pool.shutdown(wait=False, cancel_futures=True)
        stop_workers()
        raise
    pool.shutdown()


def default_workers(n_groups: int) -> int:
    """Worker processes when not given: the cores this process may use, at most one per source."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return max(1, min(cores, n_groups))


@dataclass(frozen=True)
class BuildConfig:
    """What to build and how (validated when built: a mistyped key or a bad value is refused then).

    Attributes:
        challenges: keep clips with any of these tags; clip_ids: only these; split: only this split.
        workers: sources rendered at once, each in its own child process (None: one per core, at
            most one per source; 1: everything in this process).
        format: ``"video"``, or ``"frames"`` to also write a PNG folder per clip.
        cache_dir: source cache (default ``out/.orbit/sources``); local_dir: folder of
            ``<source_id>.mp4`` files to use instead of the URLs.
        settings: :class:`~orbit_dataset.dataset.render_keys.RenderSettings` (part of each clip's key).
        wait: wait for another build's lock instead of raising ``BuildLockedError``.
        prune: drop the clips of this release that are not selected (rows and files). The clips
            asked for are recorded in the manifest (``selected``: accumulated over builds, the
            current selection with ``prune``), so that ``orbit status`` tells clips no build asked
            for from missing ones.
        decoder_threads: FFmpeg decoder threads per source (0: FFmpeg's choice).
        fetch: :class:`orbit_builder.sources.FetchOptions` (allowed URL kinds, keep_sources,
            cookies, downloader settings). A release from ``hf://`` may not use ``file://``
            sources unless ``fetch.allowed_kinds`` says so.
        engine: ``"local"`` (worker processes on this machine) or ``"ray"`` (one Ray task per
            source; ``address`` names a running cluster, None starts a local one with ``workers``
            CPUs). The driver (this process) alone writes the manifest, rows and card either way.
    """

    challenges: tuple[str, ...] | None = None
    clip_ids: tuple[str, ...] | None = None
    split: str | None = None
    workers: int | None = None
    format: str = "video"
    cache_dir: str | os.PathLike | None = None
    local_dir: str | os.PathLike | None = None
    settings: RenderSettings = field(default_factory=RenderSettings)
    wait: bool = False
    prune: bool = False
    decoder_threads: int = 0
    fetch: FetchOptions = field(default_factory=FetchOptions)
    engine: str = "local"
    address: str | None = None

    def __post_init__(self):
        if isinstance(self.challenges, str):
            object.__setattr__(self, "challenges", (self.challenges,))
        for name in ("challenges", "clip_ids"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, tuple(getattr(self, name)))
        object.__setattr__(self, "settings", typed_options(RenderSettings, self.settings or {}, "settings"))
        object.__setattr__(self, "fetch", typed_options(FetchOptions, self.fetch or {}, "fetch"))
        if self.engine not in ENGINES:
            raise InvalidInputError(f"engine must be one of {ENGINES}; got {self.engine!r}")
        if self.format not in FORMATS:
            raise InvalidInputError(f"format must be one of {FORMATS}; got {self.format!r}")
        w = self.workers
        if w is not None and (isinstance(w, bool) or not isinstance(w, int) or w < 1):
            raise InvalidInputError(f"workers must be an integer >= 1 or None (one per core); got {w!r}")


def build(release, out: str | os.PathLike = "orbit", config: BuildConfig | None = None, *, progress=None,
          **options) -> BuildReport:
    """Render the selected clips of ``release`` into the dataset folder ``out`` and (re)write its rows and card.

    Args:
        release: a release object or ``load_release`` argument (``"mini"``, a release folder,
            ``hf://ORG/REPO@REVISION``).
        out: the dataset folder (created; default ``./orbit``).
        config: :class:`BuildConfig`; ``options``: its fields by name instead (or on top of it),
            e.g. ``build("mini", "orbit", clip_ids=["a"], workers=2)``.
        progress: None, True (tqdm bars on stderr) or a callable taking :class:`BuildEvent`.

    Returns:
        :class:`BuildReport`; clips not built are listed there with their status and cause
        (``raise_for_failures()``), the others are built and in the rows.
    """

    t0 = time.perf_counter()
    base = {f.name: getattr(config, f.name) for f in dataclasses.fields(BuildConfig)} if config else {}
    cfg = typed_options(BuildConfig, {**base, **options}, "build()") if options or config is None else config
    release, origin = open_release(release, hub_endpoint=cfg.fetch.hub_endpoint)
    if origin and "commit" in origin and cfg.fetch.allowed_kinds is None:
        cfg = dataclasses.replace(cfg, fetch=dataclasses.replace(cfg.fetch, allowed_kinds=REMOTE_RELEASE_KINDS))
    selected = release.select(challenges=None if cfg.challenges is None else list(cfg.challenges),
                              clip_ids=cfg.clip_ids, split=cfg.split)
    if not selected:
        raise InvalidInputError(f"no clip of release {release.name!r} matches challenges={cfg.challenges!r}, "
                                f"clip_ids={cfg.clip_ids!r}, split={cfg.split!r}")
    root = Path(out)
    _check_safe_names(release, selected)
    _check_fetch_inputs(cfg.local_dir, cfg.fetch)
    _check_folder(root)
    emit = reporter(progress)
    report = BuildReport(out=root, config=release.name, origin=origin)
    try:
        with FolderLock(root, wait=cfg.wait):
            _build_locked(release, selected, root, cfg, emit, report)
    finally:
        getattr(emit, "close", lambda: None)()  # progress bars end before anything else is printed
    report.seconds = time.perf_counter() - t0
    return report


def _build_locked(release, selected, root: Path, cfg: BuildConfig, emit, report: BuildReport) -> None:
    """The build with the folder's lock held: plan, record the plan, run the groups (each
    recorded as it finishes), then write rows and card."""
    cache_dir = Path(cfg.cache_dir) if cfg.cache_dir is not None else state_dir(root) / "sources"
    clean_partials(root, release.name)
    clean_stale_partials(cache_dir)
    manifest = Manifest.load(root)
    if not (stored_releases_dir(root) / release.name).is_dir():
        store_release(root, release)  # a first build: `orbit status` can report it while it runs
    want_frames = cfg.format == "frames"
    work = plan(release, selected, root, settings=cfg.settings, want_frames=want_frames, prune=cfg.prune,
                manifest=manifest)
    if record_plan(manifest, work):
        manifest.save()  # mtimes refreshed after a copy; records that no longer hold dropped; the selection
    by_id = {c.id: c for c in selected}
    report.results += [ClipResult(cid, ClipStatus.SKIPPED, source_id=by_id[cid].source_id) for cid in work.skipped]
    report.notes += [f"clip {cid}: its video changed since its build (damaged); rendered again" for cid in work.damaged]
    emit(BuildEvent("plan", total=work.n_work, done=len(report.results)))
    origin = report.origin
    release_dir = origin.get("folder", origin["ref"]) if origin else None
    tasks = [GroupTask(root=str(root), source_id=sid, todo=[c.id for c in work.todo.get(sid, [])],
                       frames_only=[c.id for c in work.frames_only.get(sid, [])], want_frames=want_frames,
                       settings=cfg.settings, cache_dir=str(cache_dir),
                       local_dir=None if cfg.local_dir is None else str(cfg.local_dir),
                       decoder_threads=cfg.decoder_threads, fetch=cfg.fetch, release_dir=release_dir)
             for sid in work.sources()]
    if origin:
        manifest.config(release.name).origin = {k: v for k, v in origin.items() if k != "folder"}
    n_selected = {sid: sum(c.source_id == sid for c in selected) for sid in {c.source_id for c in selected}}

    def on_done(group) -> None:  # recorded at once: an interrupted build keeps what finished
        record_group(manifest, release, cfg.settings, group, n_selected=n_selected[group.source_id], checked=_now())
        manifest.save()
        report.add_group(group, manifest.config(release.name).sources.get(group.source_id))

    workers = cfg.workers if cfg.workers is not None else default_workers(len(tasks))
    _run_groups(root, release, tasks, workers, emit, on_done, cfg.engine, cfg.address)
    records = manifest.config(release.name).clips
    if not cfg.fetch.keep_sources:  # bounded disk: downloads whose selected clips are all built go
        for sid in sorted(n_selected):
            if all(c.id in records for c in selected if c.source_id == sid):
                discard_unneeded_download(release.sources[sid], cache_dir)
    if cfg.prune:
        keep = {c.id for c in selected}
        for cid in [c for c in records if c not in keep]:
            _remove_clip_files(root, records.pop(cid))
    emit(BuildEvent("write"))
    report.render_fingerprint, report.rows = write_dataset(root, release, manifest, cfg.settings)
    write_gallery(root)  # gallery/index.html: a view of the folder, not part of the verified clip bytes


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
    ca = fetch.http.ca_bundle
    if ca:
        try:
            ssl.create_default_context().load_verify_locations(cafile=str(ca))
        except (OSError, ssl.SSLError) as exc:
            raise InvalidInputError(f"--ca-bundle {ca!r} is not a readable PEM file of CA certificates ({exc}); "
                                    "pass the mirror's CA certificate file") from None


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


def _remove_clip_files(root: Path, rec: ClipRecord) -> None:
    (root / rec.video).unlink(missing_ok=True)
    frame_record_path(root / rec.video).unlink(missing_ok=True)
    if rec.frames_dir:
        shutil.rmtree(root / rec.frames_dir, ignore_errors=True)


