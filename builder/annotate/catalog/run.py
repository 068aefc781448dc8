"""``orbit annotate --catalog`` as a function: :func:`annotate_catalogue` (docs/catalogue.md).

1. The catalogue is read and every row checked (:func:`~.rows.read_catalogue`) before any work.
2. Under the run lock, each video is fetched once into the cache (with its SHA-256 checked) and
   cut into chunks (:func:`~.chunks.plan_chunks`); a video that cannot be fetched is recorded
   with its status and cause, and the others go on.
3. Chunks finished by an earlier run with the same options are skipped (``force``: redone); the
   others run on the engine (:mod:`~.engine`: ``local`` worker processes or Ray tasks).
4. As each chunk ends the driver records it (:class:`~.report.Book`: ``catalogue.json``,
   ``summary.txt``, ``recipe.json``), so those files always describe what is on disk.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from orbit_builder import ray_tasks
from orbit_builder.annotate.catalog import engine as engines
from orbit_builder.annotate.catalog.chunks import DEFAULT_CHUNK_FRAMES, plan_chunks
from orbit_builder.annotate.catalog.outcome import ChunkCause, ChunkStatus, failure_of
from orbit_builder.annotate.catalog.report import Book
from orbit_builder.annotate.catalog.rows import read_catalogue
from orbit_builder.annotate.catalog.sources import open_video
from orbit_builder.annotate.catalog.state import clear_partials, finished, run_lock
from orbit_builder.annotate.catalog.worker import chunk_task
from orbit_builder.annotate.config import AnnotateConfig
from orbit_dataset.errors import InvalidInputError


@dataclass(frozen=True)
class CatalogueEvent:
    """Progress of a catalogue run: ``kind`` is "video" (fetched and planned: ``total`` chunks of
    which ``done`` finished before; or ``status`` unfetchable), "plan" (``total`` chunks to run,
    ``done`` skipped, of ``videos``),
    "start" (a chunk's task is submitted) or "chunk" (a chunk ended: ``status``)."""

    kind: str
    video: str | None = None
    chunk: str | None = None
    status: str | None = None
    total: int | None = None
    done: int | None = None
    videos: int | None = None
    message: str | None = None


@dataclass(frozen=True)
class CatalogueResult:
    """What a run did: the output folder, the book (per video and chunk), the recipe's path (None
    while no chunk is done) and the exit status (0: every video done, 1: not)."""

    out: Path
    book: Book
    recipe_path: Path | None

    @property
    def exit_status(self) -> int:
        return self.book.exit_status


def check_settings(engine: str, jobs: int, chunk_frames: int) -> None:
    """Refuse a bad engine, job count or chunk length (before any work)."""
    if engine not in engines.ENGINES:
        raise InvalidInputError(f"--engine must be one of {', '.join(engines.ENGINES)}; got {engine!r}")
    if not isinstance(jobs, int) or isinstance(jobs, bool) or jobs < 1:
        raise InvalidInputError(f"--jobs must be an integer >= 1 (chunks at once); got {jobs!r}")
    plan_chunks("check", 0, 1.0, chunk_frames)  # raises on a bad chunk length


def annotate_catalogue(catalogue, out, config: AnnotateConfig | None = None, *,
                       chunk_frames: int = DEFAULT_CHUNK_FRAMES, engine: str = "local", jobs: int = 1,
                       address: str | None = None, cache_dir=None, force: bool = False,
                       max_retries: int = ray_tasks.MAX_RETRIES,
                       progress: Callable[[CatalogueEvent], None] | None = None) -> CatalogueResult:
    """Annotate every video of a catalogue in chunks (see the module docstring).

    Args:
        catalogue: the CSV or JSON file (:mod:`~.rows`).
        out: the output folder (created).
        config: the options every row starts from (:class:`AnnotateConfig`; a row's cells on top).
        chunk_frames: the most frames in a chunk.
        engine: ``"local"`` or ``"ray"``; jobs: chunks at once (Ray: tasks in flight, and the CPUs
            of an embedded cluster); address: a Ray cluster to join (None: an embedded one).
        cache_dir: the shared source cache (default ``out/.orbit/sources``).
        force: redo chunks an earlier run finished.
        max_retries: Ray's re-runs of a task whose worker died.
        progress: called with each :class:`CatalogueEvent`.

    Raises:
        CatalogueRowError / InvalidInputError: a bad row or setting, before any work;
        MissingDependencyError: ``engine="ray"`` without Ray; BuildLockedError: another run holds ``out``.
    """
    base = config or AnnotateConfig()
    check_settings(engine, jobs, chunk_frames)
    catalogue = Path(catalogue)
    rows = read_catalogue(catalogue, base)
    if engine == "ray":
        ray_tasks.ray_module("annotate with the default engine: --engine local")
    say = progress or (lambda ev: None)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    cache = Path(cache_dir) if cache_dir else out / ".orbit" / "sources"
    settings = {"chunk_frames": chunk_frames, "engine": engine, "jobs": jobs, "cache_dir": str(cache),
                "options": base.to_dict()}
    with run_lock(out):
        clear_partials(out, [r.name for r in rows])
        book = Book(out, catalogue, rows, settings)
        tasks, skipped = [], 0
        for row in rows:
            try:
                video = open_video(row.video, cache, row.sha256)
            except Exception as exc:  # noqa: BLE001 - this video is recorded with its cause, the others go on
                status, cause = failure_of(exc, "fetch")
                book.unusable(row, status, cause)
                say(CatalogueEvent("video", row.name, status=status.value, message=cause.describe()))
                continue
            cfg = row.config(base)
            chunks = plan_chunks(row.name, video.n_frames, video.fps, chunk_frames, start=cfg.start, end=cfg.end)
            book.planned(row, video.sha256, video.n_frames, video.fps, chunks)
            kept = skipped
            for chunk in chunks:
                task = chunk_task(out, row.video, chunk, cfg, cache, row.sha256)
                before = None if force else finished(out, chunk.key, task["identity"])
                if before is not None:
                    status = ChunkStatus.SKIPPED if before["status"] == ChunkStatus.DONE else before["status"]
                    book.record({**before, "status": ChunkStatus(status).value})
                    skipped += 1
                else:
                    tasks.append(task)
            say(CatalogueEvent("video", row.name, status="fetched", total=len(chunks), done=skipped - kept))
        book.write()
        say(CatalogueEvent("plan", total=len(tasks), done=skipped, videos=len(rows)))

        def on_record(task: dict, record: dict) -> None:
            book.record(record)
            book.write()
            say(CatalogueEvent("chunk", record["video"], record["chunk"], status=record["status"],
                               message=_cause_text(record)))

        def on_start(task: dict) -> None:
            say(CatalogueEvent("start", task["chunk"]["video"], task["chunk"]["id"]))

        if tasks and engine == "local":
            engines.run_local(tasks, jobs, on_record, on_start)
        elif tasks:
            engines.run_ray(tasks, jobs, on_record, on_start, address=address, max_retries=max_retries)
        clear_partials(out, [r.name for r in rows])  # what killed attempts left (every worker has ended)
        recipe = book.write()
    return CatalogueResult(out, book, recipe)


def _cause_text(record: dict) -> str | None:
    cause = ChunkCause.from_dict(record.get("cause"))
    return None if cause is None else cause.describe()
