"""The engines of ``orbit annotate --catalog``: where each chunk's :func:`~.worker.run_chunk` runs.

* ``local`` (:func:`run_local`): ``jobs`` worker processes at once on this machine, one per chunk
  (``spawn``ed: a fresh interpreter, so a crash, a leak or pycolmap's threads stay in it). A
  worker that dies (killed, out of memory) gives its chunk the status ``crashed``; the others
  go on, and the next run redoes it. The workers do not outlive the driver: when it stops on an
  error, Ctrl-C or SIGTERM (``orbit annotate`` turns SIGTERM into ``SystemExit``) it terminates
  them, and each worker ends itself if the driver dies any other way, even by SIGKILL
  (:func:`orbit_dataset.processes.die_with_parent`, as the render workers do). A stopped
  chunk leaves only its hidden ``.partial`` folder, so the next run redoes it and no two processes
  ever write one chunk.
* ``ray`` (:func:`run_ray`): one Ray Core task per chunk through :mod:`orbit_builder.ray_tasks`
  (the module ``orbit build --engine ray`` uses: init or join, at most ``jobs`` tasks in flight by
  ``ray.wait``, a dead worker's task re-run ``max_retries`` times). The output folder must be
  one every node sees (shared storage).

Both call ``on_record(task, record)`` in the driver, one at a time, as each chunk ends; the
driver alone writes the catalogue files from those records.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable
from multiprocessing.connection import wait
from pathlib import Path

from orbit_builder import ray_tasks
from orbit_builder.annotate.catalog.outcome import ChunkCause, ChunkStatus
from orbit_builder.annotate.catalog.state import chunk_dir, read_record
from orbit_builder.annotate.catalog.worker import run_chunk
from orbit_dataset.processes import die_with_parent

ENGINES = ("local", "ray")
OnRecord = Callable[[dict, dict], None]


def lost_record(task: dict, status: ChunkStatus, cause: ChunkCause) -> dict:
    """The record of a chunk whose worker returned nothing (it died, or Ray gave up on it)."""
    return {"key": task["key"], "video": task["chunk"]["video"], "chunk": task["chunk"]["id"],
            "range": task["chunk"], "identity": task["identity"], "status": status.value,
            "cause": cause.to_dict(), "frames": task["chunk"]["n_frames"]}


#: Seconds a terminated worker gets to exit before it is killed.
TERMINATE_GRACE_S = 10.0


def _child(task: dict, parent_pid: int) -> None:
    die_with_parent(parent_pid)  # a worker never outlives the driver, even one killed by SIGKILL
    run_chunk(task)


def _stop(procs) -> None:
    """Terminate the workers still running (SIGTERM, then SIGKILL after :data:`TERMINATE_GRACE_S`)."""
    for proc in procs:
        if proc.is_alive():
            proc.terminate()
    for proc in procs:
        proc.join(TERMINATE_GRACE_S)
        if proc.is_alive():
            proc.kill()
            proc.join()


def run_local(tasks: list[dict], jobs: int, on_record: OnRecord,
              on_start: Callable[[dict], None] | None = None) -> None:
    """Run every task in its own worker process, ``jobs`` at once (see the module docstring)."""
    ctx = multiprocessing.get_context("spawn")
    queue = list(reversed(tasks))
    running: dict = {}
    try:
        while queue or running:
            while queue and len(running) < max(1, int(jobs)):
                task = queue.pop()
                if on_start is not None:
                    on_start(task)
                proc = ctx.Process(target=_child, args=(task, os.getpid()), name=f"orbit-annotate {task['key']}",
                                   daemon=False)
                proc.start()
                running[proc.sentinel] = (proc, task)
            for sentinel in wait(list(running)):
                proc, task = running.pop(sentinel)
                proc.join()
                record = read_record(chunk_dir(Path(task["out"]), task["key"]))
                if proc.exitcode != 0 or record is None or record.get("worker_pid") != proc.pid:
                    record = lost_record(task, ChunkStatus.CRASHED, ChunkCause.worker_died(proc.exitcode))
                on_record(task, record)
    finally:  # the driver stops (done, an error, Ctrl-C, SIGTERM as SystemExit): no worker outlives it
        _stop([proc for proc, _task in running.values()])


def run_ray(tasks: list[dict], jobs: int, on_record: OnRecord, on_start: Callable[[dict], None] | None = None, *,
            address: str | None = None, max_retries: int = ray_tasks.MAX_RETRIES) -> None:
    """Run every task as a Ray task, at most ``jobs`` in flight (see the module docstring)."""

    def error(task: dict, exc: BaseException) -> None:
        died = _worker_died(exc)
        cause = (ChunkCause("worker", type(exc).__name__, str(exc).strip().splitlines()[-1] if str(exc).strip()
                            else None))
        on_record(task, lost_record(task, ChunkStatus.CRASHED if died else ChunkStatus.FAILED, cause))

    ray_tasks.run_tasks(run_chunk, tasks, workers=jobs, address=address, max_retries=max_retries,
                        on_submit=on_start, on_result=on_record, on_error=error,
                        fallback="annotate with the default engine: --engine local")


def _worker_died(exc: BaseException) -> bool:
    """Whether a Ray error says the worker (or its node) died, rather than the task raising."""
    exceptions = ray_tasks.ray_module().exceptions
    kinds = tuple(getattr(exceptions, n) for n in ("WorkerCrashedError", "NodeDiedError", "OutOfMemoryError",
                                                   "TaskUnschedulableError", "LocalRayletDiedError")
                  if hasattr(exceptions, n))
    return isinstance(exc, kinds)
