"""``orbit verify``: re-check every built clip of a dataset folder against its release."""

from __future__ import annotations

import argparse
import json

HELP = "re-check the built clips of a dataset folder against the release fingerprints"

DESCRIPTION = """\
Decode every clip recorded in DIR/.orbit/manifest.json and compare it with the copy
of the release its build stored: file bytes (SHA-256 as built), frame count,
frame timestamps (i / fps) and per-frame fingerprints. Prints one line per clip;
exits 1 if any clip is missing, damaged (changed since its build) or does not match (re-run `orbit build`
to re-render those).

With --exact, each clip's video must also be byte-identical to the bytes the release
recorded (SHA-256 per video, per frame before encoding). When it is not, the verdict
says why: "encoder" (every frame's pixels identical; a different x264/FFmpeg/library
version, named, encoded them: expected, still ok) or "pixels" (the first frame whose
pixels differ: a renderer defect, worth a bug report).

examples:
  orbit verify data/                 # fingerprints of every clip
  orbit verify data/ --exact         # and the exact bytes the release expects
  orbit verify data/ --quick         # SHA-256 as built only
"""


def register(subparsers) -> None:
    p = subparsers.add_parser("verify", help=HELP, description=DESCRIPTION,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("dir", metavar="DIR", help="dataset folder written by `orbit build`")
    p.add_argument("--config", action="append", default=None, metavar="RELEASE",
                   help="only this release (repeatable; default all in DIR)")
    p.add_argument("--clips", nargs="+", default=None, metavar="ID", help="only these clips")
    p.add_argument("--quick", action="store_true", help="check SHA-256 only, do not decode")
    p.add_argument("--exact", action="store_true",
                   help="also require the release's expected bytes; on a difference, name its cause "
                        "(encoder/library version, or the first frame whose pixels differ)")
    p.add_argument("--json", action="store_true", help="print the verdicts as JSON")
    p.set_defaults(func=run)


def run(args) -> int:
    from orbit_builder.assemble.verify import verify_folder

    show = None if args.json else (lambda v: print(f"{v.status:8s} {v.config}/{v.clip_id}: {v.detail}", flush=True))
    verdicts = verify_folder(args.dir, configs=args.config, clip_ids=args.clips, decode=not args.quick,
                             exact=args.exact, progress=show)
    bad = [v for v in verdicts if not v.ok]
    if args.json:
        print(json.dumps([v.__dict__ for v in verdicts], indent=2))
    else:
        print(f"{len(verdicts) - len(bad)} of {len(verdicts)} clips ok")
    return 1 if bad else 0
