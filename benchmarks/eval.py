"""Benchmark the evaluation core: 300 clips x 1000 frames x 6 methods.

Synthetic ground truths (smooth, turning camera paths) and six synthetic
"methods" with different behaviours (accurate, monocular scale, drifting, frame
dropping like COLMAP, frequent total failure, a feed-forward-like noisy one with
an occasional constant output) are made here, outside the timed region. The timed
region is what ``orbit eval`` does after reading files: validate every
prediction (``Trajectory``), ``evaluate_clip`` (association, fill rule, Sim(3)
alignment, ATE / RPE-t / RPE-r and evo's RPE), then Table 1, Table 2 and the
ATE-threshold sweep.

    python benchmarks/eval.py [--clips 300] [--frames 1000] [--methods 6] [--repeat 1]

Target: under 10 s on 2 cores.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from orbit_dataset.evaluation.scoring import by_group, evaluate_clip, failure_sweep, summarize_methods
from orbit_dataset.geometry.rotations import make_pose, rotation_from_ypr  # noqa: E402
from orbit_dataset.trajectories.container import Trajectory  # noqa: E402

FPS = 30.0
METHODS = ["accurate", "mono_scale", "drift", "dropper", "fragile", "feedforward"]
TAGS = ["speed", "crowd", "ego", "fluid", "light", "texture"]
PATTERNS = ["original", "cinematic", "scan", "waypoints", "roll", "orbit"]


def make_gt(n_clips: int, n_frames: int, rng: np.random.Generator) -> list[tuple[np.ndarray, np.ndarray]]:
    """(timestamps, poses) of smooth random camera paths, metres and seconds."""
    out = []
    t = np.arange(n_frames) / FPS
    for _ in range(n_clips):
        speed = rng.uniform(0.3, 3.0)
        heading = np.cumsum(rng.normal(scale=0.02, size=n_frames))
        step = speed / FPS * np.stack([np.cos(heading), np.sin(heading), 0.1 * rng.normal(size=n_frames)], axis=1)
        pos = np.cumsum(step, axis=0)
        yaw = np.degrees(heading) + 20 * np.sin(t * rng.uniform(0.1, 0.5))
        pitch = 10 * np.sin(t * rng.uniform(0.1, 0.3))
        roll = rng.normal(scale=1.0, size=n_frames)
        out.append((t, make_pose(rotation_from_ypr(yaw, pitch, roll), pos)))
    return out


def make_prediction(method: str, t: np.ndarray, poses: np.ndarray, rng: np.random.Generator):
    """A method's raw output for one clip: (timestamps, poses) arrays, or None."""
    n = len(t)
    pos, rot = poses[:, :3, 3], poses[:, :3, :3]
    noise_deg = {"accurate": 0.1, "mono_scale": 0.3, "drift": 0.5, "dropper": 0.2, "fragile": 0.3,
                 "feedforward": 2.0}[method]
    rot_e = rot @ rotation_from_ypr(*rng.normal(scale=noise_deg, size=(3, n)))
    pos_e = pos + rng.normal(scale={"feedforward": 0.1}.get(method, 0.01), size=(n, 3))
    if method == "mono_scale":
        pos_e = rng.uniform(0.1, 10) * pos_e
    if method == "drift":
        pos_e = pos_e + np.cumsum(rng.normal(scale=0.01, size=(n, 3)), axis=0)
    keep = np.ones(n, dtype=bool)
    if method == "dropper":
        for start in rng.integers(0, n, size=3):
            keep[start:start + rng.integers(1, 40)] = False
        if rng.random() < 0.2:
            return None  # COLMAP-like total failure
    if method == "fragile" and rng.random() < 0.5:
        return None
    if method == "feedforward" and rng.random() < 0.02:
        pos_e[:] = pos_e[0]  # a constant estimate
    stamps = t + rng.normal(scale=0.001, size=n)  # timestamp jitter, within max_diff
    stamps.sort()
    return stamps[keep], make_pose(rot_e, pos_e)[keep]


