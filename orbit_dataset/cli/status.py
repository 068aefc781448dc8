"""``orbit status``: what a dataset folder holds, what is missing and why."""

from __future__ import annotations

import argparse
import json

HELP = "show what a dataset folder has built, which sources are missing and why"

DESCRIPTION = """\
Read DIR/.orbit (no decoding, no lock) and print, per release built into DIR:
how many clips of the split have a verified local render, every source's
availability (ok, removed, private, geo-blocked, rate-limited, unreachable,
format-unavailable, checksum-mismatch, corrupt, wrong-projection, ...) with the
error text the build recorded, the clips that are missing and why, the clips no
build was asked for (not-selected: a partial build by choice, not missing), the
clip-set signature that `orbit eval --data DIR` will report for that subset
(next to the full split's signature), and the load_dataset call (absolute path).
Sources without a record: not-selected (none of their clips was asked for) or
not-fetched (asked for, but no build has fetched them yet).

Exit status: 0 when every clip of the split that a build was asked for is built,
1 otherwise (clips missing, a first build still running, no build of --config).
"""

EXAMPLES = """\
examples:
  orbit status orbit
  orbit status /data/orbit --config orbit-v1 --json
"""


def register(subparsers) -> None:
    p = subparsers.add_parser("status", help=HELP, description=DESCRIPTION, epilog=EXAMPLES,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("dir", metavar="DIR", help="dataset folder written by `orbit build`")
    p.add_argument("--config", action="append", default=None, metavar="RELEASE",
                   help="only this release (repeatable; default all in DIR)")
    p.add_argument("--split", default="test", help="split to report (default test; 'all' for every split)")
    p.add_argument("--json", action="store_true", help="print the status as JSON")
    p.set_defaults(func=run)


def run(args) -> int:
    from orbit_builder.assemble.status import folder_status, format_status, status_dict

    split = None if args.split == "all" else args.split
    statuses = folder_status(args.dir, args.config, split)
    if args.json:
        print(json.dumps([status_dict(s) for s in statuses], indent=2))
    else:
        print("\n\n".join(format_status(s) for s in statuses))
    return 0 if all(s.complete for s in statuses) else 1
