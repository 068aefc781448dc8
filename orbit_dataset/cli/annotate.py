"""``orbit annotate``: ground truth for a new 360° video (the paper's rig SfM, Sec. 3.2-3.3)."""

from __future__ import annotations

import argparse
import sys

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
"""

EXAMPLES = """\
examples:
  orbit annotate walk.mp4 --out gt/walk --camera-height 1.7 --license CC-BY-4.0 --attribution "A. Author"
  orbit annotate "https://example.org/360/walk.mp4" --out gt/walk --start 10 --end 40 --stride 3 --scale 0.8
  orbit annotate "synthetic://street?seed=7&w=1024&h=512&fps=6&frames=60&tags=none" --out gt/street \\
      --face-size 256 --camera-height 1.6
  orbit release author --recipe gt/walk/recipe.json --out releases/walk
"""


def register(subparsers) -> None:
    p = subparsers.add_parser("annotate", help=HELP, description=DESCRIPTION, epilog=EXAMPLES,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("video", help="360° equirectangular video: a file, a URL, or synthetic://...")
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
    p.set_defaults(func=run)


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
