"""``orbit annotate``: ground truth for a new 360° video (the paper's rig SfM, Sec. 3.2-3.3)."""

from __future__ import annotations

import argparse
import sys

from orbit_dataset.cli.signals import sigterm_as_exit

HELP = "make validated ground truth for a 360° video (rig SfM on cube faces) and a release recipe"

DESCRIPTION = """\
Cut each frame of VIDEO (a file, any URL `orbit build` fetches, or synthetic://...) into the four
overlapping 120° cube faces, reconstruct them as a rigid rig with pycolmap (SIFT, sequential
matching, incremental or global mapping) on keyframes every --stride frames, register every
other frame against the model (or interpolate it, flagged), make -y up from the point cloud's
ground plane, scale it (--scale / --camera-height; else it stays at SfM scale), and cross-validate
it with single-camera SfM on crops at yaw 90/180/270 (the supplement's threshold).

Writes to DIR: trajectory.tum (world_from_rig of every frame of the largest segment, source
seconds), segments/NN.tum, sfm/models/NN (COLMAP), registered.json, report.json, summary.txt,
top_view.png, reprojection.png, scale.png and recipe.json (for `orbit release author --recipe`).
Any storage of the whole sphere is accepted (2:1, stretched to 16:9, odd sizes, non-square sample
aspect; MP4 or WebM); VR180, stereo pairs and cropped panoramas are refused, by the file's spherical
metadata or else by a test on its frames (--projection equirectangular declares it instead).
Refuses a static camera, a cut between shots, a range too short or too dark. See docs/annotation.md.

With --more-crops CROP... on a finished annotation in DIR: cross-validate it on more crops (the front,
which the paper leaves out, or any other) against its committed ground truth, with the settings its
report.json records and without running the SfM again; writes DIR/cross_validation_more.json.

With --catalog CATALOG instead of VIDEO: every video of a CSV or JSON catalogue (one row per video:
video, sha256, start, end, license, attribution, camera_height or scale, mask, tags, name; every
row checked before any work), each cut into chunks of at most --chunk-frames frames that do not
overlap, each chunk annotated as above into DIR/<video>/<chunk>/, on --jobs worker processes
(--engine local) or as Ray tasks (--engine ray, --address to join a cluster). A source is fetched
once into --cache-dir. DIR/catalogue.json, DIR/summary.txt and DIR/recipe.json (every segment of
every done chunk, for `orbit release author --recipe`) say what was done. Re-running skips finished
chunks (--force redoes them); a killed chunk is redone. A video that cannot be fetched or is refused
is recorded with its cause and the others go on. Exit status: 0 everything done, 1 partial or
failed (the summary says which), 2 a usage error or a bad catalogue row. --plan predicts the hours
on 2, 16 and 64 cores and does nothing. See docs/catalogue.md.
"""

EXAMPLES = """\
examples:
  orbit annotate walk.mp4 --out gt/walk --camera-height 1.7 --license CC-BY-4.0 --attribution "A. Author"
  orbit annotate "https://example.org/360/walk.mp4" --out gt/walk --start 10 --end 40 --stride 3 --scale 0.8
  orbit annotate "synthetic://street?seed=7&w=1024&h=512&fps=6&frames=60&tags=none" --out gt/street \\
      --face-size 256 --camera-height 1.6
  orbit release author --recipe gt/walk/recipe.json --out releases/walk
  orbit annotate walk.mp4 --out gt/walk --more-crops front
  orbit annotate --catalog videos.csv --out gt/all --plan
  orbit annotate --catalog videos.csv --out gt/all --jobs 8 --workers 1 --face-size 512
  orbit annotate --catalog videos.csv --out /shared/gt --engine ray --address head-node:6379 --jobs 64 \\
      --cache-dir /shared/sources
  orbit release author --recipe gt/all/recipe.json --out releases/all
"""


