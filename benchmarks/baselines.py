"""Seconds per clip frame of each baseline and stage (`orbit baseline` over a built folder).

Runs (or resumes) each method over the clips of DIR with the same stride / matcher, then reads
the per-clip timings from PRED/<run>/run.json and prints, per method, the seconds per *given*
frame of each stage: frame preparation (decode + PNG), SIFT extraction, matching, mapping,
writing the models, and the clip's whole wall time. Resumable: a second call only prints.

    .venv/bin/python benchmarks/baselines.py /tmp/orbit-mini --out /tmp/preds --stride 6
    .venv/bin/orbit eval /tmp/preds/colmap-stride6 /tmp/preds/glomap-stride6 --data /tmp/orbit-mini
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

from orbit_dataset.baselines.colmap import SfmBaseline
from orbit_dataset.baselines.runner import run_baseline

STAGES = ("frames", "extract", "match", "map", "write")


def stage_table(run_dir: Path) -> dict:
    doc = json.loads((run_dir / "run.json").read_text())
    tot = {s: 0.0 for s in (*STAGES, "wall")}
    frames = ok = n = 0
    for rec in doc["clips"].values():
        n += 1
        ok += rec.get("status") == "ok"
        given = rec.get("n_given") or 0
        frames += given
        tot["frames"] += rec.get("frames_s") or 0.0
        for s, v in ((rec.get("info") or {}).get("timings") or {}).items():
            tot[s] = tot.get(s, 0.0) + v
        tot["wall"] += rec.get("wall_s") or 0.0
    return {"clips": n, "ok": ok, "n_given": frames, **{s: v / max(frames, 1) for s, v in tot.items()}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("dir")
    ap.add_argument("--out", required=True)
    ap.add_argument("--methods", nargs="+", default=["colmap", "glomap"])
    ap.add_argument("--stride", type=int, default=6)
    ap.add_argument("--matcher", default="exhaustive", choices=("exhaustive", "sequential"))
    ap.add_argument("--known-intrinsics", action="store_true")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--timeout", type=float, default=900)
    ap.add_argument("--config", default=None)
    ap.add_argument("--clips", nargs="+", default=None)
    args = ap.parse_args()
    print(f"# {time.strftime('%Y-%m-%d')}, {platform.machine()}, stride {args.stride}, matcher {args.matcher}, "
          f"known K {args.known_intrinsics}, 1 thread per clip, {args.workers} worker(s)")
    for m in args.methods:
        method = SfmBaseline(m, known_intrinsics=args.known_intrinsics, matcher=args.matcher)
        t = time.perf_counter()
        res = run_baseline(args.dir, method, args.out, config=args.config, clip_ids=args.clips, stride=args.stride,
                           workers=args.workers, timeout=args.timeout,
                           progress=lambda c, s, d, n: print(f"  {m}: {c} {s} ({d}/{n})", flush=True)
                           if s != "started" else None)
        print(f"{res.name}: {len(res.ran)} run, {len(res.skipped)} skipped in {time.perf_counter() - t:.0f} s")
    print("\nseconds per given frame")
    print(f"{'run':34s} {'clips':>5s} {'ok':>3s} {'frames':>6s} " + " ".join(f"{s:>8s}" for s in (*STAGES, "wall")))
    for m in args.methods:
        name = SfmBaseline(m, known_intrinsics=args.known_intrinsics, matcher=args.matcher).name
        name += f"-stride{args.stride}" if args.stride > 1 else ""
        row = stage_table(Path(args.out) / name)
        print(f"{name:34s} {row['clips']:5d} {row['ok']:3d} {row['n_given']:6d} "
              + " ".join(f"{row.get(s, 0.0):8.3f}" for s in (*STAGES, "wall")))


if __name__ == "__main__":
    main()
