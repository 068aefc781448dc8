"""Ray Core for every ``--engine ray``: one task per unit of work, the driver alone records.

``orbit build`` (one task per source group, :mod:`orbit_builder.assemble.ray_engine`) and
``orbit annotate --catalog`` (one task per chunk, :mod:`orbit_builder.annotate.catalog.engine`)
both run through :func:`run_tasks`; this module is the only place that knows Ray:

* **init or join** (:func:`ray_session`): without ``address`` an embedded local cluster is
  started (``ray.init(address="local", num_cpus=workers)``; a bare ``ray.init()`` would attach to
  any cluster already running on the machine) and shut down at the end; with ``address``
  (``ray://head:10001``, or ``head:6379`` after ``ray start --head``) the driver joins that
  cluster and leaves it running. A session already initialised (a test's cluster) is used as is.
* **the bound** on the tasks in flight (``ray.wait``): at most ``max_in_flight`` (default
  ``workers``) tasks are submitted at once, so a queue of thousands never holds thousands of
  results or arguments in the object store.
* **retries**: Ray re-runs a task whose worker died (killed, out of memory, a lost node) up to
  ``max_retries`` times; an exception raised by the task body is not retried (it is the task's
  answer, e.g. a refused video). When the retries are spent, ``on_error`` gets the exception.
* **driver-only writes**: ``on_result`` / ``on_error`` run in the driver, one at a time, as each
  task ends; whatever the task bodies do, only those callbacks record (manifests, catalogues),
  so nothing a dead or retried attempt did is ever recorded.

Ray is optional (``pip install 'orbit-dataset[ray]'``): :func:`ray_module` raises
:class:`~orbit_dataset.errors.MissingDependencyError` naming the extra when it is missing.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from contextlib import contextmanager
from typing import Any

from orbit_dataset.errors import MissingDependencyError

#: Times Ray re-runs a task whose worker died (killed, out of memory, a lost node).
MAX_RETRIES = 3

INSTALL_HINT = "pip install 'orbit-dataset[ray]'"


def ray_module(fallback: str = "run with the default engine: no --engine"):
    """The ``ray`` module, imported lazily (a heavy optional dependency).

    Raises:
        MissingDependencyError: Ray is not installed (the message names the extra and the ``fallback``).
    """
    try:
        import ray
    except ImportError as exc:
        raise MissingDependencyError(f"--engine ray needs Ray: {INSTALL_HINT} (or {fallback})") from exc
    return ray


@contextmanager
def ray_session(workers: int, address: str | None = None, *,
                fallback: str = "run with the default engine: no --engine"):
    """Yield the ``ray`` module with a session: the one already initialised, else a join of
    ``address``, else an embedded local cluster of ``workers`` CPUs (shut down on exit; a joined
    cluster is only disconnected from)."""
    ray = ray_module(fallback)
    started = False
    if not ray.is_initialized():
        if address:
            ray.init(address=address, log_to_driver=False)
        else:
            ray.init(address="local", num_cpus=max(1, int(workers)), include_dashboard=False, log_to_driver=False)
        started = True
    try:
        yield ray
    finally:
        if started:
            ray.shutdown()


def run_tasks(body: Callable, payloads: Iterable, *, workers: int, on_result: Callable[[Any, Any], None],
              on_error: Callable[[Any, BaseException], None], args: Callable[[Any], tuple] = lambda p: (p,),
              on_submit: Callable[[Any], None] | None = None, address: str | None = None,
              max_retries: int = MAX_RETRIES, max_in_flight: int | None = None, num_cpus: float = 1,
              fallback: str = "run with the default engine: no --engine") -> None:
    """Run ``body(*args(payload))`` as one Ray task per payload, in order of submission, at most
    ``max_in_flight`` (default ``workers``) at once.

    Args:
        body: a module-level function (Ray pickles it by reference); what it returns must be
            picklable (JSON-able data is best: it crosses processes and nodes).
        payloads: the work items (kept in the driver; ``args`` turns one into the task's arguments).
        on_result: ``on_result(payload, value)`` in the driver when a task returns.
        on_error: ``on_error(payload, exc)`` in the driver when a task raised, or its worker died
            ``max_retries + 1`` times (a ``ray.exceptions.WorkerCrashedError`` or the like).
        on_submit: ``on_submit(payload)`` just before a payload's task is submitted (progress).
        address, workers: :func:`ray_session`'s.
        num_cpus: CPUs Ray reserves per task.
    """
    with ray_session(workers, address, fallback=fallback) as ray:
        remote = ray.remote(num_cpus=num_cpus, max_retries=max_retries, retry_exceptions=False)(body)
        queue = list(payloads)
        queue.reverse()  # pop() from the end: submission in the given order
        limit = max(1, int(max_in_flight or workers))
        pending: dict = {}
        while queue or pending:
            while queue and len(pending) < limit:
                payload = queue.pop()
                if on_submit is not None:
                    on_submit(payload)
                pending[remote.remote(*args(payload))] = payload
            ready, _ = ray.wait(list(pending), num_returns=1)
            payload = pending.pop(ready[0])
            try:
                value = ray.get(ready[0])
            except Exception as exc:  # noqa: BLE001 - the task's own error, or its retries spent: the others go on
                on_error(payload, exc)
                continue
            on_result(payload, value)
