"""``orbit eval``: score method prediction folders on a release; print the paper's tables, write JSON/CSV/PNGs."""

from __future__ import annotations

import argparse
import os
import sys

from orbit_dataset.cli import options
from orbit_dataset.errors import InvalidInputError, NotABuildError, ReleaseNotFoundError

HELP = "score prediction folders on a release: Table 1, Table 2, rotation patterns (JSON, CSV, plots)"

DESCRIPTION = """\
Score each method's predictions folder (PRED_DIR, one trajectory file per clip named
<clip_id>.txt / .csv / .npy or a COLMAP folder <clip_id>/; TUM files carry clip time
i / fps in seconds) against the release's ground truth, and print Table 1 (one row per
method), Table 2 (median ATE and mean RPE-R per challenge tag, * easiest / ! hardest
per method and metric) and the per-rotation-pattern RPE-R table. A method is named
after its folder, or NAME=PRED_DIR.

Only clips with a local render in the dataset folder (--data, default ./orbit when it
exists) are scored; the others are counted. A clip without a prediction, or with one
that cannot be read, is a failed clip (the reason is recorded); clips whose timestamps
match no frame, or fewer than half of the frames, are warned about. Every report records the
release version and fingerprint and a signature of the exact set of clips scored, so
scores on partly rebuilt data stay comparable: compare reports only when their
signatures match.
"""

EXAMPLES = """\
examples:
  orbit eval preds/colmap preds/megasam --release mini
  orbit eval preds/colmap --data ./orbit            # the release built into ./orbit
  orbit eval mine=runs/2024-06-01 --release ./my_release --data ./orbit --out report/ --plots
  orbit eval preds/colmap --data ./orbit --out report --html   # then open report/index.html
  orbit eval preds/* --ate-threshold 0.2 --rpe-r-threshold none
  orbit eval preds/colmap --min-estimated-frames 10   # also fail clips tracked on < 10 frames
"""


