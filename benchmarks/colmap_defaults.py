"""`orbit baseline colmap` against plain pycolmap on the same frames, seed by seed (issue 22).

For each seed: the baseline (``orbit baseline colmap DIR --known-intrinsics --matcher sequential
--stride K --seed S --threads 1``, run in-process through :func:`run_baseline`) and plain pycolmap,
written here directly against pycolmap's API (not through ``orbit_dataset.sfm``): the same frame
files, K fixed (PINHOLE, COLMAP principal point cx + 0.5, not refined), sequential overlap 10, the
seed, 1 thread, **every other option left at pycolmap's default**. Prints a per-seed table of the
models' sizes (frames) and whether each seed's largest baseline model is within ±TOL frames of
plain pycolmap's, and the median.

    .venv/bin/orbit build mini --clips snowfield-orbit --out /tmp/orbit-mini
    .venv/bin/python benchmarks/colmap_defaults.py /tmp/orbit-mini --out /tmp/colmap-defaults [--before]

Acceptance (issue 22): every seed within ±2 frames, median largest model >= 55 of the 80 frames.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import platform
import shutil
import statistics
import time
from pathlib import Path

import numpy as np
import pycolmap

from orbit_dataset.baselines.colmap import SfmBaseline
from orbit_dataset.baselines.runner import dataset_rows, prepare_frames, run_baseline


def plain_pycolmap(frames: Path, names: list[str], K: np.ndarray, work: Path, seed: int, overlap: int) -> list[int]:
    """Largest-first model sizes of plain pycolmap: defaults but K fixed, the seed and one thread."""
    shutil.rmtree(work, ignore_errors=True)
    (work / "mapper").mkdir(parents=True)
    db = work / "database.db"
    pycolmap.set_random_seed(seed)
    reader = pycolmap.ImageReaderOptions()
    reader.camera_model = "PINHOLE"
    reader.camera_params = ",".join(repr(float(v)) for v in (K[0, 0], K[1, 1], K[0, 2] + 0.5, K[1, 2] + 0.5))
    ext = pycolmap.FeatureExtractionOptions()
    ext.num_threads = 1
    pycolmap.extract_features(str(db), str(frames), image_names=names, camera_mode=pycolmap.CameraMode.SINGLE,
                              reader_options=reader, extraction_options=ext, device=pycolmap.Device.cpu)
    with pycolmap.Database.open(str(db)) as d:
        (camera,) = d.read_all_cameras()
        camera.has_prior_focal_length = True
        d.update_camera(camera)
    matching = pycolmap.FeatureMatchingOptions()
    matching.num_threads = 1
    pairing = pycolmap.SequentialPairingOptions()
    pairing.overlap = overlap
    pairing.num_threads = 1
    verification = pycolmap.TwoViewGeometryOptions()
    verification.ransac.random_seed = seed
    pycolmap.match_sequential(str(db), matching_options=matching, pairing_options=pairing,
                              verification_options=verification, device=pycolmap.Device.cpu)
    o = pycolmap.IncrementalPipelineOptions()
    o.num_threads = o.mapper.num_threads = 1
    o.random_seed = o.mapper.random_seed = o.triangulation.random_seed = seed
    o.ba_refine_focal_length = o.ba_refine_extra_params = False
    o.mapper.abs_pose_refine_focal_length = o.mapper.abs_pose_refine_extra_params = False
    o.constant_cameras = {camera.camera_id}
    recs = pycolmap.incremental_mapping(str(db), str(frames), str(work / "mapper"), options=o)
    return sorted((r.num_reg_images() for r in recs.values() if r.num_reg_images() > 0), reverse=True)


#: The options the baseline ran with before issue 22 (unlisted: 4096 features, no quadratic overlap,
#: min_model_size 5), for the ``--before`` column.
BEFORE_ISSUE_22 = {"max_num_features": 4096, "quadratic_overlap": False, "min_model_size": 5}


@dataclasses.dataclass(frozen=True)
class BeforeIssue22(SfmBaseline):
    """The baseline with :data:`BEFORE_ISSUE_22` on top (module level: the runner pickles it)."""

    def sfm_options(self):
        return dataclasses.replace(super().sfm_options(), **BEFORE_ISSUE_22)


def baseline_models(root: Path, out: Path, clip: str, stride: int, seed: int, overlap: int,
                    before: bool = False) -> list[int]:
    method = (BeforeIssue22 if before else SfmBaseline)("colmap", known_intrinsics=True, matcher="sequential",
                                                         sequential_overlap=overlap, seed=seed, num_threads=1)
    name = f"{method.name}-seed{seed}" + ("-before" if before else "")
    res = run_baseline(root, method, out, clip_ids=[clip], stride=stride, run_name=name, force=True)
    rec = res.records[clip]
    return [m["num_images"] for m in (rec.get("info") or {}).get("models", [])]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("dir", type=Path, help="a folder built with `orbit build mini --clips CLIP`")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--clip", default="snowfield-orbit")
    ap.add_argument("--stride", type=int, default=3)
    ap.add_argument("--overlap", type=int, default=10)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    ap.add_argument("--tol", type=int, default=2, help="frames the largest models may differ by")
    ap.add_argument("--min-median", type=int, default=55)
    ap.add_argument("--before", action="store_true",
                    help="also run the baseline with the options it had before issue 22 (last column)")
    args = ap.parse_args()
    _, rows = dataset_rows(args.dir, None, [args.clip])
    (row,) = rows
    frames = prepare_frames(args.dir, row, args.stride, args.out / "frames")
    K = np.asarray(row["K"], dtype=np.float64)
    print(f"# {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {platform.machine()}, pycolmap "
          f"{pycolmap.__version__}, clip {args.clip}, {len(frames)} frames (stride {args.stride}), sequential "
          f"overlap {args.overlap}, known K, 1 thread")
    print("| seed | baseline models | plain pycolmap models | largest: baseline - plain | within ±%d | s (b / p) |"
          % args.tol + (" before issue 22 |" if args.before else ""))
    print("|---|---|---|---|---|---|" + ("---|" if args.before else ""))
    results = []
    for seed in args.seeds:
        t = time.perf_counter()
        b = baseline_models(args.dir, args.out / "runs", args.clip, args.stride, seed, args.overlap)
        tb = time.perf_counter() - t
        t = time.perf_counter()
        p = plain_pycolmap(frames.folder, list(frames.names), K, args.out / "plain" / f"seed{seed}", seed, args.overlap)
        tp = time.perf_counter() - t
        lb, lp = (b[0] if b else 0), (p[0] if p else 0)
        ok = abs(lb - lp) <= args.tol
        old = baseline_models(args.dir, args.out / "runs", args.clip, args.stride, seed, args.overlap,
                              before=True) if args.before else None
        results.append({"seed": seed, "baseline": b, "plain": p, "ok": ok, "baseline_s": tb, "plain_s": tp,
                        "before_issue_22": old})
        print(f"| {seed} | {', '.join(map(str, b)) or '-'} | {', '.join(map(str, p)) or '-'} | {lb - lp:+d} | "
              f"{'yes' if ok else 'NO'} | {tb:.0f} / {tp:.0f} |"
              + (f" {', '.join(map(str, old)) or '-'} |" if args.before else ""), flush=True)
    med_b = statistics.median(r["baseline"][0] if r["baseline"] else 0 for r in results)
    med_p = statistics.median(r["plain"][0] if r["plain"] else 0 for r in results)
    passed = all(r["ok"] for r in results) and med_b >= args.min_median
    print(f"\nmedian largest model: baseline {med_b:g}, plain pycolmap {med_p:g} of {len(frames)} frames; "
          f"acceptance (every seed within ±{args.tol}, median >= {args.min_median}): {'PASS' if passed else 'FAIL'}")
    (args.out / "colmap_defaults.json").write_text(json.dumps({"results": results, "median_baseline": med_b,
                                                               "median_plain": med_p, "passed": passed}, indent=1))


if __name__ == "__main__":
    main()
