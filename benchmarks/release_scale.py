"""Release-scale benchmark: per-frame costs of this machine, a calibrated build prediction, and
clips spread over a long source against the same clips packed together.

Every figure is measured in this one run (sizes are small so that it runs in ~10 min on 2 cores):

1. Codecs PyAV's bundled FFmpeg can encode and decode here (H.264, VP9, AV1).
2. Decode cost per frame at 1920x960, 3840x1920 and 5760x2880 for each codec available, on
   sources rendered with PyAV from ``shared/data/real360/pannellum_examplepano.jpg`` rotating
   0.5 deg per frame (24 frames, 12 at 5760; keyframe every 12 frames), decoded as 4:2:0
   planes (what the pipeline does). Peak RSS of the process is printed after it.
3. skip_frame=NONREF (non-reference frames skipped) on H.264 with B-frames: frames delivered
   and time, against decoding every frame.
4. Spread vs packed: two 45-frame clips at 1 s and 53 s of a 60 s 960x480 source (keyframe
   every 30 frames) against the same clips at 1 s and 2.5 s, rendered with the decode plan
   (and, for reference, without it): wall time ratio and frames decoded.
5. Calibration and validation: a calibration release (2 sources, 10 s, clips packed) is
   authored and built; the per-clip-frame cost is fitted so that the prediction of
   :mod:`orbit_builder.assemble.plan` equals its measured wall time; the costs are saved
   (``~/.cache/orbit/build_costs.json`` or ``$ORBIT_BUILD_COSTS``); then a validation release
   (3 sources of 30 s, 2 clips each spread over them, keyframe every 30 frames) is predicted,
   built and compared; the peak RSS of a build worker (validation release rebuilt from a fresh
   interpreter with 2 workers); ``orbit build mini --plan`` against a measured build of mini; and
   the predicted full-ORBIT build time on 2, 16 and 64 cores (assumptions in :func:`full_orbit`).

Usage: python benchmarks/release_scale.py [--quick] [--costs PATH]
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import tempfile
import time
from pathlib import Path

import av
import cv2
import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from orbit_builder.assemble.plan import Costs, plan_build  # noqa: E402
from orbit_builder.render.pipeline import ClipJob, render_source  # noqa: E402
from orbit_dataset.geometry.camera import intrinsics_from_hfov  # noqa: E402
from orbit_dataset.geometry.rotations import rotation_from_ypr  # noqa: E402
from orbit_dataset.media.video import VideoReader  # noqa: E402
from tests.support.storage_media import kept_scheduling  # noqa: E402

PANO = REPO.parent / "shared" / "data" / "real360" / "pannellum_examplepano.jpg"
ENCODERS = {"h264": ("libx264", {"preset": "ultrafast", "crf": "23"}, ".mp4"),
            "vp9": ("libvpx-vp9", {"deadline": "realtime", "cpu-used": "8", "crf": "35", "b": "0"}, ".webm"),
            "av1": ("libsvtav1", {"preset": "12", "crf": "40"}, ".mkv")}


def rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def panorama(width: int) -> np.ndarray:
    img = cv2.imread(str(PANO))[:, :, ::-1]
    return cv2.resize(img, (width, width // 2), interpolation=cv2.INTER_AREA)


def write_source(path: Path, codec: str, width: int, n: int, *, gop: int, fps: int = 30,
                 deg_per_frame: float = 0.5, bframes: bool = False) -> Path:
    """The panorama rotating ``deg_per_frame`` about the vertical axis, a keyframe every ``gop`` frames."""
    name, opts, _ = ENCODERS[codec]
    pano = panorama(width)
    shift = width * deg_per_frame / 360.0
    # SVT-AV1 raises the calling thread to real-time priority when run as root: keep ours
    with kept_scheduling(), av.open(str(path), "w") as c:
        s = c.add_stream(name, rate=fps)
        s.width, s.height, s.pix_fmt = width, width // 2, "yuv420p"
        opts = dict(opts)
        if codec == "h264":
            opts["x264-params"] = f"keyint={gop}:min-keyint={gop}:scenecut=0" + ("" if bframes else ":bframes=0")
            if bframes:  # ultrafast has no B-frames at all
                opts.update({"preset": "veryfast", "x264-params": opts["x264-params"] + ":bframes=3:b-pyramid=none"})
        elif codec == "vp9":
            opts.update({"g": str(gop), "keyint_min": str(gop)})
        else:
            opts.update({"g": str(gop)})
        s.options = opts
        s.codec_context.gop_size = gop
        for i in range(n):
            img = np.roll(pano, int(round(i * shift)), axis=1)
            for p in s.encode(av.VideoFrame.from_ndarray(img, format="rgb24")):
                c.mux(p)
        for p in s.encode(None):
            c.mux(p)
    return path


def decode_ms(path: Path) -> tuple[float, float, int]:
    """(wall ms per frame, CPU ms per frame, frames) decoding ``path`` to 4:2:0 planes."""
    t0, c0 = time.perf_counter(), time.process_time()
    with VideoReader(path) as r:
        n = sum(1 for _ in r.frames(format="yuv420p"))
    return (time.perf_counter() - t0) * 1e3 / n, (time.process_time() - c0) * 1e3 / n, n


def section_codecs() -> dict:
    have = {}
    for codec, (enc, _, _) in ENCODERS.items():
        dec = {"h264": "h264", "vp9": "vp9", "av1": "libdav1d"}[codec]
        ok = []
        for name, mode in ((enc, "w"), (dec, "r")):
            try:
                av.codec.Codec(name, mode)
                ok.append(True)
            except Exception:  # noqa: BLE001 - not built into this FFmpeg
                ok.append(False)
        have[codec] = all(ok)
        print(f"  {codec}: encoder {enc} {'yes' if ok[0] else 'NO'}, decoder {dec} {'yes' if ok[1] else 'NO'}")
    for name in ("libaom-av1", "librav1e"):
        try:
            av.codec.Codec(name, "w")
            print(f"  {name}: yes")
        except Exception:  # noqa: BLE001
            print(f"  {name}: not available")
    return have


def section_decode(work: Path, have: dict, quick: bool) -> dict:
    per_mpx: dict = {}
    widths = (1920, 3840) if quick else (1920, 3840, 5760)
    for codec in (c for c in ENCODERS if have[c]):
        vals = []
        for w in widths:
            n = 12 if w >= 5760 else 24
            path = write_source(work / f"dec-{codec}-{w}{ENCODERS[codec][2]}", codec, w, n, gop=12)
            wall, cpu, got = decode_ms(path)
            mpx = w * (w // 2) / 1e6
            vals.append(cpu / mpx)
            print(f"  {codec} {w}x{w // 2}: {wall:.1f} ms/frame wall, {cpu:.1f} ms CPU ({got} frames, "
                  f"{1e3 / wall:.1f} fps); peak RSS so far {rss_mib():.0f} MiB")
        per_mpx[codec] = float(np.median(vals))
    return per_mpx


def section_skip_frame(work: Path) -> None:
    path = write_source(work / "skip.mp4", "h264", 1920, 60, gop=30, bframes=True)
    for mode in ("DEFAULT", "NONREF"):
        with av.open(str(path)) as c:
            s = c.streams.video[0]
            s.thread_type = "AUTO"
            s.codec_context.skip_frame = mode
            t0 = time.perf_counter()
            n = sum(1 for _ in c.decode(s))
            print(f"  skip_frame={mode}: {n} of 60 frames delivered in {time.perf_counter() - t0:.2f} s")
    print("  NONREF drops the B-frames themselves: a clip taking every k-th frame needs some of them, so the "
          "output would change; not used (every frame the plan reaches is decoded)")


def section_spread(work: Path) -> None:
    src = write_source(work / "long.mp4", "h264", 960, 1800, gop=30)
    K = intrinsics_from_hfov(320, 180, 90)

    def jobs(starts, folder):
        folder.mkdir(exist_ok=True)
        return [ClipJob(folder / f"c{k}.mp4", K, 320, 180, (s + np.arange(45)) / 30,
                        rotation_from_ypr(np.linspace(0, 30, 45), 0, 0)) for k, s in enumerate(starts)]

    rows = {}
    for name, starts, plan in (("packed", (30, 75), True), ("spread", (30, 1590), True),
                               ("spread, no plan", (30, 1590), False)):
        t0 = time.perf_counter()
        st = render_source(src, jobs(starts, work / name.replace(" ", "").replace(",", "")), decode_plan=plan)
        rows[name] = time.perf_counter() - t0
        print(f"  {name}: {rows[name]:.2f} s, {st.source_frames} frames matched, {st.decoded_frames} decoded")
    print(f"  spread / packed = {rows['spread'] / rows['packed']:.2f}x (no plan: "
          f"{rows['spread, no plan'] / rows['packed']:.2f}x)")


def make_release(work: Path, name: str, n_sources: int, seconds: int, starts, width: int = 1280,
                 gop: int = 30):
    from orbit_builder.authoring.author import author_release
    from orbit_builder.authoring.plan import ClipRequest, SourceInput

    videos = work / f"{name}-videos"
    videos.mkdir(exist_ok=True)
    sources, clips = [], []
    fps = 30
    for k in range(n_sources):
        sid = f"{name}-s{k}"
        n = seconds * fps
        write_source(videos / f"{sid}.mp4", "h264", width, n, gop=gop, deg_per_frame=0.5 + 0.1 * k)
        t = np.arange(n) / fps
        w = np.repeat(np.eye(4)[None], n, axis=0)
        yaw = np.radians((0.5 + 0.1 * k) * np.arange(n))
        w[:, 0, 0], w[:, 0, 2], w[:, 2, 0], w[:, 2, 2] = np.cos(yaw), np.sin(yaw), -np.sin(yaw), np.cos(yaw)
        w[:, 0, 3] = 0.01 * np.arange(n)
        sources.append(SourceInput(id=sid, url=f"https://example.invalid/{sid}.mp4", license="CC-BY-4.0",
                                   attribution="pannellum example panorama", timestamps=t, world_from_rig=w,
                                   video=videos / f"{sid}.mp4"))
        clips += [ClipRequest(id=f"{sid}-c{j}", source_id=sid, start_s=s, n_frames=45, frame_format="16:9-landscape")
                  for j, s in enumerate(starts)]
    rel = author_release(name, sources, clips, master_seed=7, out=work / name, local_dir=videos,
                         cache_dir=work / f"{name}-cache")
    return rel, videos


def timed_build(rel, work: Path, videos: Path) -> float:
    from orbit_builder.assemble.runner import build

    t0 = time.perf_counter()
    rep = build(rel, work / f"{rel.name}-out", local_dir=videos, cache_dir=work / f"{rel.name}-bcache")
    assert rep.ok, rep.summary()
    return time.perf_counter() - t0


def section_calibrate(work: Path, per_mpx: dict, costs_path) -> None:
    costs = Costs(decode_ms_per_mpx=dict(per_mpx), measured_on="benchmarks/release_scale.py on this machine")
    cal, cal_videos = make_release(work, "cal", 2, 10, (1.0, 3.0))
    measured = timed_build(cal, work, cal_videos)
    # fit the clip-frame costs (project + encode + verify, kept in their default proportions)
    kf = 30 / 30  # make_release's keyframe interval: gop 30 at 30 fps
    base = plan_build(cal, costs=costs, keyframe_interval_s=kf).predicted_s
    lo, hi = 0.05, 20.0
    for _ in range(40):
        mid = (lo + hi) / 2
        c = Costs(**{**costs.__dict__, "project_ms_per_out_mpx": costs.project_ms_per_out_mpx * mid,
                     "encode_ms_per_out_mpx": costs.encode_ms_per_out_mpx * mid,
                     "verify_ms_per_out_mpx": costs.verify_ms_per_out_mpx * mid})
        lo, hi = (mid, hi) if plan_build(cal, costs=c, keyframe_interval_s=kf).predicted_s < measured else (lo, mid)
    costs = c
    print(f"  calibration release (2 x 10 s 1280x640, 4 clips of 45 frames): measured {measured:.1f} s, "
          f"default-cost prediction {base:.1f} s; clip-frame costs scaled x{mid:.2f}")
    print(f"  costs saved to {costs.save(costs_path)}")
    val, val_videos = make_release(work, "val", 3, 30, (1.0, 26.0))
    plan = plan_build(val, costs=costs, keyframe_interval_s=kf)
    measured = timed_build(val, work, val_videos)
    print(f"  {worker_memory(work)}")
    print(f"  validation release (3 x 30 s 1280x640, keyframe every 30 frames, 2 clips of 45 frames per source "
          f"at 1 s and 26 s): predicted {plan.predicted_s:.1f} s, measured {measured:.1f} s "
          f"({100 * (plan.predicted_s / measured - 1):+.0f} %); {plan.frames_decoded} frames to decode predicted")
    from orbit_dataset.release import load_release

    mini = load_release("mini")
    mplan = plan_build(mini, costs=costs)
    t0 = time.perf_counter()
    from orbit_builder.assemble.runner import build

    rep = build(mini, work / "mini-out", cache_dir=work / "mini-cache")
    assert rep.ok, rep.summary()
    mini_s = time.perf_counter() - t0
    print(f"  orbit build mini: --plan predicted {mplan.predicted_s:.1f} s ({mplan.frames_decoded} frames to decode), "
          f"measured {mini_s:.1f} s ({100 * (mplan.predicted_s / mini_s - 1):+.0f} %)")
    for cores in (2, 16, 64):
        print(f"  full ORBIT on {cores} cores: {full_orbit(costs, cores) / 60:.0f} min")


def worker_memory(work: Path) -> str:
    """Peak RSS of one build worker, rebuilding the validation release with --workers 1 from a fresh,
    small interpreter (a worker forked from this process would count its pages; --workers 1 has no worker process)."""
    import subprocess

    code = ("import resource, sys\n"
            "from orbit_builder.assemble.runner import build\n"
            "from orbit_dataset.release import load_release\n"
            "w = sys.argv[1]\n"
            "rep = build(load_release(w + '/val'), w + '/val-mem-out', local_dir=w + '/val-videos', "
            "cache_dir=w + '/val-mem-cache', workers=2)\n"
            "assert rep.ok\n"
            "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, "
            "resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024)\n")
    out = subprocess.run([sys.executable, "-c", code, str(work)], cwd=REPO, capture_output=True, text=True,
                         check=True).stdout.split()
    # (the driver's own figure is not printed: Linux carries a parent's peak RSS across fork + exec)
    return (f"peak RSS of a build worker, validation release rebuilt with --workers 2: largest worker process "
            f"{float(out[-1]):.0f} MiB (1280x640 sources)")


def full_orbit(costs: Costs, cores: int) -> float:
    """77 sources (5 min each, 30 fps: 3840x1920 H.264 x 40, 5760x2880 VP9 x 20, AV1 3840x1920 x 17),
    308 clips (4 per source, 400 frames each at 640x360), keyframe every 2 s."""
    from orbit_builder.assemble.plan import makespan

    groups = []
    for k in range(77):
        codec, w = ("h264", 3840) if k < 40 else (("vp9", 5760) if k < 60 else ("av1", 3840))
        frames = 4 * (400 + 60)  # each clip's frames plus the run-up from its keyframe
        core_ms = frames * costs.decode_ms(codec, w, w // 2) + 4 * costs.seek_ms + 4 * 400 * 0.2304 * (
            costs.project_ms_per_out_mpx + costs.encode_ms_per_out_mpx + costs.verify_ms_per_out_mpx)
        groups.append(core_ms / 1000 + costs.source_overhead_s)
    return makespan(groups, cores, min(cores, 77), costs.group_parallelism)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="no 5760 decode, no calibration/validation builds")
    ap.add_argument("--costs", default=None, help="where to save the calibrated costs")
    args = ap.parse_args(argv)
    work = Path(tempfile.mkdtemp(prefix="orbit-release-scale-"))
    print(f"release_scale benchmark, {time.strftime('%Y-%m-%d')}, work folder {work}")
    print("1. codecs"); have = section_codecs()
    print("2. decode cost"); per_mpx = section_decode(work, have, args.quick)
    print(f"  CPU ms per megapixel: {json.dumps({k: round(v, 2) for k, v in per_mpx.items()})}")
    print("3. skip_frame"); section_skip_frame(work)
    print("4. spread vs packed"); section_spread(work)
    if not args.quick:
        print("5. calibration and validation"); section_calibrate(work, per_mpx, args.costs)
    print(f"peak RSS of this process: {rss_mib():.0f} MiB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
