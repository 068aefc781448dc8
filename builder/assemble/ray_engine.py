"""``orbit build --engine ray``: every source group is one Ray Core task.

Each task (:func:`_render_task`, ``@ray.remote`` with retries) loads the release from the
copy the driver stored in the dataset folder, fetches its source and renders, verifies and
writes its clips into the output folder, which every node must see (a shared filesystem:
NFS, Lustre, a cloud disk mounted on all nodes). A clip's video is written under a hidden
``.partial`` name and renamed when complete (:class:`orbit_dataset.media.video.VideoWriter`),
so a task killed mid-clip leaves only a hidden partial file; Ray runs it again
(``max_retries``), and the retry renders every clip of the source afresh. The task returns
what the manifest records; the driver (the process running :func:`orbit_builder.assemble.build`)
alone writes the manifest, rows and card, so nothing a dead or retried task did is ever
recorded. Tasks in flight are bounded (``ray.wait``), so a release of hundreds of sources
never queues more than ``workers`` renders at once.

The generic part (init or join, the ``ray.wait`` bound, retries, driver-only recording) is
:mod:`orbit_builder.ray_tasks`, shared with ``orbit annotate --catalog --engine ray``.

One task per source, not Ray Data: a source is the unit of fetching, decoding, retry and
resume, and Ray Data would fuse and re-block the work.

Without ``address`` an embedded local cluster is started (``ray.init(address="local",
num_cpus=workers)``; a bare ``ray.init()`` would attach to any cluster already running on
the machine) and shut down at the end. With ``address`` (e.g. ``ray://head:10001`` or
``head:6379`` after ``ray start --head``) the build joins that cluster.
"""

from __future__ import annotations

import os
from typing import Callable

from orbit_builder import ray_tasks
from orbit_builder.progress import BuildEvent
from orbit_builder.render.group import GroupTask, render_group
from orbit_builder.render.outcome import Cause, crashed_group, outcome_from_json, outcome_to_json
from orbit_builder.render.transport import json_from_task, task_from_json
from orbit_dataset.release.io import load_release

#: Times Ray re-runs a task whose worker died (killed, out of memory, a lost node).
MAX_RETRIES = ray_tasks.MAX_RETRIES

INSTALL_HINT = ray_tasks.INSTALL_HINT


def _render_task(release_dir: str, task: dict) -> dict:
    """Body of one Ray task: render one source group; returns its outcome as JSON-able data
    (and the worker's pid, so that a retry can be told from the first attempt)."""
    release = load_release(release_dir)
    out = outcome_to_json(render_group(release, task_from_json(task), lambda ev: None))
    out["worker_pid"] = os.getpid()
    return out


def run_groups_on_ray(release_dir, tasks: list[GroupTask], workers: int, emit: Callable[[BuildEvent], None],
                      on_done: Callable, *, address: str | None = None, max_retries: int = MAX_RETRIES,
                      max_in_flight: int | None = None) -> None:
    """Run ``tasks`` as Ray tasks (:func:`orbit_builder.ray_tasks.run_tasks`: init or join, the
    ``ray.wait`` bound, retries), at most ``max_in_flight`` (default ``workers``) at once, calling
    ``on_done(GroupOutcome)`` in the driver as each finishes (its ``source`` record names the pid
    of the Ray worker whose attempt completed: ``ray_worker_pid``)."""

    def result(task: GroupTask, data: dict) -> None:
        pid = int(data.pop("worker_pid"))
        group = outcome_from_json(data)
        if group.source:
            group.source["ray_worker_pid"] = pid
        done(group)

    def error(task: GroupTask, exc: BaseException) -> None:  # retries spent: this source's clips fail, the others go on
        done(crashed_group(task, Cause.of(exc, "worker", source_id=task.source_id)))

    def done(group) -> None:
        for o in group.outcomes:
            emit(BuildEvent("clip", clip_id=o.clip_id, status=o.status))
        on_done(group)

    ray_tasks.run_tasks(_render_task, tasks, workers=workers, address=address, max_retries=max_retries,
                        max_in_flight=max_in_flight, args=lambda t: (str(release_dir), json_from_task(t)),
                        on_submit=lambda t: emit(BuildEvent("fetch", source_id=t.source_id)),
                        on_result=result, on_error=error,
                        fallback="build with the default engine: no --engine")
