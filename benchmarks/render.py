"""Render benchmark: every figure and ratio below is measured in this one run.

1. Projection: frames/s of 640x360 views from a 3840x1920 RGB frame, angles
   changing every frame, for this renderer (plain bilinear and anti-aliased)
   and for py360convert.e2p (what a user would pick instead); their ratio.
2. Anti-aliasing quality: PSNR of a 120 deg view of a high-frequency pattern
   against a 4x4-supersampled reference, plain bilinear vs anti-aliased.
3. Pipeline: decode-only frames/s of a 3840x1920 H.264 source (the physical
   limit) next to decode + render + encode of one 640x360 clip through
   builder/pipeline.py (anti-aliasing off and on), and of four clips sharing
   one decode; their ratio.
4. Where the pipeline's CPU goes: CPU ms per frame of the clip's thread (render, encode)
   inside the 1-clip pipeline, and what added work costs the decoder: decode-only with
   4 and 8 CPU ms per frame of busy work beside it (arithmetic in cache, or streaming
   through memory), as a ratio to decode-only.
5. The clip encoder: x264 CPU, bytes and PSNR, plain superfast vs the builder's options.
6. Before and after the CPU-independent renderer (issue 18): CPU ms per 640x360 4:2:0
   anti-aliased frame and PSNR against the 4x4-supersampled reference, for today's renderer
   and the floating-point one it replaced (commit LEGACY_COMMIT, loaded from git into a
   temporary package: a benchmark-only reference, not part of the library); their ratio.

Usage: python benchmarks/render.py [--frames 150] [--views 60] [--rounds 3] [--only-legacy]
"""

from __future__ import annotations

import argparse
import importlib
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from orbit_builder.render.pipeline import ClipJob, render_source
from orbit_dataset.geometry.camera import (
    equirect_pixels_from_rays,
    intrinsics_from_hfov,
    pixel_grid,
    rays_from_pinhole_pixels,
    scale_intrinsics,
)
from orbit_dataset.geometry.rotations import rotation_from_ypr
from orbit_dataset.media.video import VideoReader, VideoWriter
from orbit_dataset.render.perspective import Projector, YUV420Projector, max_axis_latitude_deg
from orbit_dataset.render.source import EquirectSource

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "real360"
W, H = 3840, 1920


def source_frame() -> np.ndarray:
    """A 3840x1920 RGB panorama: the pannellum photo if ../shared is present, else noise."""
    path = SHARED / "pannellum_examplepano.jpg"
    if path.exists():
        img = cv2.cvtColor(cv2.imread(str(path)), cv2.COLOR_BGR2RGB)
        return cv2.resize(img, (W, H), interpolation=cv2.INTER_AREA)
    return np.random.default_rng(0).integers(0, 256, (H, W, 3), dtype=np.uint8)


def angles(n: int, hfov: float):
    rng = np.random.default_rng(1)
    return [(float(y), float(p), float(r), hfov) for y, p, r in
            zip(rng.uniform(-180, 180, n), rng.uniform(-30, 30, n), rng.uniform(-10, 10, n))]


