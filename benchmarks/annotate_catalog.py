"""`orbit annotate --catalog`: the per-stage rates of `--plan`, throughput on local and Ray, the plan
against the measured run, an ORBIT-sized prediction and the peak memory of one worker.

1. **Rates.** One chunk of ``--chunk-frames`` frames of the first video, alone (``--jobs 1``, one
   thread): its report's seconds per source frame of each stage, times the chunk's CPU seconds per
   wall second (so that another job on the machine does not inflate them: CPU seconds per frame),
   are the rates of ``orbit_builder.annotate.catalog.plan.RATES`` (printed as Python, to paste
   there); the worker process's CPU beyond them is ``CHUNK_OVERHEAD_S`` (its start, imports, report).
2. **Throughput.** The whole catalogue (``--videos`` videos of ``--frames`` frames) on
   ``--engine local --jobs J`` and on ``--engine ray --jobs J`` (an embedded cluster of J CPUs),
   ``--workers 1``: source frames per second of wall time (Ray's cluster start included, and
   also given apart).
3. **The plan against the run.** ``--plan``'s 2-core prediction from the rates just measured
   (and from the committed table) against each measured run: the ratio measured / predicted
   (the issue's check: within 15%), of the wall time (valid on an otherwise idle machine only)
   and of the CPU time (the model's own check, whatever else runs).
4. **ORBIT-sized.** 77 videos x 10 min at 30 fps (18,000 frames each, 2,000-frame chunks) at the
   defaults (512 px faces, stride 3, cross-validation) and at ``--face-size``, on 16 and 64 cores.
5. **Peak memory** (RSS) of one worker: the largest ``peak_rss_mib`` of the chunks' records.

The videos are synthetic worlds (1024x512) encoded to H.264 files first (cached in ``--cache``), so
``source_frames`` is decoding a file, as for a user's video.

    .venv/bin/python benchmarks/annotate_catalog.py --videos 2 --frames 120 --chunk-frames 60 --face-size 256
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import tempfile
import time
from pathlib import Path

from orbit_builder.annotate.catalog import plan
from orbit_builder.annotate.catalog.run import annotate_catalogue
from orbit_builder.annotate.config import AnnotateConfig
from orbit_dataset.synthetic.video import render_video

WORLDS = ("street", "canal", "park", "plaza")


def videos(cache: Path, n: int, frames: int, fps: float) -> list[tuple[str, Path, float]]:
    out = []
    for k in range(n):
        url = f"synthetic://{WORLDS[k % len(WORLDS)]}?seed={7 + k}&w=1024&h=512&fps={fps:g}&frames={frames}&tags=none"
        path = cache / f"bench-{k}-{frames}-{fps:g}.mp4"
        if not path.is_file():
            print(f"encoding {url} -> {path}", flush=True)
            render_video(url, path, crf=12)
        from orbit_dataset.synthetic import parse_synthetic_url

        out.append((f"v{k}", path, parse_synthetic_url(url).resolved().camera_height_m))
    return out


def children_cpu() -> float:
    """CPU seconds (user + system) of this process's ended children (the local engine's workers)."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def write_catalogue(path: Path, vids, end: float | None = None) -> Path:
    lines = ["video,end,camera_height,license,attribution,name"]
    lines += [f"{p},{'' if end is None else end},{h},CC0-1.0,orbit synthetic,{name}" for name, p, h in vids]
    path.write_text("\n".join(lines) + "\n")
    return path


def measured_rates(record: dict, cfg: AnnotateConfig) -> dict:
    """The record's seconds per frame of each stage, brought back to the table's reference face size and
    stride (divided by the scaling :func:`plan.seconds_per_frame` applies), in RATES' layout."""
    per = record["stage_seconds_per_frame"]
    unit = plan.seconds_per_frame(cfg, {k: (1.0, a, b) for k, (_, a, b) in plan.RATES.items()})
    return {stage: (round(per.get(stage, 0.0) / unit[stage], 5) if unit[stage] else 0.0, a, b)
            for stage, (_, a, b) in plan.RATES.items()}


