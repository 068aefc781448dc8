"""Run one source group in a worker process: the command line, the event protocol, the result.

``python -c WORKER_CODE RELEASE_DIR TASK_JSON`` renders one group
(:func:`orbit_builder.render.group.render_group`) in its own process (``build(workers > 1)``):
it prints ``EVENT {json}`` lines while it works and one ``RESULT {json}`` line at the end.
A plain subprocess, not multiprocessing, so that a user's script calling ``build`` needs no
``if __name__ == "__main__"`` guard; ``-c`` rather than ``-m`` so that Python warns about
nothing (runpy's "found in sys.modules" RuntimeWarning). A worker that dies (a signal, an
exit without a result) comes back as a group whose clips are
:attr:`~orbit_builder.render.outcome.ClipStatus.CRASHED`, with its exit code, signal and the
stage it was in (from the last event it sent). This module alone turns tasks and outcomes
into JSON and back (the process boundary).
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
import threading
from pathlib import Path
from typing import Callable

from orbit_builder.progress import BuildEvent
from orbit_builder.render.group import GroupTask, render_group
from orbit_builder.render.outcome import Cause, GroupOutcome, crashed_group, outcome_from_json, outcome_to_json
from orbit_builder.render.watchdog import track
from orbit_builder.sources.options import FetchOptions, dict_from_options, options_from_dict
from orbit_dataset.dataset.render_keys import RenderSettings
from orbit_dataset.processes import die_with_parent
from orbit_dataset.release.io import load_release

#: The program a worker runs (``python -c``).
WORKER_CODE = "from orbit_builder.render.transport import worker_main; worker_main()"

#: The stage a worker is in after it sent an event of each kind (for a worker that dies).
_STAGE_AFTER = {"fetch": "fetch", "download": "fetch", "synthesize": "fetch", "note": "fetch",
                "source": "render", "frames": "render", "source_done": "verify", "clip": "verify"}


def json_from_task(task: GroupTask) -> dict:
    """``task`` as JSON-able data (the one place options become dicts)."""
    return {**dataclasses.asdict(task), "settings": dict_from_options(task.settings),
            "fetch": dict_from_options(task.fetch)}


def task_from_json(data: dict) -> GroupTask:
    """The inverse of :func:`json_from_task` (options validated again as they are built)."""
    return GroupTask(**{**data, "settings": options_from_dict(RenderSettings, data["settings"]),
                        "fetch": options_from_dict(FetchOptions, data["fetch"])})


def run_subprocess(release_dir: Path, task: GroupTask, emit: Callable[[BuildEvent], None]) -> GroupOutcome:
    """Run :func:`render_group` for ``task`` in a child Python process (see the module docstring)."""
    cmd = [sys.executable, "-c", WORKER_CODE, str(release_dir), json.dumps(json_from_task(task))]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    result, stage = None, None
    stderr: list[str] = []
    with track(proc):
        drain = threading.Thread(target=lambda: stderr.extend(proc.stderr), daemon=True)
        drain.start()
        try:
            for line in proc.stdout:
                if line.startswith("EVENT "):
                    event = BuildEvent(**json.loads(line[6:]))
                    stage = _STAGE_AFTER.get(event.kind, stage)
                    emit(event)
                elif line.startswith("RESULT "):
                    result = outcome_from_json(json.loads(line[7:]))
        finally:
            rc = proc.wait()
            drain.join(timeout=5)
    if rc != 0 or result is None:
        last = next((s.strip() for s in reversed(stderr) if s.strip()), None)
        return crashed_group(task, Cause.worker_died(rc, stage, last, task.source_id))
    return result


def worker_main(argv: list[str] | None = None) -> None:
    """The worker process: render the group, print its events and its result, exit 0."""
    argv = sys.argv[1:] if argv is None else argv
    die_with_parent()
    release = load_release(argv[0])
    task = task_from_json(json.loads(argv[1]))
    lock = threading.Lock()

    def emit(ev: BuildEvent) -> None:
        with lock:
            print("EVENT " + json.dumps(dataclasses.asdict(ev)), flush=True)

    out = render_group(release, task, emit)
    print("RESULT " + json.dumps(outcome_to_json(out)), flush=True)
    sys.exit(0)
