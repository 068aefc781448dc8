"""``orbit metrics``: score one estimated trajectory against its ground truth, as JSON."""

from __future__ import annotations

import argparse
import json

from orbit_dataset.cli import options
from orbit_dataset.errors import InvalidInputError

HELP = "score one estimated trajectory against a ground truth (ATE, RPE) and print JSON"

DESCRIPTION = """\
Associate the estimate EST with the ground truth GT by nearest timestamp (within
--max-diff seconds, evo's rule), align it with Sim(3) Umeyama, and print as JSON:
the paper's ATE (m, RMSE), RPE-t and RPE-r (sqrt of mean radians), evo-compatible
APE and RPE statistics (equal to evo_ape / evo_rpe with the same alignment), the
failure verdict (ATE > 0.4 m or RPE-r > 0.4) and, with --cross-validate, the
supplement's GT cross-validation test.

By default everything, the verdict included, is computed on the evo-associated
poses only: GT poses the estimate dropped are left out. The paper's rule (and
`orbit eval`) scores every GT frame and fills a dropped frame with the last earlier
estimate; --fill does the same here, so the verdict then agrees with `orbit eval`
(give the same --max-diff; orbit eval uses min(0.01, 0.49 / fps)).

Formats: tum (timestamp tx ty tz qx qy qz qw), kitti (12 numbers a row, row i =
frame i), euroc (ground-truth csv, ns and q_w first), colmap (images.txt or its
folder), npy (.npy / .npz). Poses are world_from_camera, metres. KITTI files have
no time, so a KITTI pair is matched by row index (equal lengths needed, unless both
are KITTI and rows were dropped with --nonfinite drop: rows keep their index).
"""

EXAMPLES = """\
examples:
  orbit metrics groundtruth.txt estimate.txt
  orbit metrics --format euroc data.csv estimate.txt --rpe-delta 10
  orbit metrics --format kitti gt_poses.txt est_poses.txt --align se3
  orbit metrics groundtruth.txt estimate.txt --fill --nonfinite drop   # as orbit eval scores it
"""

FORMAT_CHOICES = ("tum", "kitti", "euroc", "colmap", "npy")
NONFINITE_CHOICES = ("raise", "drop")
ALIGN_CHOICES = ("sim3", "se3", "scale", "none")


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "metrics",
        help=HELP,
        description=DESCRIPTION,
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("gt", metavar="GT", help="ground-truth trajectory file")
    p.add_argument("est", metavar="EST", help="estimated trajectory file")
    p.add_argument("--format", choices=FORMAT_CHOICES, default=None,
                   help="format of GT (default: from the file name and columns)")
    p.add_argument("--est-format", choices=FORMAT_CHOICES, default=None,
                   help="format of EST (default: --format, except after euroc: detected)")
    p.add_argument("--max-diff", type=float, default=0.01, metavar="SECONDS",
                   help="largest time difference of an associated pair (default 0.01)")
    p.add_argument("--offset", type=float, default=0.0, metavar="SECONDS",
                   help="added to EST timestamps before association (default 0)")
    p.add_argument("--fps", type=float, default=None,
                   help="frames per second, turns frame indices (kitti/colmap/npy) into seconds")
    p.add_argument("--rpe-delta", type=float, default=1, metavar="DELTA",
                   help="evo RPE pair distance (default 1)")
    p.add_argument("--rpe-unit", choices=("frames", "meters"), default="frames", help="unit of --rpe-delta")
    p.add_argument("--all-pairs", action="store_true", help="evo RPE: use all pairs, not consecutive ones")
    p.add_argument("--align", choices=ALIGN_CHOICES, default="sim3",
                   help="alignment of the evo-compatible APE/RPE blocks: sim3 = evo -a -s (default), "
                        "se3 = -a, scale = -s, none. The paper's ATE/RPE always use sim3")
    p.add_argument("--fill", action="store_true",
                   help="score every GT pose: put the estimate on the GT's timestamps and fill dropped ones with "
                        "the last earlier estimate (the paper's rule, as `orbit eval`); default: evo association, "
                        "dropped poses left out")
    p.add_argument("--nonfinite", choices=NONFINITE_CHOICES, default="raise",
                   help="rows with NaN/inf: raise an error (default) or drop them (dropped frames, as orbit eval)")
    p.add_argument("--orthonormalize", action="store_true",
                   help="kitti/npy: project uniformly scaled (Sim(3)) rotation blocks onto SO(3), as orbit eval "
                        "does, instead of raising (reflections and non-uniform scales still raise)")
    p.add_argument("--ate-threshold", type=options.threshold, default=0.4, metavar="M",
                   help="failure if ATE > M metres (default 0.4; 'none' ignores ATE)")
    p.add_argument("--rpe-r-threshold", type=options.threshold, default=0.4, metavar="X",
                   help="failure if RPE-r > X (default 0.4; 'none' ignores RPE-r)")
    p.add_argument("--cross-validate", action="store_true",
                   help="also run the supplement's GT cross-validation test")
    p.set_defaults(func=run)


def _read(path: str, fmt: str | None, args):
    from orbit_dataset.trajectories.files import detect_format, read_trajectory

    fmt = fmt or detect_format(path)
    options = {} if fmt == "colmap" else {"nonfinite": args.nonfinite}
    if fmt in ("kitti", "npy"):
        options["orthonormalize"] = args.orthonormalize
    return fmt, read_trajectory(path, fmt, fps=args.fps, **options)


