"""Benchmark ``orbit show`` on a long clip: write the rerun recording of a 10,000-frame clip (ground
truth, frustums textured with frames decoded from a real H.264 video, two predictions with
per-frame errors) with the default decimation (at most 500 frustums), and the same clip with a
frustum on every frame, in one run; prints both times, their ratio and the file sizes.

    python benchmarks/show.py [--frames 10000] [--size 320x180]

Target (issue 24): the decimated recording within 30 s. The video is encoded outside the timed
region; the timed region is what ``orbit show`` does after reading the release: decode the frustum
frames, JPEG them, log everything, write the file.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from orbit_dataset.dataset.frames import decode_frames  # noqa: E402
from orbit_dataset.evaluation.scoring import ClipMetrics  # noqa: E402
from orbit_dataset.media.video import VideoWriter  # noqa: E402
from orbit_dataset.viewer.recording import write_clip_recording  # noqa: E402
from orbit_dataset.viewer.scene import MAX_FRUSTUMS, ClipScene, PredictionTrack, frustum_indices  # noqa: E402

FPS = 30.0


def clip(n: int):
    t = np.arange(n) / FPS
    gt = np.tile(np.eye(4), (n, 1, 1))
    a = t / 30
    gt[:, 0, 3], gt[:, 2, 3] = 40 * np.cos(a), 40 * np.sin(a)
    gt[:, 0, 0], gt[:, 0, 2], gt[:, 2, 0], gt[:, 2, 2] = np.cos(a), np.sin(a), -np.sin(a), np.cos(a)
    return t, gt


def tracks(gt: np.ndarray, rng) -> list:
    out = []
    for name, sigma in (("accurate", 0.01), ("drifting", 0.3)):
        est = gt.copy()
        est[:, :3, 3] += np.cumsum(rng.normal(scale=sigma / 30, size=(len(gt), 3)), axis=0)
        err = np.linalg.norm(est[:, :3, 3] - gt[:, :3, 3], axis=1)
        ate = float(np.sqrt(np.mean(err ** 2)))
        m = ClipMetrics("long", name, True, ate=ate, failed=ate > 0.4, reasons=("ate>0.4",) if ate > 0.4 else (),
                        n_frames=len(gt), n_estimated=len(gt))
        est_mask = np.ones(len(gt), bool)
        est_mask[::97] = False
        out.append(PredictionTrack(name, "-", "scored", m, np.arange(len(gt)), poses=est, estimated=est_mask,
                                   errors=err, scale=1.0))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=10_000)
    ap.add_argument("--size", default="320x180")
    args = ap.parse_args()
    w, h = map(int, args.size.split("x"))
    work = Path(tempfile.mkdtemp(prefix="orbit-bench-show-"))
    video = work / "long.mp4"
    y, x = np.mgrid[0:h, 0:w]
    with VideoWriter(video, w, h, FPS) as vw:
        for i in range(args.frames):
            vw.write_rgb(np.stack([(x + i) % 256, (y * 2 + i // 4) % 256, np.full_like(x, i % 256)], -1).astype(np.uint8))
    t, gt = clip(args.frames)
    K = np.array([[w / 2, 0, (w - 1) / 2], [0, w / 2, (h - 1) / 2], [0, 0, 1.0]])
    preds = tracks(gt, np.random.default_rng(0))
    times, sizes = {}, {}
    for label, frustums in (("decimated", frustum_indices(args.frames)), ("every frame", np.arange(args.frames))):
        start = time.perf_counter()
        scene = ClipScene("long", "bench", FPS, t, gt, K, w, h, frustums=frustums, predictions=preds,
                          frames=lambda idx: decode_frames(video, np.asarray(idx) / FPS, FPS))
        path = write_clip_recording(scene, work / f"{label.replace(' ', '_')}.rrd")
        times[label], sizes[label] = time.perf_counter() - start, path.stat().st_size
        print(f"{label:12s}: {len(frustums):6d} frustums, {times[label]:6.2f} s, {sizes[label] / 1e6:7.1f} MB")
    print(f"{args.frames} frames at {w}x{h}: decimated (<= {MAX_FRUSTUMS} frustums) within 30 s: "
          f"{'yes' if times['decimated'] <= 30 else 'NO'}; every-frame / decimated time "
          f"{times['every frame'] / times['decimated']:.1f}x, size {sizes['every frame'] / sizes['decimated']:.1f}x")


if __name__ == "__main__":
    main()
