"""Run a baseline over the clips of a built dataset folder: ``orbit baseline METHOD DIR --out PRED``.

Layout of a run (one folder per method *and* variant, so a resumed run never reuses another
variant's files)::

    PRED/<run>/<clip_id>.txt      TUM, clip timestamps, world_from_camera: what `orbit eval` reads
    PRED/<run>/run.json           settings + one record per clip (wall time, registered frames, models,
                                  reprojection error, every option, or the failure and its reason);
                                  ``deviations``: the method's listed departures from its tool's defaults
    PRED/<run>/.work/<clip_id>/   frames given to the method, SfM database and models, logs (hidden:
                                  `orbit eval` ignores it)

Each clip runs in its own process (``spawn``), in its own process group, so a stuck pycolmap call
or external program is killed at ``timeout`` and recorded (reason ``timeout``) without stopping the
run. With ``stride`` K the method is given frames ``0, K, 2K, ...``; ``run.json`` records it and
``orbit eval`` then scores the run on those frames only (frames the method dropped among them
still follow the fill rule). Unregistered frames are left out of the prediction.

Resuming: a clip with a prediction, or whose recorded failure is ``no_model`` (deterministic with
the default seed and one thread), is skipped unless ``force``; timeouts and crashes are retried.
A run folder whose recorded settings differ from the requested ones is refused.
Library code: never prints; ``progress(clip_id, status, done, total)``.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import shutil
import signal
import time
import traceback
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from orbit_dataset import __version__
from orbit_dataset.baselines.protocol import NO_MODEL, ClipFrames, call_method, method_name, method_options
from orbit_dataset.dataset.frames import decode_frames, frame_indices
from orbit_dataset.dataset.layout import FRAME_NAME, built_rows
from orbit_dataset.errors import InvalidInputError, NotABuildError
from orbit_dataset.files import atomic_write_text
from orbit_dataset.media.images import write_image
from orbit_dataset.processes import die_with_parent
from orbit_dataset.trajectories.container import Trajectory
from orbit_dataset.trajectories.files import write_tum

RUN_JSON = "run.json"
WORK_DIR = ".work"
RUN_FORMAT, RUN_FORMAT_VERSION = "orbit-baseline-run", 1
#: Failure reasons recorded in run.json.
TIMEOUT, CRASH = "timeout", "crash"
#: Failures a resumed run does not retry (the same inputs give the same result).
FINAL_FAILURES = (NO_MODEL,)

Progress = Callable[[str, str, int, int], None]


@dataclass
class BaselineRun:
    """What :func:`run_baseline` did. ``records``: clip id -> its run.json record."""

    name: str
    run_dir: Path
    records: dict
    ran: list = field(default_factory=list)
    skipped: list = field(default_factory=list)

    @property
    def failed(self) -> list:
        return [c for c, r in self.records.items() if r.get("status") == "failed"]


# --------------------------------------------------------------------------- the dataset folder


def dataset_rows(root, config: str | None = None, clip_ids: Iterable[str] | None = None,
                 challenges: Iterable[str] | None = None) -> tuple[str, list[dict]]:
    """(config, rows) of the clips built in ``root``: ``clip_ids`` only, and with any of ``challenges``.

    Raises:
        NotABuildError: no build / a requested clip is not built. ReleaseLookupError: unknown config or clip.
    """
    config, rows = built_rows(root, config, clip_ids)
    if challenges is not None:
        tags = sorted(set(challenges))
        unknown = [t for t in tags if rows and f"tag_{t}" not in rows[0]]
        if unknown:
            known = sorted(k[4:] for k in (rows[0] if rows else {}) if k.startswith("tag_"))
            raise InvalidInputError(f"unknown challenge tag(s) {unknown}; the release's tags are {known}")
        rows = [r for r in rows if any(r.get(f"tag_{t}") for t in tags)]
    return config, sorted(rows, key=lambda r: r["clip_id"])


def prepare_frames(root: Path, row: dict, stride: int, folder: Path) -> ClipFrames:
    """The clip's frames ``0, stride, ...`` in ``folder`` (links to its ``--format frames`` images when it
    has them, else PNGs decoded from the built video)."""
    idx = frame_indices(int(row["n_frames"]), None, stride)
    names = tuple(FRAME_NAME.format(int(i)) for i in idx)
    shutil.rmtree(folder, ignore_errors=True)
    folder.mkdir(parents=True)
    src = Path(root) / row["frames_dir"] if row.get("frames_dir") else None
    if src is not None and all((src / n).is_file() for n in names):
        for n in names:
            os.symlink((src / n).resolve(), folder / n)
    else:
        ts = np.asarray(row["timestamps"], dtype=np.float64)[idx]
        for n, img in zip(names, decode_frames(Path(root) / row["video"], ts, float(row["fps"]), threads=1)):
            write_image(folder / n, img)
    return ClipFrames(row["clip_id"], folder, names, idx, int(row["width"]), int(row["height"]))


# --------------------------------------------------------------------------- one clip, in a child process


def _clip_worker(method, root: str, row: dict, stride: int, work: str, timeout: float | None,
                 parent_pid: int | None = None) -> None:
    """Child process: prepare frames, run the method, write ``result.json`` (+ ``poses.npy``) in ``work``."""
    os.setsid()  # own process group: the parent kills the method and everything it started
    die_with_parent(parent_pid, group=True)  # ... and so does the parent's death, however it dies
    work_dir = Path(work)
    out: dict = {}
    t0 = time.perf_counter()
    try:
        frames = prepare_frames(Path(root), row, stride, work_dir / "frames")
        t1 = time.perf_counter()
        ts = np.asarray(row["timestamps"], dtype=np.float64)[frames.frame_indices]
        res = call_method(method, frames, np.asarray(row["K"], dtype=np.float64), ts, work_dir=work_dir,
                          timeout=None if timeout is None else max(1.0, timeout - (t1 - t0)))
        np.save(work_dir / "poses.npy", res.poses)
        out = {"failure": res.failure, "info": res.info, "n_given": len(frames),
               "n_registered": int(res.registered.sum()), "frames_s": t1 - t0}
    except Exception as exc:  # noqa: BLE001 - any error fails the clip, recorded, not the run
        out = {"failure": CRASH, "error": f"{type(exc).__name__}: {exc}", "traceback": traceback.format_exc()[-4000:]}
    out["method_s"] = time.perf_counter() - t0
    atomic_write_text(work_dir / "result.json", result_json(out))


def result_json(out: dict) -> str:
    """``result.json``'s text: strict JSON, NaN / inf (a method's ``info``, e.g. a model's per-image
    error) written as null, numpy values as Python's. A NaN must never turn a solved clip into a crash."""
    return json.dumps(_finite(out), default=_jsonable, allow_nan=False, indent=1)


