"""Seconds per source frame of each `orbit annotate` stage, side by side with a plain 4-face rig run.

Plain (the issue's reference): rig SfM on every frame (stride 1), no registration, no
cross-validation. Annotate: keyframes every --stride frames, the rest tracked / registered against
the model, plus cross-validation. Both on the same synthetic street; prints seconds per source frame
per stage, the median relative rotation error vs the exact GT, and the ratio of the totals.

The street is first encoded to an H.264 file (crf 12, cached in --cache) and both runs annotate that
file, as a user annotates a video: ``source_frames`` is then decoding, not the synthetic world's ray
caster (0.3 s per 2048x1024 frame, which ``--source synthetic`` measures instead).

    .venv/bin/python benchmarks/annotate.py --frames 90 --face-size 512 --stride 3
    .venv/bin/python benchmarks/annotate.py --real-only --real-face-size 384 --real-stride 1

``--real`` / ``--real-only``: also (only) annotate the real clip
``shared/data/real360/valiant360_overpass-clip.mp4`` (first ``--real-end`` seconds, no
cross-validation) and print what it reaches (registered fraction, segments, reprojection).
"""

from __future__ import annotations

import argparse
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

from orbit_builder.annotate.pipeline import annotate
from orbit_dataset.errors import SfmError
from orbit_dataset.synthetic import parse_synthetic_url, trajectory
from orbit_dataset.synthetic.video import render_video
from orbit_dataset.trajectories.files import read_trajectory

STAGES = ("fetch", "source_frames", "cut_faces", "features", "matching", "mapping", "registration", "gravity_scale", "cross_validation")


def _rre(url: str, tum: Path) -> float:
    t, w = trajectory(parse_synthetic_url(url))
    traj = read_trajectory(tum)
    G = w[[int(np.argmin(np.abs(t - s))) for s in traj.timestamps]]
    E = traj.poses
    rel = [(G[i, :3, :3].T @ G[i + 1, :3, :3]).T @ (E[i, :3, :3].T @ E[i + 1, :3, :3]) for i in range(len(G) - 1)]
    return float(np.median([np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1))) for R in rel]))


def run(url: str, video: str, out: Path, **kw) -> tuple[dict, float, float]:
    t = time.perf_counter()
    res = annotate(video, out, **kw)
    wall = time.perf_counter() - t
    row = res.report["seconds_per_frame"], wall / res.report["range"]["frames"], _rre(url, out / "trajectory.tum")
    rep = res.report
    cross = {k: v.get("passed") for k, v in rep["cross_validation"].items()}
    regs = [s["registration"] for s in rep["segments"]]
    print(f"   done: {row[1]:.2f} s/frame, rre {row[2]:.4f} deg; registered fraction {rep['registered_fraction']:.3f}, "
          f"{len(rep['segments'])} segment(s), tracked {sum(r['tracked'] for r in regs)}, SIFT-matched "
          f"{sum(r['sift_matched'] for r in regs)}; cross-validation passed: {cross or 'not run'}", flush=True)
    return row


def real(face_size: int, stride: int, end: float, workers: int, upsample: bool | None = None) -> None:
    video = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "real360" / "valiant360_overpass-clip.mp4"
    print(f"real clip {video.name}, first {end} s, {face_size} px faces, stride {stride}, upsample {upsample}",
          flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        try:
            rep = annotate(str(video), Path(tmp) / "real", stride=stride, face_size=face_size, workers=workers,
                           end=end, cross_validation=False, upsample=upsample).report
        except SfmError as exc:
            print(f"   SfmError after {time.perf_counter() - t:.0f} s: {exc}")
            return
        wall = time.perf_counter() - t
    segs = ", ".join(f"{s['start_s']:.3f}-{s['end_s']:.3f} s ({s['n_frames']} frames, {s['n_interpolated']} interp., "
                     f"{s['num_points3D']} points)" for s in rep["segments"])
    print(f"   {wall:.0f} s; {rep['range']['frames']} frames; registered fraction {rep['registered_fraction']:.3f} "
          f"(keyframes in models {rep['keyframe_registered_fraction']:.3f}); mean reprojection "
          f"{rep['mean_reprojection_px']:.3f} px; gravity {rep['gravity']['method']}; segments: {segs}", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=90)
    ap.add_argument("--face-size", type=int, default=512)
    ap.add_argument("--stride", type=int, default=3)
    ap.add_argument("--workers", type=int, default=-1)
    ap.add_argument("--skip-plain", action="store_true")
    ap.add_argument("--source", choices=("file", "synthetic"), default="file",
                    help="annotate the street encoded to a file (default) or the synthetic:// URL itself")
    ap.add_argument("--cache", type=Path, default=Path(tempfile.gettempdir()) / "orbit-bench-annotate",
                    help="where the encoded street is kept between runs")
    ap.add_argument("--real", action="store_true", help="also annotate the real clip")
    ap.add_argument("--real-only", action="store_true", help="only annotate the real clip")
    ap.add_argument("--real-face-size", type=int, default=384)
    ap.add_argument("--real-stride", type=int, default=1)
    ap.add_argument("--real-end", type=float, default=2.0)
    ap.add_argument("--real-upsample", choices=("auto", "on", "off"), default="auto",
                    help="SIFT on 2x-upsampled faces for the real clip (auto: below 384 px)")
    a = ap.parse_args()
    if a.real or a.real_only:
        real(a.real_face_size, a.real_stride, a.real_end, a.workers,
             {"auto": None, "on": True, "off": False}[a.real_upsample])
        if a.real_only:
            return
    url = f"synthetic://bench?seed=7&w=2048&h=1024&fps=30&frames={a.frames}&tags=none"
    video = url
    if a.source == "file":
        a.cache.mkdir(parents=True, exist_ok=True)
        path = a.cache / f"street-{a.frames}.mp4"
        if not path.is_file():
            print(f"encoding the street to {path} (once)", flush=True)
            render_video(url, path.with_suffix(".part.mp4"), crf=12, gop=30)
            path.with_suffix(".part.mp4").replace(path)
        video = str(path)
    print(f"{platform.machine()}, {platform.processor() or '?'}; {url} ({a.source}); face {a.face_size}px")
    with tempfile.TemporaryDirectory() as tmp:
        rows = {}
        if not a.skip_plain:
            rows["plain (stride 1, no registration, no cross-validation)"] = run(
                url, video, Path(tmp) / "plain", stride=1, face_size=a.face_size, workers=a.workers,
                cross_validation=False, upsample=True)  # COLMAP's default SIFT, as the reference
        rows[f"annotate (stride {a.stride})"] = run(url, video, Path(tmp) / "ann", stride=a.stride,
                                                    face_size=a.face_size, workers=a.workers)
    for name, (per, total, rre) in rows.items():
        print(f"{name}: {total:.2f} s/frame, median relative rotation error {rre:.4f} deg")
        print("   " + ", ".join(f"{s} {per.get(s, 0.0):.2f}" for s in STAGES)
              + f"; all but source_frames {total - per.get('source_frames', 0.0):.2f}")
    if len(rows) == 2:
        (p, a_) = list(rows.values())
        print(f"plain / annotate total: {p[1] / a_[1]:.2f}x")


if __name__ == "__main__":
    main()