def run_engine(cat: Path, out: Path, cfg, chunk_frames: int, engine: str, jobs: int) -> tuple[float, object]:
    t = time.perf_counter()
    res = annotate_catalogue(cat, out, cfg, chunk_frames=chunk_frames, engine=engine, jobs=jobs, force=True)
    return time.perf_counter() - t, res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--videos", type=int, default=2)
    ap.add_argument("--frames", type=int, default=120)
    ap.add_argument("--fps", type=float, default=6.0)
    ap.add_argument("--chunk-frames", type=int, default=60)
    ap.add_argument("--face-size", type=int, default=256)
    ap.add_argument("--stride", type=int, default=3)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--engines", default="local,ray", help="the engines to measure, e.g. ray (default local,ray)")
    ap.add_argument("--cache", default=str(Path(tempfile.gettempdir()) / "orbit-bench-catalog"))
    a = ap.parse_args()
    cache = Path(a.cache)
    cache.mkdir(parents=True, exist_ok=True)
    print(f"{platform.machine()}, {os.cpu_count()} cores, load average {os.getloadavg()}", flush=True)
    cfg = AnnotateConfig(face_size=a.face_size, stride=a.stride, workers=1)
    vids = videos(cache, a.videos, a.frames, a.fps)
    work = Path(tempfile.mkdtemp(prefix="bench-catalog-"))

    # 1. the rates: one chunk alone
    one = write_catalogue(work / "one.csv", vids[:1], end=(a.chunk_frames - 0.5) / a.fps)
    load = os.getloadavg()[0]
    c0 = children_cpu()
    wall, res = run_engine(one, work / "one", cfg, a.chunk_frames, "local", 1)
    process_cpu = children_cpu() - c0  # the worker process, from its start (imports included)
    (rec,) = res.book.videos["v0"].chunks.values()
    assert rec["status"] == "done", rec
    wall_rates = measured_rates(rec, cfg)
    busy = rec["cpu_seconds"] / rec["seconds"]  # CPU seconds per wall second of the chunk's own work
    rates = {k: (round(r * busy, 5), x, y) for k, (r, x, y) in wall_rates.items()}
    spf = plan.seconds_per_frame(cfg, rates)["total"]
    overhead = process_cpu - rec["frames"] * spf
    print(f"\n1. rates: {rec['frames']} frames, face {a.face_size}, stride {a.stride}, 1 thread; wall {wall:.1f} s, "
          f"the worker's CPU {process_cpu:.1f} s (of which the annotation {rec['cpu_seconds']:.1f} s in "
          f"{rec['seconds']:.1f} s wall: {busy:.2f} CPU per wall second); load {load:.2f} -> "
          f"{os.getloadavg()[0]:.2f}. Wall seconds per frame of each stage x {busy:.2f} = CPU seconds per frame, "
          f"at the table's reference {plan.REFERENCE['face_size']} px, stride {plan.REFERENCE['stride']}:")
    print("RATES = {\n" + "".join(f"    {k!r}: {v},\n" for k, v in rates.items()) + "}")
    print(f"CHUNK_OVERHEAD_S = {overhead:.2f}   # the worker's {process_cpu:.1f} CPU s - {rec['frames']} frames x "
          f"{spf:.4f} s/frame")

    # 2.-3. throughput and the plan
    cat = write_catalogue(work / "all.csv", vids)
    frames = a.videos * a.frames
    n_chunks = sum(len(v.chunk_frames) for v in plan.plan_catalogue(cat, cfg, chunk_frames=a.chunk_frames).videos)
    both = plan.plan_catalogue(cat, cfg, chunk_frames=a.chunk_frames, cores=(1, a.jobs), rates=rates,
                               overhead_s=overhead).hours
    cpu_total, predicted = both[1] * 3600, both[a.jobs] * 3600
    table = plan.plan_catalogue(cat, cfg, chunk_frames=a.chunk_frames, cores=(a.jobs,)).hours[a.jobs] * 3600
    print(f"\n2. {a.videos} videos x {a.frames} frames in {n_chunks} chunks of {a.chunk_frames}, --jobs {a.jobs} "
          f"--workers 1; predicted: {cpu_total:.1f} CPU s in all, {predicted:.1f} s wall on {a.jobs} cores (the rates "
          f"just measured), {table:.1f} s wall (the committed RATES table)")
    peak = [rec.get("peak_rss_mib", 0)]
    for engine in [e.strip() for e in a.engines.split(",") if e.strip()]:
        load = os.getloadavg()[0]
        t0, c0 = time.perf_counter(), children_cpu()
        if engine == "ray":
            import ray

            ray.init(address="local", num_cpus=a.jobs, include_dashboard=False, log_to_driver=False)
            start = time.perf_counter() - t0
        wall, res = run_engine(cat, work / engine, cfg, a.chunk_frames, engine, a.jobs)
        if engine == "ray":
            ray.shutdown()
            wall += start
        records = [r for v in res.book.videos.values() for r in v.chunks.values()]
        assert all(r["status"] == "done" for r in records), [r["status"] for r in records]
        peak += [r.get("peak_rss_mib", 0) for r in records]
        stage_cpu = sum(r["cpu_seconds"] for r in records)
        if engine == "local":
            cpu = children_cpu() - c0
            cpu_text = f"CPU {cpu:.1f} s, measured / predicted {cpu / cpu_total:.2f}"
        else:  # Ray's workers are not this process's children: the chunks' own CPU, without the per-chunk cost
            cpu_text = (f"CPU of the chunks' annotations {stage_cpu:.1f} s, measured / predicted "
                        f"{stage_cpu / (cpu_total - n_chunks * overhead):.2f}")
        extra = f" (of which the cluster's start {start:.1f} s)" if engine == "ray" else ""
        vs_table = wall / table if table else float("nan")
        print(f"   {engine}: {wall:.1f} s wall{extra}, {frames / wall:.2f} source frames/s, wall measured / predicted "
              f"{wall / predicted:.2f} (committed table: {vs_table:.2f}); {cpu_text}; load {load:.2f} -> "
              f"{os.getloadavg()[0]:.2f}", flush=True)

    # 4. ORBIT-sized
    print("\n4. ORBIT-sized: 77 videos x 18,000 frames (10 min at 30 fps), 2,000-frame chunks, one chunk per core:")
    for label, c in (("defaults (512 px, stride 3, cross-validation)", AnnotateConfig(workers=1)),
                     (f"{a.face_size} px, stride {a.stride}", cfg)):
        for name, r, o in (("measured rates", rates, overhead), ("committed table", None, None)):
            h = plan.predict_uniform(77, 18000, c, cores=(16, 64), rates=r, overhead_s=o)
            print(f"   {label}, {name}: {h[16]:.1f} h on 16 cores, {h[64]:.1f} h on 64 cores "
                  f"({plan.seconds_per_frame(c, r)['total']:.3f} s/frame)")
    print(f"\n5. peak memory of one worker (RSS): {max(peak):.0f} MiB")


if __name__ == "__main__":
    main()