def register(subparsers) -> None:
    p = subparsers.add_parser("eval", help=HELP, description=DESCRIPTION, epilog=EXAMPLES,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("predictions", nargs="+", metavar="PRED_DIR", help="a method's predictions folder, or NAME=FOLDER")
    p.add_argument("--release", default=None,
                   help="embedded release name or release folder; with --data also a release built into that "
                        "folder (default: the one release the --data folder holds, else mini)")
    p.add_argument("--data", metavar="DIR", default=None,
                   help="dataset folder built by `orbit build`: clips without a local render there are not scored "
                        "(default ./orbit when it exists)")
    p.add_argument("--all-clips", action="store_true",
                   help="score every clip of the split, without checking for local renders")
    p.add_argument("--split", default="test", help="split to score (default test; 'all' for every clip)")
    p.add_argument("--out", metavar="DIR", default="report",
                   help="folder for report.json and the CSV tables (default report/); '-' writes nothing")
    p.add_argument("--plots", action="store_true",
                   help="also write PNGs: ATE-threshold sweep, RPE-R per rotation pattern, top view per clip "
                        "(needs matplotlib)")
    p.add_argument("--html", action="store_true",
                   help="also write index.html into --out: the tables, the figures, and one row per clip with "
                        "frame thumbnails (from --data), its top view and each method's scores; sortable and "
                        "filterable by tag, self-contained (implies --plots; needs matplotlib)")
    p.add_argument("--plot-clips", metavar="IDS", default=None,
                   help="comma-separated clip ids to draw top views of (default: every evaluated clip)")
    p.add_argument("--ate-threshold", type=options.threshold, default=0.4, metavar="M",
                   help="a clip fails if ATE > M metres (default 0.4; 'none' ignores ATE)")
    p.add_argument("--rpe-r-threshold", type=options.threshold, default=0.4, metavar="X",
                   help="a clip fails if RPE-R > X (default 0.4; 'none' ignores RPE-R)")
    p.add_argument("--min-estimated-frames", type=options.min_frames, default=None, metavar="N",
                   help="a clip also fails if the method estimated fewer than N of its frames (the paper's Fig. 1 "
                        "uses 10; default none: off)")
    p.add_argument("--max-diff", type=float, default=None, metavar="SECONDS",
                   help="time tolerance between a prediction and a frame (default min(0.01, 0.49/fps))")
    p.add_argument("--color", choices=("auto", "always", "never"), default="auto",
                   help="colour the easiest (blue) / hardest (red) cells (default: when printing to a terminal)")
    p.set_defaults(func=run)


def _highlight(mode: str):
    if mode == "never" or (mode == "auto" and (not sys.stdout.isatty() or os.environ.get("NO_COLOR"))):
        return None
    codes = {"easiest": "\033[34m", "hardest": "\033[31m"}
    return lambda text, kind: f"{codes[kind]}{text}\033[0m"


def _release_for(name, data):
    """The release to score: ``name`` as given (embedded or a folder), else the copy a build stored
    in ``data`` (``--release NAME`` of a folder built from an hf:// or moved release; no
    ``--release`` and one release in the folder), else the embedded ``mini``."""
    from orbit_dataset.dataset.layout import stored_releases_dir
    from orbit_dataset.release.io import load_release



    stored = stored_releases_dir(data) if data else None
    if name is None:
        names = sorted(p.name for p in stored.iterdir() if p.is_dir()) if stored and stored.is_dir() else []
        return load_release(stored / names[0]) if len(names) == 1 else load_release("mini")
    try:
        return load_release(name)
    except ReleaseNotFoundError:
        if stored is not None and (stored / str(name)).is_dir():
            return load_release(stored / str(name))
        raise


def run(args) -> int:
    from orbit_dataset.evaluation.html import write_html
    from orbit_dataset.evaluation.plots import require_matplotlib, write_plots
    from orbit_dataset.evaluation.report import check_out_dir, evaluate_predictions, write_report
    from orbit_dataset.evaluation.scoring import FailureThresholds
    from orbit_dataset.evaluation.text import format_report, format_warnings

    if args.all_clips and args.data is not None:
        raise InvalidInputError("--all-clips and --data exclude each other; give one")
    data = None if args.all_clips else (args.data if args.data is not None else ("orbit" if os.path.isdir("orbit")
                                                                                 else None))
    if args.out != "-":
        check_out_dir(args.out)  # before the evaluation, not after it
    if args.plots or args.html:
        if args.out == "-":
            raise InvalidInputError(f"{'--html' if args.html else '--plots'} needs a folder to write to; "
                                    "give --out DIR")

        require_matplotlib()  # fail before the evaluation, not after it
    release = _release_for(args.release, data)
    try:
        report = evaluate_predictions(release, args.predictions, data_dir=data,
                                      split=None if args.split == "all" else args.split,
                                      thresholds=FailureThresholds(ate=args.ate_threshold, rpe_r=args.rpe_r_threshold,
                                                                   min_estimated=args.min_estimated_frames),
                                      max_diff=args.max_diff, keep_trajectories=args.plots or args.html)
    except NotABuildError as exc:
        if args.data is not None:
            raise
        raise NotABuildError(f"{exc}. (./orbit was used as the dataset folder because it exists; pass --data DIR "
                             "or --all-clips to score every clip)") from None
    print(format_report(report, highlight=_highlight(args.color)))
    for line in format_warnings(report):
        print(f"warning: {line}", file=sys.stderr)
    if args.out != "-":
        written = write_report(report, args.out)
        if args.html:
            written += write_html(report, args.out, data_dir=data)
        elif args.plots:
            clips = None if args.plot_clips is None else [c for c in args.plot_clips.split(",") if c]
            written += write_plots(report, os.path.join(args.out, "plots"), clips=clips)
        print(f"\nwrote {len(written)} files to {args.out}/ (report.json, CSV tables"
              f"{', plots' if args.plots or args.html else ''}"
              f"{', index.html' if args.html else ''})")
    return 0
