"""``orbit build``: render the selected clips of a release into a local Hugging Face dataset folder."""

from __future__ import annotations

import argparse
import sys

from orbit_dataset.cli import options
from orbit_dataset.errors import InvalidInputError

HELP = "render a release's clips locally into a Hugging Face dataset folder (resumable)"

DESCRIPTION = """\
Fetch each needed source, decode it once, render every selected clip cut from it,
check each clip against the release's frame fingerprints, and write a Hugging Face
dataset folder: videos/, parquet rows in data/, and a dataset card README.md whose
YAML `configs` names one config per release. Only the selected clips are rendered:
--challenges / --clips / --split filter the metadata before any pixel is decoded.

Sources come from their URLs: direct https downloads (resumed, retried), YouTube
and other video pages through yt-dlp (pip install 'orbit-dataset[download]'),
hf:// files on the Hugging Face Hub, the built-in synthetic:// world, or files you
already have (--source-dir). Each is checked against the release before rendering
(checksum, projection — an equi-angular cubemap is converted —, frame rate,
duration, frame fingerprints, a time offset of a few frames is corrected). A source
that cannot be fetched or checked is recorded with its reason (removed, private,
geo-blocked, rate-limited, ...); the build goes on with the others and says what is
missing: `orbit status DIR` shows it again later. Downloads are deleted once their
clips are built (--keep-sources keeps them).

RELEASE may be hf://ORG/REPO@REVISION[/folder] (release metadata on the Hub; pin the
revision to a commit for a reproducible build; HF_HUB_OFFLINE=1 uses the cache only).

Re-running skips clips that are complete and verified, and finishes what a killed
build left (no partial clip is ever visible; a killed download resumes). A second
build on the same folder fails at once with "locked" (or waits, with --wait).

--plan prints, without fetching or building anything, the source frames the build will
decode (clips spread over a long source are reached by seeking to the keyframe before
each run of needed frames), the bytes it will download and a predicted wall time from
per-frame costs measured on this machine (benchmarks/release_scale.py stores them).

--engine ray runs each source as a Ray task (pip install 'orbit-dataset[ray]'): a local
cluster of --workers CPUs, or the running cluster at --address (`ray start --head` on the
head node, `ray start --address HEAD:6379` on the others, then --address HEAD:6379). The
output folder must be on a filesystem every node sees; this process alone writes the
manifest, rows and card, and a task that dies is run again.

Load the result with:  datasets.load_dataset("/absolute/path/to/DIR", "RELEASE", split="test")
(the command prints it with DIR's absolute path: a bare "orbit" run from another folder
makes `datasets` serve an older build from its cache under that name)
"""

EXAMPLES = """\
examples:
  orbit build mini
  orbit build mini --challenges crowd,fluid --out /data/orbit
  orbit build ./my-release --clips clip-001 clip-007 --format frames --workers 2
  orbit build hf://org/orbit-release@3f2c1e0 --source-dir ~/videos --cookies cookies.txt
  orbit build ./my-release --plan --workers 16
  orbit build ./my-release --engine ray --address head-node:6379 --out /shared/orbit
"""


