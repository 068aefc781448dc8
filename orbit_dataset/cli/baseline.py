"""``orbit baseline``: run COLMAP, GLOMAP or any program over built clips; predictions for ``orbit eval``."""

from __future__ import annotations

import argparse

from orbit_dataset.cli.signals import sigterm_as_exit

HELP = "run a baseline (colmap, glomap, cmd:'...') over built clips; predictions for `orbit eval`"

DESCRIPTION = """\
Run a pose-estimation method on every clip built in DIR and write its predictions where
`orbit eval` reads them: PRED/<run>/<clip_id>.txt (TUM, clip timestamps, world_from_camera),
with PRED/<run>/run.json (per clip: wall time, registered frames, models, reprojection error,
every option, or the failure and its reason) and working files in PRED/<run>/.work/.

METHOD:
  colmap        pycolmap incremental mapping as the paper's supplement configures it:
                exhaustive matcher, SIMPLE_RADIAL camera estimated per clip, BA function
                tolerances 1e-6; the largest model is kept
  glomap        pycolmap global mapping (COLMAP 4's GLOMAP), same inputs and variants
  cmd:'LINE'    any program, once per clip; LINE may use {frames} {K} {cameras} {intrinsics}
                {timestamps} {out} {work} (also $ORBIT_FRAMES ...); it writes poses to {out}
                (TUM, KITTI, npy, COLMAP text model or nerfstudio transforms.json)

The run folder is named by method and variant (colmap, colmap-known-k-sequential,
glomap-stride3, ...), so variants never share files. Re-running resumes: clips with a
prediction (or a recorded no_model failure) are skipped unless --force. Each clip runs in its
own process and is killed at --timeout. Runs are repeatable by default (--seed 0,
--threads 1); --threads -1 is faster but COLMAP is then not deterministic.
"""

EPILOG = """\
examples:
  orbit baseline colmap orbit --out preds --stride 3 --timeout 900
  orbit baseline colmap orbit --out preds --known-intrinsics --matcher sequential --workers 2
  orbit baseline glomap orbit --out preds --clips drive-orbit canal-waypoints
  orbit baseline "cmd:python vggt_poses.py {frames} {intrinsics} {out}" orbit --out preds --name vggt
  orbit eval preds/colmap-stride3 preds/glomap-stride3 --data orbit
"""


def register(subparsers) -> None:
    p = subparsers.add_parser("baseline", help=HELP, description=DESCRIPTION, epilog=EPILOG,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("method", metavar="METHOD", help="colmap, glomap, or cmd:'COMMAND LINE'")
    p.add_argument("dir", metavar="DIR", help="dataset folder written by `orbit build`")
    p.add_argument("--out", required=True, metavar="PRED", help="predictions root (the run folder goes inside)")
    p.add_argument("--config", default=None, metavar="RELEASE", help="release in DIR (default: the only one)")
    p.add_argument("--clips", nargs="+", default=None, metavar="ID", help="only these clips (default all built)")
    p.add_argument("--challenges", nargs="+", default=None, metavar="TAG", help="only clips with any of these tags")
    p.add_argument("--stride", type=int, default=1, metavar="K",
                   help="give the method every K-th frame (default 1); `orbit eval` scores it on those frames")
    p.add_argument("--workers", type=int, default=1, metavar="N", help="clips run at once (default 1)")
    p.add_argument("--timeout", type=float, default=None, metavar="S", help="seconds per clip (default: none)")
    p.add_argument("--force", action="store_true", help="redo clips already done or failed")
    p.add_argument("--name", default=None, metavar="RUN", help="run folder name (default: method, variant, stride)")
    sfm = p.add_argument_group("colmap / glomap")
    sfm.add_argument("--known-intrinsics", action="store_true",
                     help="fix each clip's K (PINHOLE, COLMAP principal point +0.5, not refined)")
    sfm.add_argument("--matcher", choices=("exhaustive", "sequential"), default="exhaustive",
                     help="exhaustive (the paper's) or sequential (affordable on long clips)")
    sfm.add_argument("--overlap", type=int, default=10, metavar="N", help="sequential matcher: frames ahead (10)")
    sfm.add_argument("--seed", type=int, default=0, help="random seed of every pycolmap stage (0)")
    sfm.add_argument("--threads", type=int, default=1, metavar="N",
                     help="threads per clip (1: deterministic, the default; -1: all cores)")
    ext = p.add_argument_group("cmd:")
    ext.add_argument("--output", default="poses.txt", metavar="NAME",
                     help="file the command writes its poses to, in its working folder (default poses.txt)")
    ext.add_argument("--output-format", default=None,
                     choices=("tum", "kitti", "euroc", "colmap", "npy", "nerfstudio"),
                     help="format of that file (default: detected)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars or lines")
    p.set_defaults(func=run)


def run(args) -> int:
    from orbit_builder.progress import stage_bars
    from orbit_dataset.baselines.colmap import SfmBaseline
    from orbit_dataset.baselines.external import CommandMethod
    from orbit_dataset.baselines.runner import run_baseline
    from orbit_dataset.errors import InvalidInputError

    if args.method in ("colmap", "glomap"):
        method = SfmBaseline(args.method, known_intrinsics=args.known_intrinsics, matcher=args.matcher,
                             sequential_overlap=args.overlap, seed=args.seed, num_threads=args.threads)
    elif args.method.startswith("cmd:"):
        method = CommandMethod(args.method[4:], run_name=args.name, output=args.output,
                               output_format=args.output_format)
    else:
        raise InvalidInputError(f"unknown METHOD {args.method!r}: give colmap, glomap or cmd:'COMMAND LINE'")
    bars = None if args.no_progress else stage_bars("orbit baseline")
    state = {}

    def progress(cid, status, done, total):
        if bars is None:
            return
        bar = state.get("bar") or state.setdefault("bar", bars(total=total, desc="clips", unit="clip"))
        if status not in ("started",):
            bar.update(done - bar.n)
            bar.set_postfix_str(f"{cid}: {status}")

    with sigterm_as_exit():  # a SIGTERMed run stops its clip workers (and their programs) too
        res = run_baseline(args.dir, method, args.out, config=args.config, clip_ids=args.clips,
                           challenges=args.challenges, stride=args.stride, workers=args.workers,
                           timeout=args.timeout, force=args.force, run_name=args.name, progress=progress)
    if state.get("bar") is not None:
        state["bar"].close()
    for cid, rec in sorted(res.records.items()):
        if rec.get("status") == "ok":
            print(f"{cid}: {rec.get('n_registered')}/{rec.get('n_given')} frames registered, "
                  f"{rec.get('n_models')} model(s), {rec.get('wall_s', 0):.1f} s")
        else:
            print(f"{cid}: failed ({rec.get('reason')}): {rec.get('error', '')}"[:300])
    print(f"{res.run_dir}: {len(res.ran)} clip(s) run, {len(res.skipped)} skipped, {len(res.failed)} failed; "
          f"score it with `orbit eval {res.run_dir} --data {args.dir}`")
    return 0