def _jsonable(v):
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (Path, set)):
        return str(v) if isinstance(v, Path) else sorted(v)
    return str(v)


def _finite(d):
    """Replace NaN/inf floats (e.g. a model's per-image error) by None, recursively (numpy scalars and
    arrays too)."""
    if isinstance(d, dict):
        return {k: _finite(v) for k, v in d.items()}
    if isinstance(d, np.ndarray):
        return _finite(d.tolist())
    if isinstance(d, (list, tuple)):
        return [_finite(v) for v in d]
    if isinstance(d, np.integer):
        return int(d)
    if isinstance(d, (float, np.floating)):
        return float(d) if np.isfinite(d) else None
    return d


# --------------------------------------------------------------------------- the run


def _settings(method, stride: int, config: str) -> dict:
    return {"method": method_name(method), "options": _finite(method_options(method)), "stride": int(stride),
            "config": config}


def _load_run(run_dir: Path) -> dict | None:
    try:
        return json.loads((run_dir / RUN_JSON).read_text(encoding="utf-8"))
    except FileNotFoundError:
        return None
    except ValueError as exc:
        raise InvalidInputError(f"{run_dir / RUN_JSON} is corrupt ({exc}); delete it or rerun with --force") from None


def _write_run(run_dir: Path, doc: dict) -> None:
    atomic_write_text(run_dir / RUN_JSON, json.dumps(_finite(doc), indent=1, sort_keys=True, allow_nan=False,
                                                     default=_jsonable) + "\n")