def register(subparsers) -> None:
    p = subparsers.add_parser("build", help=HELP, description=DESCRIPTION, epilog=EXAMPLES,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("release", metavar="RELEASE",
                   help="embedded release name (mini), a release folder, or hf://ORG/REPO@REVISION[/folder]")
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
                   help="folder of videos you already have, used before any URL: <source_id>.mp4, the URL's "
                        "file name, or yt-dlp's '<title> [<youtube id>].mp4'")
    p.add_argument("--keep-sources", action="store_true",
                   help="keep downloaded sources in the cache after their clips are built")
    p.add_argument("--cookies", default=None, metavar="FILE",
                   help="Netscape cookies.txt for yt-dlp (members-only or age-gated videos)")
    p.add_argument("--ca-bundle", default=None, metavar="PEM",
                   help="extra CA certificates for direct https downloads (a mirror with its own CA); "
                        "proxies come from HTTPS_PROXY / NO_PROXY")
    p.add_argument("--allow", default=None, metavar="KINDS",
                   help="comma-separated URL kinds sources may use: https,youtube,hf,file,synthetic "
                        "(default all; a release from hf:// may not use file:// unless listed here)")
    p.add_argument("--max-offset-frames", type=options.non_negative_int, default=5, metavar="N",
                   help="largest constant time offset (frames) corrected between a download and the release")
    p.add_argument("--wait", action="store_true", help="wait for another build of OUT instead of failing")
    p.add_argument("--prune", action="store_true", help="drop this release's built clips that are not selected")
    p.add_argument("--plan", action="store_true",
                   help="print the frames to decode, bytes to download and predicted wall time; build nothing")
    p.add_argument("--keyframe-interval", type=float, default=2.0, metavar="S",
                   help="with --plan: keyframe interval assumed for sources not downloaded yet (default 2 s)")
    p.add_argument("--engine", choices=("local", "ray"), default="local",
                   help="local worker processes (default) or one Ray task per source")
    p.add_argument("--address", default=None, metavar="ADDR",
                   help="with --engine ray: a running Ray cluster (default: start a local one)")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=run)


def run(args) -> int:
    from orbit_builder.assemble.runner import build
    from orbit_builder.render.outcome import ADVICE
    from orbit_builder.sources.options import ALL_KINDS, FetchOptions
    from orbit_dataset.dataset.layout import load_hint

    challenges = [t.strip() for t in args.challenges.split(",") if t.strip()] if args.challenges else None
    if args.address and args.engine != "ray":
        raise InvalidInputError("--address needs --engine ray")
    if args.plan:
        from orbit_builder.assemble.plan import plan_build
        from orbit_builder.assemble.runner import open_release

        release, _ = open_release(args.release)
        clips = release.select(challenges=challenges, clip_ids=args.clips, split=args.split)
        if not clips:
            raise InvalidInputError(f"no clip of release {release.name!r} matches the filters")
        print(plan_build(release, clips, workers=args.workers, keyframe_interval_s=args.keyframe_interval).summary())
        return 0
    allowed = None
    if args.allow:
        allowed = tuple(k.strip() for k in args.allow.split(",") if k.strip())
        bad = [k for k in allowed if k not in ALL_KINDS]
        if bad:
            raise InvalidInputError(f"--allow: unknown URL kind(s) {', '.join(bad)}; use {','.join(ALL_KINDS)}")
    fetch = FetchOptions(allowed_kinds=allowed, keep_sources=args.keep_sources,
                         max_offset_frames=args.max_offset_frames,
                         http={"ca_bundle": args.ca_bundle}, ytdlp={"cookies": args.cookies})
    report = build(args.release, args.out, challenges=challenges, clip_ids=args.clips, split=args.split,
                   workers=args.workers, format=args.format, cache_dir=args.cache_dir, local_dir=args.source_dir,
                   wait=args.wait, prune=args.prune, progress=None if args.quiet else True, fetch=fetch,
                   engine=args.engine, address=args.address)
    if report.origin and report.origin.get("commit"):
        o = report.origin
        print(f"release {o['repo_id']} at commit {o['commit']}" +
              (" (HF_HUB_OFFLINE: from the local cache)" if o.get("from_cache") else "") +
              ("" if o["pinned"] else f"; not pinned: rebuild exactly this with {o['pinned_url']}"))
    print(report.summary())
    hint = load_hint(report.out, report.config, args.split or "test")  # absolute: see load_hint
    if report.ok:
        print(f"load it: {hint}")
        return 0
    for status, n in report.counts().items():  # the advice follows the status alone
        print(f"orbit build: {n} clip(s) {status}: {ADVICE[status].format(dir=args.out)}", file=sys.stderr)
    if report.rows:
        print(f"the {report.rows} built clip(s) load with: {hint}")
    return 1
