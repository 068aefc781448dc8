"""builder/ray_tasks.py: the Ray Core part every --engine ray shares (the bound, retries, driver-side callbacks).

One embedded 2-CPU cluster for the module; the task bodies are module-level (Ray pickles them by reference).
"""

from __future__ import annotations

import os
import signal
import sys
import time
from pathlib import Path

import pytest

from orbit_builder import ray_tasks
from orbit_dataset.errors import MissingDependencyError

ray = pytest.importorskip("ray")


@pytest.fixture(scope="module")
def cluster():
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def _overlap_body(folder: str, k: int) -> tuple[int, int]:
    """Mark this task as running, wait, and count the tasks running beside it."""
    mark = Path(folder) / f"{k}.running"
    mark.touch()
    time.sleep(0.4)
    seen = len(list(Path(folder).glob("*.running")))
    mark.unlink()
    return k, seen


def _dies_once_body(folder: str, k: int) -> int:
    """SIGKILL its own worker on the first attempt (a node lost, an out-of-memory kill); the retry returns."""
    attempts = Path(folder) / f"{k}.attempts"
    with open(attempts, "a") as fh:
        fh.write(f"{os.getpid()}\n")
    if len(attempts.read_text().split()) == 1:
        os.kill(os.getpid(), signal.SIGKILL)
    return os.getpid()


def _raises_body(folder: str, k: int) -> None:
    with open(Path(folder) / f"{k}.attempts", "a") as fh:
        fh.write(f"{os.getpid()}\n")
    raise ValueError(f"task {k} refuses")


def _run(body, folder, n, **kw):
    results, errors, submitted = {}, {}, []
    ray_tasks.run_tasks(body, range(n), workers=2, args=lambda k: (str(folder), k), on_submit=submitted.append,
                        on_result=lambda k, v: results.__setitem__(k, v),
                        on_error=lambda k, e: errors.__setitem__(k, e), **kw)
    return results, errors, submitted


@pytest.mark.slow
def test_the_wait_bound_keeps_one_task_in_flight_although_two_cpus_are_free(cluster, tmp_path):
    results, errors, submitted = _run(_overlap_body, tmp_path, 4, max_in_flight=1)
    assert submitted == [0, 1, 2, 3] and not errors
    assert {k: seen for k, (_, seen) in results.items()} == {0: 1, 1: 1, 2: 1, 3: 1}


@pytest.mark.slow
def test_a_killed_worker_is_retried_and_a_raising_task_is_not(cluster, tmp_path):
    results, errors, _ = _run(_dies_once_body, tmp_path, 2)
    assert not errors
    for k in (0, 1):
        first, second = (int(p) for p in (tmp_path / f"{k}.attempts").read_text().split())
        assert results[k] == second != first  # the retry, in another worker, returned
    (tmp_path / "raises").mkdir()
    results, errors, _ = _run(_raises_body, tmp_path / "raises", 1)
    assert not results and isinstance(errors[0], ValueError) and "task 0 refuses" in str(errors[0])
    assert len((tmp_path / "raises" / "0.attempts").read_text().split()) == 1  # the task's own error: not re-run
    (tmp_path / "no-retry").mkdir()
    results, errors, _ = _run(_dies_once_body, tmp_path / "no-retry", 1, max_retries=0)
    assert not results and isinstance(errors[0], ray.exceptions.WorkerCrashedError)


def test_without_ray_the_error_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    with pytest.raises(MissingDependencyError, match=r"orbit-dataset\[ray\].*--engine local"):
        ray_tasks.ray_module("annotate with the default engine: --engine local")
