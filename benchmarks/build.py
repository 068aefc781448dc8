"""Build benchmark: every figure below is measured in this one run.

1. ``orbit build`` of a release (default ``mini``) from scratch, in a child process pinned
   to ``--cores`` cores: wall time and clip frames/s of the whole build, the time each
   worker spent fetching its source (synthetic sources are rendered locally), peak
   memory (RSS) of the build process and of its largest worker.
2. Decode-only frames/s of its sources (the physical limit of the clip stage).
3. Time per clip frame split into decode (per source frame, shared by its clips),
   project, encode and verify (decode back + fingerprint), single-threaded.
4. Peak memory against clip length: one 150-frame and one 1200-frame clip built from a
   looping 1024x512 source, each in its own child process.
5. Loader decoding: frames/s of ``orbit_dataset.dataset.loading.decode_frames`` on the built
   640x360 (and 360x640) clips, one decoder thread, pinned to one core.

Usage: python benchmarks/build.py [--release mini] [--cores 2] [--workers 2]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]

CHILD = r"""
import json, os, resource, sys, time
cores = json.loads(sys.argv[1]); job = json.loads(sys.argv[2])
if cores and hasattr(os, "sched_setaffinity"):
    os.sched_setaffinity(0, set(cores))
from orbit_builder.assemble import build, resolve_release
out = {}
rel = resolve_release(job["release"])
if job["kind"] == "build":
    t0 = time.perf_counter()
    seen = {}
    def progress(ev):
        if ev.kind in ("fetch", "source", "source_done"):
            seen.setdefault(ev.source_id, {})[ev.kind] = time.perf_counter() - t0
    rep = build(rel, job["out"], cache_dir=job["cache"], workers=job["workers"], progress=progress)
    out["build_s"] = time.perf_counter() - t0
    out["fetch_s"] = {k: v["source"] - v["fetch"] for k, v in seen.items() if "source" in v and "fetch" in v}
    out.update(ok=rep.ok, clip_frames=rep.clip_frames, source_frames=rep.source_frames, rows=rep.rows,
               failed=[r.error for r in rep.failed])
    out["children_peak_rss_mib"] = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    cpu = [resource.getrusage(w) for w in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)]
    out["cpu_s"] = sum(u.ru_utime + u.ru_stime for u in cpu)
elif job["kind"] == "decode":
    from orbit_dataset.dataset.loading import decode_frames
    from orbit_dataset.dataset.layout import Manifest
    m = Manifest.load(job["out"])
    rates = {}
    for cid, e in sorted(m.config(rel.name).clips.items()):
        clip = rel.clip(cid)
        key = f"{clip.width}x{clip.height}"
        t0 = time.perf_counter()
        frames = decode_frames(os.path.join(job["out"], e.video), clip.timestamps, clip.fps, threads=1)
        dt = time.perf_counter() - t0
        n, s = rates.get(key, (0, 0.0))
        rates[key] = (n + len(frames), s + dt)
    out["rates"] = {k: n / s for k, (n, s) in rates.items()}