def _pycolmap_version() -> str | None:
    try:
        import pycolmap  # lazy: heavy optional dependency
    except ImportError:
        return None
    return pycolmap.__version__


def _kill(proc) -> None:
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        proc.kill()
    proc.join(5)


def _finish(run_dir: Path, row: dict, work: Path, proc, wall: float, timed_out: bool, timeout, stride: int) -> dict:
    cid = row["clip_id"]
    pred = run_dir / f"{cid}.txt"
    rec = {"clip_id": cid, "wall_s": wall, "n_frames": int(row["n_frames"]), "work_dir": str(work)}
    result_file = work / "result.json"
    if timed_out:
        rec.update(status="failed", reason=TIMEOUT, error=f"no result within --timeout {timeout} s (killed)")
    elif not result_file.is_file():
        rec.update(status="failed", reason=CRASH, error=f"the clip's process died with exit code {proc.exitcode}")
    else:
        res = json.loads(result_file.read_text(encoding="utf-8"))
        rec.update({k: res[k] for k in ("n_given", "n_registered", "info", "frames_s", "method_s", "error",
                                        "traceback") if k in res})
        info = res.get("info") or {}
        rec.update(n_models=info.get("n_models"), mean_reprojection_error=info.get("mean_reprojection_error"))
        if res.get("failure"):
            rec.update(status="failed", reason=res["failure"])
            if res["failure"] == NO_MODEL:
                rec["error"] = f"the method registered none of the {res.get('n_given')} frames it was given"
        else:
            poses = np.load(work / "poses.npy")
            ts = np.asarray(row["timestamps"], dtype=np.float64)[frame_indices(int(row["n_frames"]), None, stride)]
            ok = np.all(np.isfinite(poses.reshape(len(poses), -1)), axis=1)
            tmp = run_dir / f".{cid}.txt.tmp"
            write_tum(tmp, Trajectory(ts[ok], poses[ok], name=cid))
            os.replace(tmp, pred)
            rec.update(status="ok", registered_fraction=float(ok.mean()))
    if rec["status"] == "failed":
        pred.unlink(missing_ok=True)
    return rec


