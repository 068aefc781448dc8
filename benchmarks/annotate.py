"""Seconds per source frame of each `orbit annotate` stage, side by side with a plain 4-face rig run.

Plain (the issue's reference): rig SfM on every frame (stride 1), no registration, no
cross-validation. Annotate: keyframes every --stride frames, the rest registered against the
model, plus cross-validation. Both on the same synthetic street; prints seconds per source frame
per stage, the median relative rotation error vs the exact GT, and the ratio of the totals.

    .venv/bin/python benchmarks/annotate.py --frames 90 --face-size 512 --stride 3
"""

from __future__ import annotations

import argparse
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

from orbit_builder.annotate.pipeline import annotate
from orbit_dataset.synthetic import parse_synthetic_url, trajectory
from orbit_dataset.trajectories.files import read_trajectory

STAGES = ("cut_faces", "features", "matching", "mapping", "registration", "gravity_scale", "cross_validation")


def _rre(url: str, tum: Path) -> float:
    t, w = trajectory(parse_synthetic_url(url))
    traj = read_trajectory(tum)
    G = w[[int(np.argmin(np.abs(t - s))) for s in traj.timestamps]]
    E = traj.poses
    rel = [(G[i, :3, :3].T @ G[i + 1, :3, :3]).T @ (E[i, :3, :3].T @ E[i + 1, :3, :3]) for i in range(len(G) - 1)]
    return float(np.median([np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1))) for R in rel]))


def run(url: str, out: Path, **kw) -> tuple[dict, float, float]:
    t = time.perf_counter()
    res = annotate(url, out, **kw)
    wall = time.perf_counter() - t
    return res.report["seconds_per_frame"], wall / res.report["range"]["frames"], _rre(url, out / "trajectory.tum")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=90)
    ap.add_argument("--face-size", type=int, default=512)
    ap.add_argument("--stride", type=int, default=3)
    ap.add_argument("--workers", type=int, default=-1)
    ap.add_argument("--skip-plain", action="store_true")
    a = ap.parse_args()
    url = f"synthetic://bench?seed=7&w=2048&h=1024&fps=30&frames={a.frames}&tags=none"
    print(f"{platform.machine()}, {platform.processor() or '?'}; {url}; face {a.face_size}px")
    with tempfile.TemporaryDirectory() as tmp:
        rows = {}
        if not a.skip_plain:
            rows["plain (stride 1, no registration, no cross-validation)"] = run(
                url, Path(tmp) / "plain", stride=1, face_size=a.face_size, workers=a.workers, cross_validation=False)
        rows[f"annotate (stride {a.stride})"] = run(url, Path(tmp) / "ann", stride=a.stride, face_size=a.face_size,
                                                    workers=a.workers)
    for name, (per, total, rre) in rows.items():
        print(f"{name}: {total:.2f} s/frame, median relative rotation error {rre:.4f} deg")
        print("   " + ", ".join(f"{s} {per.get(s, 0.0):.2f}" for s in STAGES))
    if len(rows) == 2:
        (p, a_) = list(rows.values())
        print(f"plain / annotate total: {p[1] / a_[1]:.2f}x")


if __name__ == "__main__":
    main()
