"""One chunk's work, the same on every engine: :func:`run_chunk` of a JSON-able task.

A task (:func:`chunk_task`) names the output folder, the chunk, the video, the options and the
source cache. The worker fetches (or finds) the video in the cache, annotates the chunk's range
with :func:`orbit_builder.annotate.pipeline.annotate` into its hidden partial folder, writes the
chunk's record (``chunk.json``) there last and publishes the folder
(:func:`orbit_builder.annotate.catalog.state.publish`). A refusal or an error becomes the record's
status and cause (:func:`orbit_builder.annotate.catalog.outcome.failure_of`); only a worker that
dies returns nothing. The record is returned too: the driver records it (the worker never
touches the catalogue files).
"""

from __future__ import annotations

import json
import os
import resource
import shutil
import time
from pathlib import Path

from orbit_builder.annotate.catalog.chunks import Chunk
from orbit_builder.annotate.catalog.outcome import ChunkStatus, failure_of
from orbit_builder.annotate.catalog.sources import open_video
from orbit_builder.annotate.catalog.state import RECORD, chunk_dir, partial_dir, publish
from orbit_builder.annotate.config import AnnotateConfig
from orbit_builder.annotate.pipeline import annotate
from orbit_dataset.files import atomic_write_text

#: Options that do not change what a chunk's annotation is (a rerun with another value skips it).
_NOT_IDENTITY = ("workers", "keep_images")


def identity(video: str, chunk: Chunk, config: AnnotateConfig) -> dict:
    """What a finished chunk must have been made from to be skipped: the video, the chunk's range
    and every option that changes its result."""
    cfg = {k: v for k, v in config.to_dict().items() if k not in _NOT_IDENTITY}
    return {"video": video, "first": chunk.first, "n_frames": chunk.n_frames, "start_s": chunk.start_s,
            "end_s": chunk.end_s, "config": cfg}


def chunk_config(base: AnnotateConfig, chunk: Chunk) -> AnnotateConfig:
    """The row's config limited to the chunk's range, named ``<video>-<chunk>`` (its recipe ids)."""
    return AnnotateConfig.from_options(base, {"start": chunk.start_s, "end": chunk.end_s,
                                              "name": f"{chunk.video}-{chunk.id}"})


def chunk_task(out: Path, video: str, chunk: Chunk, config: AnnotateConfig, cache_dir: Path,
               sha256: str | None = None) -> dict:
    """The JSON-able task of one chunk (``config``: the row's, before :func:`chunk_config`)."""
    cfg = chunk_config(config, chunk)
    return {"out": str(out), "key": chunk.key, "video": video, "chunk": chunk.to_dict(), "config": cfg.to_dict(),
            "cache_dir": str(cache_dir), "sha256": sha256, "identity": identity(video, chunk, cfg)}


def run_chunk(task: dict) -> dict:
    """Annotate one chunk (see the module docstring); returns its record (``chunk.json``'s content)."""
    out, key, pid = Path(task["out"]), task["key"], os.getpid()
    partial = partial_dir(out, key, pid)
    shutil.rmtree(partial, ignore_errors=True)
    partial.mkdir(parents=True)
    t0, cpu0 = time.perf_counter(), _cpu_seconds()
    base = {"key": key, "video": task["chunk"]["video"], "chunk": task["chunk"]["id"], "range": task["chunk"],
            "identity": task["identity"], "worker_pid": pid}
    try:
        stage = "fetch"
        open_video(task["video"], Path(task["cache_dir"]), task.get("sha256"))  # cached: found at once
        stage = "annotate"
        cfg = AnnotateConfig.from_options(None, task["config"])
        result = annotate(task["video"], partial, cfg, cache_dir=Path(task["cache_dir"]))
        record = {**base, "status": ChunkStatus.DONE.value, "cause": None, **numbers(result.report)}
    except Exception as exc:  # noqa: BLE001 - the chunk's answer: refused or failed, with its typed cause
        status, cause = failure_of(exc, stage)
        shutil.rmtree(partial, ignore_errors=True)
        partial.mkdir(parents=True)
        record = {**base, "status": status.value, "cause": cause.to_dict(), "frames": task["chunk"]["n_frames"]}
    record["seconds"] = time.perf_counter() - t0
    record["cpu_seconds"] = _cpu_seconds() - cpu0  # every thread of the worker (user + system)
    record["peak_rss_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # Linux: KiB
    atomic_write_text(partial / RECORD, json.dumps(record, indent=1, sort_keys=True))
    publish(partial, chunk_dir(out, key))
    return record


def _cpu_seconds() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def numbers(report: dict) -> dict:
    """What the catalogue records of a done chunk, from its ``report.json``: frames, registered
    fraction, segments (with each crop's cross-validation verdict), scale, seconds per frame."""
    segments = []
    for s in report["segments"]:
        crops = {name: bool(e.get("passed")) for name, e in (s.get("cross_validation") or {}).items()}
        segments.append({"index": s["index"], "tum": s["tum"], "start_s": s["start_s"], "end_s": s["end_s"],
                         "n_frames": s["n_frames"], "failed_faces": s["failed_faces"], "crops": crops,
                         "scale": {k: s["scale"].get(k) for k in ("method", "value", "accepted", "factor_applied")}})
    per_frame = report.get("seconds_per_frame", {})
    return {"frames": report["range"]["frames"], "registered_fraction": report["registered_fraction"],
            "segments": segments, "scale": {k: report["scale"].get(k) for k in ("method", "value", "accepted")},
            "seconds_per_frame": per_frame.get("total_before_report"), "stage_seconds_per_frame": per_frame,
            "recipe": "recipe.json"}