def run_baseline(root, method, out, *, config: str | None = None, clip_ids: Iterable[str] | None = None,
                 challenges: Iterable[str] | None = None, stride: int = 1, workers: int = 1,
                 timeout: float | None = None, force: bool = False, run_name: str | None = None,
                 progress: Progress | None = None) -> BaselineRun:
    """Run ``method`` (a :class:`~orbit_dataset.baselines.protocol.Method`, picklable: a built-in, or a
    module-level function) on the clips built in ``root``; predictions in ``out/<run>/``.

    Args:
        root: dataset folder written by ``orbit build``.
        method: e.g. ``SfmBaseline("colmap")``, ``CommandMethod("...")``.
        out: predictions root; the run folder is ``out/<run_name or method name [+ -strideK]>``.
        config, clip_ids, challenges: which clips (as ``orbit export`` / ``orbit build``).
        stride: give the method every ``stride``-th frame.
        workers: clips run at once (each in its own process).
        timeout: seconds per clip (None: no limit); a clip over it is killed and recorded.
        force: redo clips that have a prediction or a recorded failure, and accept changed settings.

    Raises:
        InvalidInputError: bad arguments, or ``out/<run>`` holds a run with other settings (without force).
    """
    if isinstance(stride, bool) or not isinstance(stride, int) or stride < 1:
        raise InvalidInputError(f"stride must be an integer >= 1; got {stride!r}")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InvalidInputError(f"workers must be an integer >= 1; got {workers!r}")
    if timeout is not None and not (isinstance(timeout, (int, float)) and timeout > 0):
        raise InvalidInputError(f"timeout must be a positive number of seconds (or None); got {timeout!r}")
    root = Path(root)
    config, rows = dataset_rows(root, config, clip_ids, challenges)
    name = run_name or method_name(method) + (f"-stride{stride}" if stride > 1 else "")
    if not name or name.startswith(".") or "/" in name:
        raise InvalidInputError(f"run name must be a plain folder name; got {name!r}")
    run_dir = Path(out) / name
    settings = _settings(method, stride, config)
    doc = _load_run(run_dir)
    if doc is not None and doc.get("settings") != settings and not force:
        raise InvalidInputError(f"{run_dir} holds a run with other settings ({RUN_JSON}); use another --out or "
                                "--name, or --force to redo every clip with the new settings")
    if doc is None or doc.get("settings") != settings:
        doc = {"clips": {}}
    opts = settings["options"] if isinstance(settings["options"], dict) else {}
    doc.update(format=RUN_FORMAT, format_version=RUN_FORMAT_VERSION, run=name, settings=settings,
               stride=int(stride), config=config, dataset=str(root.resolve()), orbit_dataset_version=__version__,
               pycolmap_version=_pycolmap_version(), timeout_s=timeout, workers=workers,
               deviations=opts.get("deviations", []))
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / WORK_DIR).mkdir(exist_ok=True)
    records = doc["clips"]
    todo, skipped = [], []
    for row in rows:
        cid, rec = row["clip_id"], records.get(row["clip_id"], {})
        done = (run_dir / f"{cid}.txt").is_file() or rec.get("reason") in FINAL_FAILURES
        (skipped if done and not force else todo).append(row)
    _write_run(run_dir, doc)
    total, finished = len(rows), len(skipped)
    for row in skipped:
        _report(progress, row["clip_id"], "skipped", finished, total)
    ctx = multiprocessing.get_context("spawn")
    pending, running = list(todo), {}
    try:
        while pending or running:
            while pending and len(running) < workers:
                row = pending.pop(0)
                work = run_dir / WORK_DIR / row["clip_id"]
                shutil.rmtree(work, ignore_errors=True)
                work.mkdir(parents=True)
                proc = ctx.Process(target=_clip_worker, args=(method, str(root), row, stride, str(work), timeout, os.getpid()),
                                   daemon=True)
                proc.start()
                running[row["clip_id"]] = (proc, row, work, time.monotonic())
                _report(progress, row["clip_id"], "started", finished, total)
            time.sleep(0.05)
            for cid, (proc, row, work, t0) in list(running.items()):
                elapsed = time.monotonic() - t0
                late = timeout is not None and elapsed > timeout
                if proc.is_alive() and not late:
                    continue
                if late:
                    _kill(proc)
                proc.join()
                records[cid] = _finish(run_dir, row, work, proc, elapsed, late, timeout, stride)
                del running[cid]
                finished += 1
                _write_run(run_dir, doc)
                _report(progress, cid, records[cid]["status"], finished, total)
    finally:
        for proc, *_ in running.values():
            _kill(proc)
    return BaselineRun(name, run_dir, dict(records), [r["clip_id"] for r in todo], [r["clip_id"] for r in skipped])


def read_run(run_dir) -> dict:
    """The ``run.json`` of a run folder (:class:`OrbitFileNotFoundError`-like NotABuildError when absent)."""
    doc = _load_run(Path(run_dir))
    if doc is None:
        raise NotABuildError(f"{run_dir} holds no {RUN_JSON}; it is not a run of `orbit baseline`")
    return doc


def _report(progress: Progress | None, cid: str, status: str, done: int, total: int) -> None:
    if progress is not None:
        progress(cid, status, done, total)


__all__ = ["BaselineRun", "CRASH", "FINAL_FAILURES", "RUN_JSON", "TIMEOUT", "WORK_DIR", "dataset_rows",
           "prepare_frames", "read_run", "run_baseline"]