def run(n_clips: int, n_frames: int, n_methods: int, seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    gts = make_gt(n_clips, n_frames, rng)
    methods = METHODS[:n_methods] + [f"method{k}" for k in range(len(METHODS), n_methods)]
    raw = {m: [make_prediction(METHODS[k % len(METHODS)], t, p, rng) for t, p in gts]
           for k, m in enumerate(methods)}
    clip_ids = [f"clip{i:04d}" for i in range(n_clips)]
    tags = {c: list(rng.choice(TAGS, size=rng.integers(0, 3), replace=False)) for c in clip_ids}
    patterns = {c: PATTERNS[i % len(PATTERNS)] for i, c in enumerate(clip_ids)}
    t_gen = time.perf_counter() - t0

    t0 = time.perf_counter()
    gt_traj = [Trajectory(t, p) for t, p in gts]
    preds = {m: [None if r is None else Trajectory(*r, name=m) for r in rs] for m, rs in raw.items()}
    t_validate = time.perf_counter() - t0

    t0 = time.perf_counter()
    results = [evaluate_clip(gt, est, clip_id=c, method=m)
               for m in methods for c, gt, est in zip(clip_ids, gt_traj, preds[m])]
    t_eval = time.perf_counter() - t0

    t0 = time.perf_counter()
    table1 = summarize_methods(results)
    table2 = by_group(results, tags)
    rotation_table = by_group(results, patterns, metrics=("rpe_r_mean",))
    sweep = failure_sweep(results)
    t_agg = time.perf_counter() - t0

    bad = [r for r in results if r.has_estimate and not all(np.isfinite([r.ate, r.rpe_t, r.rpe_r]))]
    assert not bad, f"non-finite metrics in {len(bad)} results"
    return dict(table1=table1, table2=table2, rotation_table=rotation_table, sweep=sweep,
                n_results=len(results), t_gen=t_gen, t_validate=t_validate, t_eval=t_eval, t_agg=t_agg)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--clips", type=int, default=300)
    ap.add_argument("--frames", type=int, default=1000)
    ap.add_argument("--methods", type=int, default=6)
    ap.add_argument("--repeat", type=int, default=1, help="timed runs (the best is reported)")
    ap.add_argument("--budget", type=float, default=10.0, help="seconds allowed (exit 1 when exceeded)")
    args = ap.parse_args(argv)

    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    best = None
    for _ in range(args.repeat):
        out = run(args.clips, args.frames, args.methods)
        total = out["t_validate"] + out["t_eval"] + out["t_agg"]
        if best is None or total < best[0]:
            best = (total, out)
    total, out = best
    n = out["n_results"]
    print(f"orbit-dataset evaluation benchmark: {args.clips} clips x {args.frames} frames x {args.methods} methods "
          f"= {n} clip evaluations, {cores} core(s) available, numpy {np.__version__}")
    print(f"  synthetic data (untimed) {out['t_gen']:7.2f} s")
    print(f"  validate predictions    {out['t_validate']:7.2f} s")
    print(f"  evaluate_clip           {out['t_eval']:7.2f} s  ({1e3 * out['t_eval'] / n:.2f} ms per clip)")
    print(f"  tables and sweep        {out['t_agg']:7.2f} s")
    print(f"  total                   {total:7.2f} s  = {n / total:.0f} clips/s  (budget {args.budget:g} s)")
    print()
    print(f"  {'method':<12} {'ATE med':>8} {'ATE mean+-std':>16} {'RPE-R mean+-std':>16} "
          f"{'RPE-T mean+-std':>16} {'fail %':>7}")

    def pm(mean, std):
        return "-" if mean is None else f"{mean:.2f} +- {std:.2f}"

    for row in out["table1"]:
        med = "-" if row.ate_median is None else f"{row.ate_median:.2f}"
        print(f"  {row.method:<12} {med:>8} {pm(row.ate_mean, row.ate_std):>16} "
              f"{pm(row.rpe_r_mean, row.rpe_r_std):>16} {pm(row.rpe_t_mean, row.rpe_t_std):>16} "
              f"{row.failure_rate:7.2f}")
    return 0 if total <= args.budget else 1


if __name__ == "__main__":
    sys.exit(main())