def register(subparsers) -> None:
    p = subparsers.add_parser("annotate", help=HELP, description=DESCRIPTION, epilog=EXAMPLES,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("video", nargs="?", help="360° equirectangular video: a file, a URL, or synthetic://... "
                                            "(or --catalog)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (created; its files are replaced)")
    # defaults: None here, AnnotateConfig's (the one place they are declared) when the config is built
    p.add_argument("--start", type=float, default=None, metavar="S", help="first source time, seconds (default 0)")
    p.add_argument("--end", type=float, default=None, metavar="S", help="end source time, seconds (default: the end)")
    p.add_argument("--stride", type=int, default=None, metavar="K", help="SfM keyframe every K frames (default 3)")
    p.add_argument("--face-size", type=int, default=None, metavar="PX", help="cube face side in pixels (default 512)")
    p.add_argument("--mapper", choices=("incremental", "global"), default=None,
                   help="COLMAP incremental (default) or GLOMAP global mapping")
    p.add_argument("--workers", type=int, default=None, metavar="N", help="threads (default -1: all cores)")
    p.add_argument("--license", default=None, help="the video's licence, for the recipe (SPDX id or text)")
    p.add_argument("--attribution", default=None,
                   help="the credit line the video's author asks for (default: unknown)")
    p.add_argument("--scale", type=float, default=None, metavar="F", help="multiply the SfM trajectory by F")
    p.add_argument("--camera-height", type=float, default=None, metavar="M",
                   help="metric height of the camera above the ground plane (scale from per-frame estimates, "
                        "accepted when sigma < mu; not with --scale)")
    p.add_argument("--crop-hfov", type=float, default=None, metavar="DEG",
                   help="HFOV of the cross-validation crops (default 90)")
    p.add_argument("--no-cross-validation", action="store_true", help="skip the cross-validation SfM")
    p.add_argument("--name", default=None, help="recipe name (default: from the file name)")
    p.add_argument("--keep-images", action="store_true", help="keep the cut faces and crops in DIR/work")
    p.add_argument("--mask", default=None, metavar="IMAGE",
                   help="equirectangular feature mask, black where no feature may be taken (the sky, your own "
                        "vehicle or helmet, a logo); fixed in the rig, cut onto every face and crop")
    p.add_argument("--projection", choices=("equirectangular",), default=None,
                   help="declare VIDEO the whole sphere, equirectangular (any stored size), instead of deciding it "
                        "from its spherical metadata or, without any, from its frames (edges that continue each "
                        "other, poles, no stereo pair); see docs/sources.md")
    up = p.add_mutually_exclusive_group()
    up.add_argument("--upsample", dest="upsample", action="store_true", default=None,
                    help="SIFT on 2x-upsampled faces (COLMAP's default: ~4x the feature cost, more features; "
                         "for hard footage). Default: only for faces under 384 px")
    up.add_argument("--no-upsample", dest="upsample", action="store_false",
                    help="SIFT at the faces' own resolution, whatever their size")
    r = p.add_argument_group("re-check a finished annotation (docs/annotation.md)")
    r.add_argument("--more-crops", nargs="+", default=None, metavar="CROP",
                   choices=("front", "right", "back", "left"),
                   help="cross-validate the annotation already in --out on these crops (e.g. front, which the "
                        "paper leaves out) against its committed ground truth, with its own settings and without "
                        "running the SfM again; writes DIR/cross_validation_more.json (give VIDEO and --mask as "
                        "for the annotation)")
    c = p.add_argument_group("catalogue (many videos, in chunks; docs/catalogue.md)")
    c.add_argument("--catalog", "--catalogue", dest="catalog", default=None, metavar="CATALOG",
                   help="a CSV or JSON file with one row per video, instead of VIDEO")
    c.add_argument("--chunk-frames", type=int, default=None, metavar="N",
                   help="the most frames in a chunk (default 2000, the paper's); chunks do not overlap")
    c.add_argument("--engine", choices=("local", "ray"), default="local",
                   help="local worker processes (default) or one Ray Core task per chunk")
    c.add_argument("--jobs", type=int, default=1, metavar="N",
                   help="chunks at once (Ray: tasks in flight; --workers stays the threads of each chunk)")
    c.add_argument("--address", default=None, metavar="ADDR",
                   help="with --engine ray: a running Ray cluster (default: start a local one)")
    c.add_argument("--cache-dir", default=None, metavar="DIR",
                   help="the shared source cache (default DIR/.orbit/sources); each source is fetched once")
    c.add_argument("--force", action="store_true", help="redo chunks an earlier run finished")
    c.add_argument("--plan", action="store_true",
                   help="print frames, chunks and predicted hours on 2, 16 and 64 cores; annotate nothing")
    c.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(func=run)


#: Flags only a catalogue run takes (name -> its value when not given).
_CATALOGUE_ONLY = {"chunk_frames": None, "engine": "local", "jobs": 1, "address": None, "cache_dir": None,
                   "force": False, "plan": False, "quiet": False}


def _usage(message: str) -> int:
    print(f"orbit annotate: error: {message} (see orbit annotate --help)", file=sys.stderr)
    return 2


def config_from_args(args):
    """The :class:`~orbit_builder.annotate.config.AnnotateConfig` of the parsed flags (validated there)."""
    from orbit_builder.annotate.config import AnnotateConfig

    given = {"start": args.start, "end": args.end, "stride": args.stride, "face_size": args.face_size,
             "mapper": args.mapper, "workers": args.workers, "license": args.license, "attribution": args.attribution,
             "scale_factor": args.scale, "camera_height": args.camera_height, "crop_hfov_deg": args.crop_hfov,
             "cross_validation": not args.no_cross_validation, "name": args.name, "keep_images": args.keep_images,
             "upsample": args.upsample, "mask": args.mask, "projection": args.projection}
    return AnnotateConfig.from_options(None, {k: v for k, v in given.items() if v is not None})


def run(args) -> int:
    if (args.video is None) == (args.catalog is None):
        return _usage("give VIDEO or --catalog CATALOG (one of them)")
    if args.catalog is not None and args.more_crops:
        return _usage("--more-crops re-checks one annotation: give VIDEO, not --catalog")
    if args.catalog is not None:
        return run_catalogue(args)
    given = [k for k, default in _CATALOGUE_ONLY.items() if getattr(args, k) != default]
    if given:
        return _usage("--" + ", --".join(k.replace("_", "-") for k in given) + " need --catalog")
    if args.more_crops:
        return run_more_crops(args)
    from orbit_builder.annotate.pipeline import annotate
    from orbit_builder.annotate.progress_adapter import StageProgress
    from orbit_builder.progress import stage_bars

    config = config_from_args(args)  # a bad option is refused here, before any progress bar
    progress = StageProgress(stage_bars("orbit annotate"))
    try:
        result = annotate(args.video, args.out, config, progress=progress)
    finally:
        progress.close()
    from orbit_builder.annotate.report import summary_text

    sys.stdout.write(summary_text(result.report))
    print(f"recipe: {result.recipe_path}")
    return 0


def run_more_crops(args) -> int:
    """``--more-crops``: stage 7 again on an existing annotation (:mod:`orbit_builder.annotate.recheck`)."""
    from orbit_builder.annotate.recheck import MORE_FILE, cross_validate_more
    from orbit_dataset.errors import InvalidInputError

    try:
        out = cross_validate_more(args.video, args.out, args.more_crops, mask=args.mask, projection=args.projection)
    except InvalidInputError as exc:
        return _usage(str(exc))
    for seg in out["segments"]:
        for face in args.more_crops:
            e = seg["cross_validation"][face]
            if "ate" in e:
                parts = [f"{label} {e[key]:.3f} ({'' if e['checks'][key] else 'needs '}< {e['thresholds'][key]:.3f})"
                         for label, key in (("ATE", "ate"), ("RPE-r", "rpe_r"), ("RPE*-t", "rpe_t"))]
                verdict = ("pass" if e["passed"] else "FAIL") + " (" + ", ".join(parts) + ")"
            else:
                verdict = f"FAIL: {e.get('error')}"
            print(f"segment {seg['index']}, crop {face}: {verdict}")
    print(f"wrote {args.out}/{MORE_FILE}")
    return 0


def run_catalogue(args) -> int:
    from orbit_builder.annotate.catalog.chunks import DEFAULT_CHUNK_FRAMES
    from orbit_dataset.errors import InvalidInputError

    if args.address and args.engine != "ray":
        return _usage("--address needs --engine ray")
    chunk_frames = DEFAULT_CHUNK_FRAMES if args.chunk_frames is None else args.chunk_frames
    try:
        config = config_from_args(args)
        if args.plan:
            from orbit_builder.annotate.catalog.plan import plan_catalogue

            sys.stdout.write(plan_catalogue(args.catalog, config, chunk_frames=chunk_frames).text())
            return 0
        from orbit_builder.annotate.catalog.run import annotate_catalogue, check_settings

        check_settings(args.engine, args.jobs, chunk_frames)
    except InvalidInputError as exc:  # a bad option or catalogue row: nothing was done
        return _usage(str(exc))
    from orbit_builder.annotate.catalog.progress import catalogue_progress

    progress = None if args.quiet else catalogue_progress()
    try:
        with sigterm_as_exit():
            result = annotate_catalogue(args.catalog, args.out, config, chunk_frames=chunk_frames,
                                        engine=args.engine, jobs=args.jobs, address=args.address,
                                        cache_dir=args.cache_dir, force=args.force, progress=progress)
    except InvalidInputError as exc:  # raised only before any work (a bad row)
        return _usage(str(exc))
    finally:
        if progress is not None:
            progress.close()
    sys.stdout.write((result.out / "summary.txt").read_text(encoding="utf-8"))
    if result.recipe_path is not None:
        print(f"recipe: {result.recipe_path}")
    return result.exit_status