def compute(args) -> dict:
    """The JSON-ready report for parsed ``args`` (library calls only)."""
    from orbit_dataset.evaluation.crossval import cross_validate
    from orbit_dataset.evaluation.metrics import ape, rpe_evo, trajectory_metrics
    from orbit_dataset.evaluation.scoring import FailureThresholds, failure
    from orbit_dataset.trajectories.association import associate, match_to_frames
    from orbit_dataset.trajectories.container import Trajectory


    gt_fmt, gt = _read(args.gt, args.format, args)
    est_fmt = args.est_format or (args.format if args.format not in (None, "euroc") else None)
    est_fmt, est = _read(args.est, est_fmt, args)
    by_row = "kitti" in (gt_fmt, est_fmt)
    if by_row and len(gt) == len(est):
        est = Trajectory(gt.timestamps, est.poses, est.name)
    elif by_row and (gt_fmt, est_fmt) != ("kitti", "kitti"):
        raise InvalidInputError(
            f"KITTI poses are matched by row, but GT has {len(gt)} rows and EST {len(est)}; "
            "give both files one row per frame, or use a format with timestamps"
        )
    # Two KITTI files of unequal lengths (rows dropped with --nonfinite drop): their timestamps are
    # the row indices (or index / fps), so nearest-timestamp matching pairs equal rows.
    fill = None
    if args.fill:
        fill = match_to_frames(est, gt.timestamps, max_diff=args.max_diff, offset=0.0 if by_row else args.offset)
        gt_m, est_m = gt, fill.trajectory
        association = ("every GT pose, row index" if by_row else
                       f"every GT pose, nearest timestamp, max_diff {args.max_diff:g} s, offset {args.offset:g} s")
        association += "; dropped poses copy the last earlier estimate (paper rule, as orbit eval)"
    elif by_row:
        gt_m, est_m = associate(gt, est, max_diff=0.0) if len(gt) != len(est) else (gt, est)
        association = "row index"
    else:
        gt_m, est_m = associate(gt, est, max_diff=args.max_diff, offset=args.offset)
        association = f"nearest timestamp, max_diff {args.max_diff:g} s, offset {args.offset:g} s"

    paper = trajectory_metrics(gt_m, est_m)
    sim = paper.alignment
    thresholds = FailureThresholds(ate=args.ate_threshold, rpe_r=args.rpe_r_threshold)
    failed, reasons = failure(paper.ate, paper.rpe_r, paper.rpe_t, thresholds=thresholds, degenerate=sim.degenerate)
    if fill is not None:
        computed_on = (f"all {len(gt)} GT poses, {fill.n_estimated} estimated and {fill.n_filled} filled "
                       "(the paper's rule, as `orbit eval`)")
    else:
        computed_on = (f"the {len(gt_m)} associated pose pairs only (of {len(gt)} GT poses); GT poses the estimate "
                       "dropped are left out. `orbit eval` fills them (the paper's rule): pass --fill to score so")
    delta = int(args.rpe_delta) if args.rpe_unit == "frames" and float(args.rpe_delta).is_integer() else args.rpe_delta
    rpe_kw = dict(delta=delta, unit=args.rpe_unit, all_pairs=args.all_pairs, align=args.align)
    report = {
        "gt": {"path": args.gt, "format": gt_fmt, "n_poses": len(gt)},
        "est": {"path": args.est, "format": est_fmt, "n_poses": len(est)},
        "association": association,
        "n_matched": len(gt_m) if fill is None else fill.n_estimated,
        "fill": None if fill is None else {"n_frames": len(gt), "n_estimated": fill.n_estimated,
                                           "n_filled": fill.n_filled, "n_backfilled": fill.n_backfilled},
        "alignment": {
            "type": "sim3", "scale": sim.scale, "rotation": sim.rotation.tolist(),
            "translation": sim.translation.tolist(), "degenerate": sim.degenerate,
        },
        "ate": paper.ate,
        "rpe_t": paper.rpe_t,
        "rpe_t_star": paper.rpe_t_star,
        "rpe_r": paper.rpe_r,
        "failure": {"failed": failed, "reasons": list(reasons),
                    "thresholds": {"ate": thresholds.ate, "rpe_r": thresholds.rpe_r}, "computed_on": computed_on},
        "evo": {
            "align": args.align,
            "ape_translation_part": ape(gt_m, est_m, align=args.align).stats(),
            "rpe": {
                "delta": delta, "unit": args.rpe_unit, "all_pairs": args.all_pairs,
                "translation_part": rpe_evo(gt_m, est_m, pose_relation="translation_part", **rpe_kw).stats(),
                "rotation_angle_rad": rpe_evo(gt_m, est_m, pose_relation="rotation_angle_rad", **rpe_kw).stats(),
            },
        },
        "units": {"ate": "m", "rpe_t": "m", "rpe_t_star": "dimensionless", "rpe_r": "sqrt(rad)",
                  "ape_translation_part": "m", "translation_part": "m", "rotation_angle_rad": "rad"},
    }
    if args.cross_validate:
        cv = cross_validate(gt_m, est_m)
        report["cross_validation"] = {"passed": cv.passed, "ate": cv.ate, "tau": cv.tau, "rpe_r": cv.rpe_r,
                                      "rpe_t": cv.rpe_t, "checks": cv.checks, "thresholds": cv.thresholds}
    return report


def run(args) -> int:
    print(json.dumps(compute(args), indent=2))
    return 0
