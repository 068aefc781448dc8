"""``orbit build``: render the selected clips of a release into a local Hugging Face dataset folder."""

from __future__ import annotations

import argparse
import sys

HELP = "render a release's clips locally into a Hugging Face dataset folder (resumable)"

DESCRIPTION = """\
Fetch each needed source, decode it once, render every selected clip cut from it,
check each clip against the release's frame fingerprints, and write a Hugging Face
dataset folder: videos/, parquet rows in data/, and a dataset card README.md whose
YAML `configs` names one config per release. Only the selected clips are rendered:
--challenges / --clips / --split filter the metadata before any pixel is decoded.

Re-running skips clips that are complete and verified, and finishes what a killed
build left (no partial clip is ever visible). A second build on the same folder
fails at once with "locked" (or waits, with --wait).

Load the result with:  datasets.load_dataset("DIR", "RELEASE", split="test")
"""

EXAMPLES = """\
examples:
  orbit build mini
  orbit build mini --challenges crowd,fluid --out /data/orbit
  orbit build ./my-release --clips clip-001 clip-007 --format frames --workers 2
"""


def register(subparsers) -> None:
    p = subparsers.add_parser("build", help=HELP, description=DESCRIPTION, epilog=EXAMPLES,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("release", metavar="RELEASE", help="embedded release name (mini) or a release folder")
    p.add_argument("--out", default="orbit", metavar="DIR", help="dataset folder (default ./orbit)")
    p.add_argument("--challenges", default=None, metavar="TAGS",
                   help="comma-separated tags; keep clips with any of them (e.g. crowd,fluid)")
    p.add_argument("--clips", nargs="+", default=None, metavar="ID", help="only these clip ids")
    p.add_argument("--split", default=None, help="only clips of this split (e.g. test)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="sources rendered at once, each in its own process (default: one per core)")
    p.add_argument("--format", choices=("video", "frames"), default="video",
                   help="video (default), or frames: also a PNG folder per clip (COLMAP, SLAM)")
    p.add_argument("--cache-dir", default=None, metavar="DIR", help="source cache (default OUT/.orbit/sources)")
    p.add_argument("--source-dir", default=None, metavar="DIR",
                   help="folder of <source_id>.mp4 files to use instead of the sources' URLs")
    p.add_argument("--wait", action="store_true", help="wait for another build of OUT instead of failing")
    p.add_argument("--prune", action="store_true", help="drop this release's built clips that are not selected")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=run)


def run(args) -> int:
    from orbit_builder.build import build

    challenges = [t.strip() for t in args.challenges.split(",") if t.strip()] if args.challenges else None
    report = build(args.release, args.out, challenges=challenges, clip_ids=args.clips, split=args.split,
                   workers=args.workers, format=args.format, cache_dir=args.cache_dir, local_dir=args.source_dir,
                   wait=args.wait, prune=args.prune, progress=None if args.quiet else True)
    print(report.summary())
    if report.ok:
        print(f'load it: datasets.load_dataset("{args.out}", "{report.config}", split="test")')
        return 0
    print(f"orbit build: {len(report.failed)} clip(s) failed; re-run to retry them", file=sys.stderr)
    return 1