out["peak_rss_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print("RESULT " + json.dumps(out))
"""


def child(job: dict, cores) -> dict:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.run([sys.executable, "-c", CHILD, json.dumps(cores), json.dumps(job)], env=env,
                          capture_output=True, text=True)
    for line in proc.stdout.splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[7:])
    raise RuntimeError(f"benchmark child failed:\n{proc.stderr[-3000:]}")


def decode_only(release, cache: Path) -> float:
    from orbit_builder.sources.fetch import fetch_source
    from orbit_dataset.media.video import VideoReader

    n, t = 0, 0.0
    for s in release.sources.values():
        path = fetch_source(s, cache)
        t0 = time.perf_counter()
        with VideoReader(path) as r:
            n += sum(1 for _ in r.frames(format="yuv420p"))
        t += time.perf_counter() - t0
    return n / t


def split_times(release, cache: Path, work: Path) -> dict:
    """Single-threaded decode / project / encode / verify per frame over the first source's clips."""
    import cv2

    cv2.setNumThreads(1)  # OpenCV's own pool would otherwise split the remaps over 2 cores
    from orbit_builder.render.clip_check import check_clip_video
    from orbit_builder.render.pipeline import ClipJob
    from orbit_builder.sources.fetch import fetch_source
    from orbit_dataset.media.video import VideoReader, VideoWriter
    from orbit_dataset.render.perspective import YUV420Projector, max_axis_latitude_deg
    from orbit_dataset.render.source import EquirectSource

    sid = release.clips[0].source_id
    clips = [c for c in release.clips if c.source_id == sid]
    path = fetch_source(release.sources[sid], cache)
    times = np.unique(np.concatenate([c.source_times for c in clips]))
    rots = {c.id: c.rig_from_view() for c in clips}
    # the builder's projector (one supersampling factor per clip) and encoder settings
    projs = {c.id: YUV420Projector(c.K, c.width, c.height, max_latitude_deg=max_axis_latitude_deg(rots[c.id]))
             for c in clips}
    jobs = {c.id: ClipJob(work / f"{c.id}.mp4", c.K, c.width, c.height, c.source_times, rots[c.id], fps=c.fps)
            for c in clips}
    writers = {k: VideoWriter(j.output, j.width, j.height, j.fps, crf=j.crf, preset=j.preset, gop=j.gop,
                              rgb_input=False, threads=j.encoder_threads, x264_params=j.x264_params)
               for k, j in jobs.items()}
    t_dec = t_proj = t_enc = 0.0
    n_src = n_clip = 0
    with VideoReader(path, threads=1) as r:
        it = r.frames_at(times, format="yuv420p")
        while True:
            t0 = time.perf_counter()
            try:
                frame = next(it)
            except StopIteration:
                break
            planes = tuple(EquirectSource(p) for p in frame.data)
            t_dec += time.perf_counter() - t0
            n_src += 1
            for c in clips:
                k = np.flatnonzero(np.abs(c.source_times - frame.time) < 1e-6)
                if not k.size:
                    continue
                t0 = time.perf_counter()
                yuv = projs[c.id].render(planes, rots[c.id][int(k[0])])
                t1 = time.perf_counter()
                writers[c.id].write_yuv420(*yuv)
                t_enc += time.perf_counter() - t1
                t_proj += t1 - t0
                n_clip += 1
    t0 = time.perf_counter()
    for w in writers.values():
        w.close()
    t_enc += time.perf_counter() - t0
    t0 = time.perf_counter()
    for c in clips:
        check_clip_video(work / f"{c.id}.mp4", c, threads=1)
    t_ver = time.perf_counter() - t0
    return {"source": sid, "clips": len(clips), "source_frames": n_src, "clip_frames": n_clip,
            "decode_ms_per_source_frame": 1e3 * t_dec / n_src, "decode_ms_per_clip_frame": 1e3 * t_dec / n_clip,
            "project_ms": 1e3 * t_proj / n_clip, "encode_ms": 1e3 * t_enc / n_clip, "verify_ms": 1e3 * t_ver / n_clip}


def long_clip_memory(work: Path, cores) -> dict:
    """Peak RSS of building one clip of 150 vs 1200 frames from a looping 1024x512 source."""
    from orbit_dataset.media.fingerprint import frame_fingerprint
    from orbit_dataset.media.video import VideoWriter
    from orbit_dataset.release.io import write_release
    from orbit_dataset.release.model import Clip, Release, Source
    from orbit_dataset.release.schema import SCHEMA_VERSION
    from orbit_dataset.synthetic import trajectory
    from orbit_dataset.synthetic.spec import parse_synthetic_url
    from orbit_dataset.synthetic.world import render_frame
    from orbit_dataset.views.sampler import sample_clip_spec, synthesize

    n = 1200
    world = parse_synthetic_url("synthetic://loop?seed=2&w=1024&h=512&fps=30&frames=8&tags=none")
    frames = [render_frame(world, i) for i in range(8)]
    video = work / "loop.mp4"
    with VideoWriter(video, 1024, 512, 30, gop=30) as w:
        for i in range(n):
            w.write_rgb(frames[i % 8])
    pose = trajectory(world)[1][0]
    src = Source("loop", video.as_uri(), "CC0-1.0", "synthetic", "equirectangular", 1024, 512, 30.0, n / 30,
                 (0.0,), (frame_fingerprint(frames[0]),))
    out = {}
    for length in (150, n):
        spec = sample_clip_spec(3, length, 30.0, mode="orbit", frame_format="16:9-landscape", hfov_deg=90.0)
        clip = Clip(f"long-{length}", "loop", "test", np.arange(length) / 30, np.repeat(pose[None], length, 0), 1.0,
                    spec.to_dict(), synthesize(spec).hash, (), ("0" * 16,) * length, 30.0)
        rel = Release(f"mem{length}", "0.0.1", SCHEMA_VERSION, "", "", ("speed", "crowd", "ego", "fluid", "light",
                                                                           "texture"), {"loop": src}, (clip,))
        # placeholder fingerprints: the clip is rendered in full, then fails verification (not measured here)
        folder = write_release(rel, work / f"rel{length}")
        r1 = child({"kind": "build", "release": str(folder), "out": str(work / f"m{length}"),
                    "cache": str(work / "c"), "workers": 1}, cores)
        out[length] = r1["peak_rss_mib"]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--release", default="mini")
    ap.add_argument("--cores", type=int, default=2, help="cores the build child may use (default 2)")
    ap.add_argument("--workers", type=int, default=2, help="orbit build --workers (default 2)")
    args = ap.parse_args()
    from orbit_builder.assemble.runner import resolve_release

    rel = resolve_release(args.release)
    avail = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
    cores = avail[: args.cores]
    with tempfile.TemporaryDirectory(prefix="orbit-bench-") as tmp:
        work = Path(tmp)
        job = {"kind": "build", "release": args.release, "out": str(work / "orbit"), "cache": str(work / "cache"),
               "workers": args.workers}
        load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
        b = child(job, cores)
        print(f"## orbit build {rel.name} from scratch ({len(rel.sources)} sources, {len(rel.clips)} clips, "
              f"{rel.n_frames} clip frames) on {len(cores)} cores, --workers {args.workers} "
              f"(load average before: {load:.1f})")
        print(f"  whole build: {b['build_s']:.1f} s wall = {b['clip_frames'] / b['build_s']:.0f} clip frames/s; "
              f"ok={b['ok']} {b['failed'] or ''}")
        print(f"  CPU time of the build and its workers: {b['cpu_s']:.0f} CPU-s "
              f"(= {b['cpu_s'] / max(len(cores), 1):.0f} s on {len(cores)} idle cores if perfectly parallel)")
        fetch = b["fetch_s"]
        print("  of which fetching (rendering the synthetic sources): "
              + ", ".join(f"{k} {v:.1f} s" for k, v in sorted(fetch.items()))
              + f" (sum {sum(fetch.values()):.1f} s over {args.workers} workers)")
        print(f"  peak memory: build process {b['peak_rss_mib']:.0f} MiB, largest worker process "
              f"{b['children_peak_rss_mib']:.0f} MiB")
        dec = decode_only(rel, work / "cache")
        print(f"## decode-only rate of its sources (1 process, FFmpeg threads): {dec:.0f} source frames/s; "
              f"the build decoded {b['source_frames']} source frames, i.e. "
              f"{b['source_frames'] / b['build_s']:.0f} source frames/s")
        s = split_times(rel, work / "cache", work)
        print(f"## per clip frame, single-threaded (source {s['source']}: {s['clips']} clips, {s['clip_frames']} "
              f"clip frames from {s['source_frames']} source frames)")
        print(f"  decode {s['decode_ms_per_clip_frame']:.2f} ms ({s['decode_ms_per_source_frame']:.2f} ms per source "
              f"frame) | project {s['project_ms']:.2f} ms | encode {s['encode_ms']:.2f} ms | "
              f"verify {s['verify_ms']:.2f} ms")
        mem = long_clip_memory(work, cores)
        print("## peak memory vs clip length (one clip, own process): "
              + ", ".join(f"{k} frames: {v:.0f} MiB" for k, v in mem.items()))
        d = child({"kind": "decode", "release": args.release, "out": str(work / "orbit")}, cores[:1])
        print("## loader decode_frames, 1 thread, 1 core: "
              + ", ".join(f"{k}: {v:.0f} frames/s" for k, v in sorted(d["rates"].items())))


if __name__ == "__main__":
    main()