def bench_projection(frame: np.ndarray, n: int, rounds: int = 3) -> dict:
    """frames/s of each renderer, ``rounds`` alternating rounds; per round also the ratio to
    py360convert measured right after it. Keeps the median of each (a burst of other load
    on the machine then moves one round, not the figure)."""
    try:
        import py360convert
    except ImportError:
        py360convert = None
    per_round: dict = {}
    src = EquirectSource(frame)
    # views look up to 30 deg up or down (angles()): the clip-wide latitude the factor is chosen for
    projs = {(hfov, aa): Projector.from_hfov(640, 360, hfov, antialias=aa, max_latitude_deg=30.0)
             for hfov in (90.0, 120.0) for aa in (False, True)}
    for proj in projs.values():
        proj.render(src, rotation_from_ypr(0, 0, 0))  # builds the shared mip levels once
    for _ in range(rounds):
        for hfov in (90.0, 120.0):
            views = angles(n, hfov)
            fps = {}
            for aa in (False, True):
                t0 = time.perf_counter()
                for y, p, r, _ in views:
                    projs[(hfov, aa)].render(src, rotation_from_ypr(y, p, r))
                fps[aa] = n / (time.perf_counter() - t0)
                per_round.setdefault(("ours", hfov, aa), []).append(fps[aa])
            if py360convert is None:
                continue
            vfov = float(np.degrees(2 * np.arctan(np.tan(np.radians(hfov / 2)) * 360 / 640)))
            m = max(5, n // 4)
            t0 = time.perf_counter()
            for y, p, r, _ in views[:m]:
                py360convert.e2p(frame, fov_deg=(hfov, vfov), u_deg=y, v_deg=p, in_rot_deg=r, out_hw=(360, 640))
            base = m / (time.perf_counter() - t0)
            per_round.setdefault(("py360convert", hfov, False), []).append(base)
            for aa in (False, True):
                per_round.setdefault(("ratio", hfov, aa), []).append(fps[aa] / base)
    return {k: float(np.median(v)) for k, v in per_round.items()}


def psnr(a, b) -> float:
    return float(10 * np.log10(255.0**2 / np.mean((a.astype(np.float64) - b) ** 2)))


def bench_aliasing(projector=Projector) -> dict:
    noise = np.random.default_rng(0).integers(0, 256, (H, W), dtype=np.uint8)
    pattern = cv2.GaussianBlur(noise, (0, 0), 0.7)
    K = intrinsics_from_hfov(640, 360, 120)
    R = rotation_from_ypr(40, 10, 2)
    Ks = scale_intrinsics(K, 4)
    uv = equirect_pixels_from_rays(rays_from_pinhole_pixels(pixel_grid(2560, 1440), Ks) @ R.T, W, H).astype(np.float32)
    big = cv2.remap(pattern, uv[..., 0], np.clip(uv[..., 1], 0, H - 1), cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
    ref = cv2.resize(big, (640, 360), interpolation=cv2.INTER_AREA)
    return {aa: psnr(projector(K, 640, 360, antialias=aa).render(pattern, R), ref) for aa in (False, True)}


def make_source(path: Path, frame: np.ndarray, n: int) -> None:
    """A 4K H.264 source like a real 360 video: the panorama drifting, with fine grain (x264 veryfast, GOP 30)."""
    rng = np.random.default_rng(2)
    with VideoWriter(path, W, H, 30, crf=20, preset="veryfast", gop=30) as w:
        for i in range(n):
            img = np.roll(frame, 3 * i, axis=1)
            grain = rng.integers(0, 8, (H // 4, W // 4, 1), dtype=np.uint8)
            w.write_rgb(cv2.add(img, cv2.resize(grain, (W, H), interpolation=cv2.INTER_NEAREST)[..., None].repeat(3, 2)))


def cpu_seconds() -> float:
    """CPU time of this process, all threads (user + system)."""
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def bench_pipeline(path: Path, n: int, tmp: Path, rounds: int) -> dict:
    """Decode-only and decode+render+encode, alternated for ``rounds`` rounds; best of each.

    Alternating and keeping the best run of each keeps a burst of other load on
    the machine from landing on one side of the ratio only.
    """
    best: dict = {}
    times = np.arange(n) / 30.0
    rot = rotation_from_ypr(np.linspace(-60, 60, n), np.linspace(-10, 10, n), 0.0)
    K = intrinsics_from_hfov(640, 360, 90)
    for _ in range(rounds):
        t0, c0 = time.perf_counter(), cpu_seconds()  # opening the file counts, as it does in render_source
        with VideoReader(path) as r:
            count = sum(1 for _ in r.frames(format="yuv420p"))
            best["decode"] = max(best.get("decode", 0.0), count / (time.perf_counter() - t0))
            best["decode_cpu"] = min(best.get("decode_cpu", 1e9), (cpu_seconds() - c0) / count)
        for aa in (False, True):
            for n_clips in (1, 4):
                jobs = [ClipJob(tmp / f"clip_{aa}_{k}.mp4", K, 640, 360, times,
                                rot @ rotation_from_ypr(90.0 * k, 0.0, 0.0), antialias=aa)
                        for k in range(n_clips)]
                t0, c0 = time.perf_counter(), cpu_seconds()
                stats = render_source(path, jobs)
                fps = stats.source_frames / (time.perf_counter() - t0)
                best[(aa, n_clips)] = max(best.get((aa, n_clips), 0.0), fps)
                cpu = (cpu_seconds() - c0) / stats.source_frames
                best[(aa, n_clips, "cpu")] = min(best.get((aa, n_clips, "cpu"), 1e9), cpu)
    return best


def bench_cpu_split(path: Path, n: int, tmp: Path) -> dict:
    """CPU ms per frame (``time.thread_time`` of the clip's thread) of rendering and of encoding,
    inside a 1-clip pipeline like :func:`render_source` (same reader, projector and writer).
    OpenCV runs single-threaded here, so that all of the rendering is in that thread (its own
    pool would do part of each remap elsewhere; the pipeline's speed is the same either way)."""
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        return _cpu_split(path, n, tmp)
    finally:
        cv2.setNumThreads(threads)


def _cpu_split(path: Path, n: int, tmp: Path) -> dict:
    times = np.arange(n) / 30.0
    rot = rotation_from_ypr(np.linspace(-60, 60, n), np.linspace(-10, 10, n), 0.0)
    K = intrinsics_from_hfov(640, 360, 90)
    job = ClipJob(tmp / "split.mp4", K, 640, 360, times, rot)
    out = {}
    for aa in (False, True):
        proj = YUV420Projector(K, 640, 360, antialias=aa, max_latitude_deg=max_axis_latitude_deg(rot))
        spent = np.zeros(2)
        with VideoReader(path) as reader, VideoWriter(job.output, 640, 360, 30, crf=job.crf, preset=job.preset,
                                                      gop=job.gop, rgb_input=False, threads=job.encoder_threads,
                                                      x264_params=job.x264_params) as writer:
            for i, frame in enumerate(reader.frames_at(times, format="yuv420p", prefetch=4)):
                t0 = time.thread_time()
                planes = proj.render(tuple(EquirectSource(p) for p in frame.data), rot[i])
                t1 = time.thread_time()
                writer.write_yuv420(*planes)
                spent += (t1 - t0, time.thread_time() - t1)
        out[aa] = spent / n * 1e3
    return out


def bench_contention(path: Path) -> dict:
    """Decode-only frames/s with 4 or 8 CPU ms of busy work per frame in the consuming thread, as a
    ratio to decode-only: arithmetic on arrays that stay in cache, or a 4 MB add streaming memory."""
    small = np.random.default_rng(0).random((48, 48)).astype(np.float32)
    big = np.random.default_rng(0).random((1024, 1024)).astype(np.float32)
    dst = np.empty_like(big)
    work = {"arithmetic": lambda: [cv2.GaussianBlur(small, (7, 7), 2.0) for _ in range(20)],
            "memory": lambda: cv2.add(big, big, dst=dst)}

    def run(kind, ms):
        t0, count = time.perf_counter(), 0
        with VideoReader(path) as r:
            for _ in r.frames(format="yuv420p", prefetch=4):
                c0 = time.thread_time()
                while kind and time.thread_time() - c0 < ms / 1e3:
                    work[kind]()
                count += 1
        return count / (time.perf_counter() - t0)

    out = {}
    for kind in work:
        for ms in (4, 8):
            base = run(None, 0)
            out[(kind, ms)] = run(kind, ms) / base
    return out


def bench_encoder(path: Path, n: int, tmp: Path) -> dict:
    """x264 CPU ms per frame (one thread), bytes and luma PSNR against the uncompressed render,
    plain superfast vs the builder's options, on one anti-aliased 640x360 clip of ``path``."""
    times = np.arange(n) / 30.0
    rot = rotation_from_ypr(np.linspace(-60, 60, n), np.linspace(-10, 10, n), 0.0)
    K = intrinsics_from_hfov(640, 360, 90)
    proj = YUV420Projector(K, 640, 360, max_latitude_deg=max_axis_latitude_deg(rot))
    with VideoReader(path) as r:
        clip = [tuple(p.copy() for p in proj.render(tuple(EquirectSource(p) for p in f.data), rot[i]))
                for i, f in enumerate(r.frames_at(times, format="yuv420p"))]
    job = ClipJob(tmp / "enc.mp4", K, 640, 360, times, rot)
    out = {}
    for name, params in (("plain superfast", ""), ("the builder's", job.x264_params)):
        c0 = time.process_time()
        with VideoWriter(job.output, 640, 360, 30, crf=job.crf, preset=job.preset, gop=job.gop, rgb_input=False,
                         threads=1, x264_params=params) as w:
            for planes in clip:
                w.write_yuv420(*planes)
        cpu = (time.process_time() - c0) / n * 1e3
        with VideoReader(job.output) as r:
            mse = np.mean([np.mean((f.data[0].astype(np.float64) - planes[0]) ** 2)
                           for f, planes in zip(r.frames(format="yuv420p"), clip)])
        out[name] = (cpu, job.output.stat().st_size, 10 * np.log10(255.0**2 / mse))
    return out


#: The last commit with the floating-point renderer (cv2.phase maps, float remap and resize).
LEGACY_COMMIT = "f55f893"
REPO = Path(__file__).resolve().parents[1]


def legacy_renderer(tmp: Path):
    """(YUV420Projector, EquirectSource, Projector) of the renderer at :data:`LEGACY_COMMIT`, from git
    into the package ``legacy_render`` under ``tmp`` (its own imports rewritten), or None without git."""
    pkg = tmp / "legacy_render"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    for name in ("maps", "perspective", "source"):
        try:
            text = subprocess.run(["git", "show", f"{LEGACY_COMMIT}:orbit_dataset/render/{name}.py"], cwd=REPO,
                                  check=True, capture_output=True, text=True).stdout
        except (OSError, subprocess.CalledProcessError):
            return None
        (pkg / f"{name}.py").write_text(text.replace("orbit_dataset.render.maps", "legacy_render.maps")
                                        .replace("orbit_dataset.render.source", "legacy_render.source"))
    sys.path.insert(0, str(tmp))
    persp = importlib.import_module("legacy_render.perspective")
    return persp.YUV420Projector, importlib.import_module("legacy_render.source").EquirectSource, persp.Projector


def bench_legacy(frame: np.ndarray, n: int, rounds: int) -> dict | None:
    """CPU ms per anti-aliased 640x360 4:2:0 frame (one OpenCV thread, ``time.thread_time``: other
    load on the machine inflates wall time, not this), new vs legacy alternated for ``rounds``
    rounds, best kept; and each one's PSNR on the section 2 pattern."""
    with tempfile.TemporaryDirectory() as d:
        legacy = legacy_renderer(Path(d))
        if legacy is None:
            return None
        OldY, OldS, OldP = legacy
        yuv = cv2.cvtColor(frame, cv2.COLOR_RGB2YUV_I420)
        planes = [yuv[:H], yuv[H : H + H // 4].reshape(H // 2, W // 2), yuv[H + H // 4 :].reshape(H // 2, W // 2)]
        views = [rotation_from_ypr(y, p, r) for y, p, r, _ in angles(n, 90.0)]
        threads = cv2.getNumThreads()
        cv2.setNumThreads(1)
        out: dict = {}
        try:
            for hfov in (60.0, 90.0, 120.0):
                K = intrinsics_from_hfov(640, 360, hfov)
                for _ in range(rounds):
                    for name, (P, S) in (("old", (OldY, OldS)), ("new", (YUV420Projector, EquirectSource))):
                        proj = P(K, 640, 360, antialias=True, max_latitude_deg=30.0)
                        srcs = [S(p) for p in planes]
                        proj.render(srcs, views[0])  # mip levels built once, as for a clip
                        t0 = time.thread_time()
                        for R in views:
                            proj.render(srcs, R)
                        ms = (time.thread_time() - t0) / len(views) * 1e3
                        out[(name, hfov)] = min(out.get((name, hfov), 1e9), ms)
        finally:
            cv2.setNumThreads(threads)
        out["psnr"] = {name: bench_aliasing(P) for name, P in (("old", OldP), ("new", Projector))}
        return out


def print_legacy(leg: dict | None, rounds: int) -> None:
    print(f"\n6. CPU-independent renderer vs the floating-point one it replaced (commit {LEGACY_COMMIT}); "
          f"640x360 4:2:0, anti-aliased, views up to 30 deg up/down, one OpenCV thread, best of {rounds} rounds")
    if leg is None:
        print("   (no git checkout: the legacy renderer cannot be loaded)")
        return
    for hfov in (60.0, 90.0, 120.0):
        o, n = leg[("old", hfov)], leg[("new", hfov)]
        print(f"   HFOV {hfov:3.0f}: float {o:5.2f} CPU ms/frame, CPU-independent {n:5.2f}: {n / o:.2f}x the time")
    for name, label in (("old", "float          "), ("new", "CPU-independent")):
        p = leg["psnr"][name]
        print(f"   {label} 120 deg pattern vs 4x4 reference: bilinear {p[False]:5.2f} dB, anti-aliased {p[True]:5.2f} dB")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=150, help="frames of the 4K source video (default 150)")
    ap.add_argument("--views", type=int, default=60, help="views per projection measurement (default 60)")
    ap.add_argument("--rounds", type=int, default=3, help="alternating pipeline rounds, best kept (default 3)")
    ap.add_argument("--only-legacy", action="store_true", help="run section 6 only (before/after issue 18)")
    args = ap.parse_args()

    frame = source_frame()
    if args.only_legacy:
        print_legacy(bench_legacy(frame, args.views, args.rounds), args.rounds)
        return
    print(f"source frame {W}x{H}; output 640x360; OpenCV threads {cv2.getNumThreads()}")
    proj = bench_projection(frame, args.views, args.rounds)
    print(f"\n1. Projection, frames/s (angles change every frame; median of {args.rounds} alternating rounds,")
    print("   the ratio taken within each round)")
    for hfov in (90.0, 120.0):
        base = proj.get(("py360convert", hfov, False))
        for aa in (False, True):
            fps = proj[("ours", hfov, aa)]
            ratio = f"  {proj[('ratio', hfov, aa)]:5.1f}x py360convert" if base else ""
            print(f"   ours {'anti-aliased' if aa else 'bilinear    '} HFOV {hfov:3.0f}: {fps:7.1f}{ratio}")
        if base:
            print(f"   py360convert.e2p       HFOV {hfov:3.0f}: {base:7.1f}")

    aa = bench_aliasing()
    print("\n2. 120 deg view of a high-frequency pattern vs a 4x4-supersampled reference")
    print(f"   bilinear     PSNR {aa[False]:5.1f} dB")
    print(f"   anti-aliased PSNR {aa[True]:5.1f} dB")

    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        src = tmp / "src4k.mp4"
        t0 = time.perf_counter()
        make_source(src, frame, args.frames)
        print(f"\n3. Pipeline on a {args.frames}-frame 3840x1920 H.264 source "
              f"({src.stat().st_size * 8 / (args.frames / 30) / 1e6:.0f} Mb/s, made in {time.perf_counter() - t0:.0f} s)")
        pipe = bench_pipeline(src, args.frames, tmp, args.rounds)
        split = bench_cpu_split(src, args.frames, tmp)
        cont = bench_contention(src)
        enc = bench_encoder(src, args.frames, tmp)
    dec = pipe["decode"]
    job = ClipJob(Path("x.mp4"), np.eye(3), 2, 2, [0.0], np.eye(3)[None])
    print(f"   (best of {args.rounds} alternating rounds; 640x360 clips, HFOV 90, the builder's encoder: "
          f"x264 {job.preset} crf {job.crf}, {job.x264_params})")
    dcpu = pipe["decode_cpu"] * 1e3
    print(f"   decode only (open + YUV planes)           {dec:6.1f} source frames/s, {dcpu:5.1f} CPU ms/frame")
    for flag in (False, True):
        for n_clips in (1, 4):
            fps = pipe[(flag, n_clips)]
            cpu = pipe[(flag, n_clips, "cpu")] * 1e3
            label = "anti-aliased" if flag else "bilinear    "
            print(f"   decode+render+encode, {n_clips} clip{'s' if n_clips > 1 else ' '}, {label} {fps:6.1f} "
                  f"source frames/s = {fps / dec:.2f}x decode-only ({fps * n_clips:5.1f} clip frames/s); "
                  f"{cpu:5.1f} CPU ms/frame = {dcpu / cpu:.2f}x decode-only")
    print("   (the CPU ratio is what the pipeline costs over decoding; wall-clock ratios also move with other load)")

    print("\n4. Where the pipeline's CPU goes (1 clip, HFOV 90; CPU ms per frame of the clip's thread)")
    for flag, (render, encode) in split.items():
        print(f"   {'anti-aliased' if flag else 'bilinear    '}: render {render:4.1f} + encode {encode:4.1f} = "
              f"{render + encode:4.1f} CPU ms")
    print("   decode-only with busy work beside it, as a ratio to decode-only (each measured in turn):")
    for kind in ("arithmetic", "memory"):
        r4, r8 = cont[(kind, 4)], cont[(kind, 8)]
        print(f"   {kind:10s}: 4 ms {r4:.3f}x, 8 ms {r8:.3f}x ({(r4 - r8) / 4:.3f}x per added CPU ms)")

    print("\n5. The clip encoder (x264 superfast crf 20, one thread; one anti-aliased 640x360 clip)")
    (c0, b0, p0), (c1, b1, p1) = enc["plain superfast"], enc["the builder's"]
    for name, (cpu, size, db) in enc.items():
        print(f"   {name:16s}: {cpu:4.2f} CPU ms/frame, {size / 1e6:5.2f} MB, luma PSNR {db:5.2f} dB vs the render")
    print(f"   the builder's options: {1 - c1 / c0:.0%} less CPU, {b1 / b0 - 1:+.0%} bytes, {p1 - p0:+.2f} dB")
    print_legacy(bench_legacy(frame, args.views, args.rounds), args.rounds)


if __name__ == "__main__":
    main()
