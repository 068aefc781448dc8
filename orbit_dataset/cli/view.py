"""``orbit view``: render one perspective view of a panorama (image or video frame)."""

from __future__ import annotations

import argparse

import numpy as np

from orbit_dataset.cli import options

HELP = "render one perspective view of a 360° panorama image or video frame"

DESCRIPTION = """\
Render the perspective view that (yaw, pitch, roll, HFOV, size) describes, from an
equirectangular panorama image (jpg/png), a 360° video frame (--time), or a frame
of the built-in synthetic 360° world (a synthetic:// URL), and
print its intrinsics K and rig_from_view rotation, so that a viewpoint can be
checked by eye.

Angles are degrees: yaw > 0 turns right, pitch > 0 looks up, roll > 0 turns the
camera clockwise (rig_from_view = Ry(yaw) Rx(pitch) Rz(roll)).
"""

EXAMPLES = """\
examples:
  orbit view pano.jpg --yaw 90 --hfov 90 -o right.png
  orbit view video.mp4 --time 2.5 --pitch -30 --size 360x640 -o look_down.png
  orbit view "synthetic://street?seed=7&w=1024&h=512&fps=30&frames=1&tags=crowd" --yaw 30 -o street.png
"""


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "view",
        help=HELP,
        description=DESCRIPTION,
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("pano", help="equirectangular image or 360° video of the whole sphere (any stored size: 2:1, "
                                "stretched to 16:9, ...), or synthetic:// URL")
    p.add_argument("--yaw", type=float, default=0.0, help="degrees, > 0 turns right (default 0)")
    p.add_argument("--pitch", type=float, default=0.0, help="degrees, > 0 looks up (default 0)")
    p.add_argument("--roll", type=float, default=0.0, help="degrees, > 0 turns the camera clockwise (default 0)")
    p.add_argument("--hfov", type=float, default=90.0, help="horizontal field of view, degrees (default 90)")
    p.add_argument("--size", type=options.size, default=(640, 360), metavar="WxH", help="output size (default 640x360)")
    p.add_argument("--time", type=float, default=None, metavar="SECONDS",
                   help="for a video: presentation time of the frame to render (default: first frame)")
    p.add_argument("--no-antialias", action="store_true", help="plain bilinear sampling (aliases when minifying)")
    p.add_argument("--projection", choices=("equirectangular",), default=None,
                   help="declare PANO the whole sphere, equirectangular, instead of deciding it from its spherical "
                        "metadata or its pixels (VR180, stereo pairs and cropped panoramas are refused)")
    p.add_argument("-o", "--output", required=True, help="output image (.png or .jpg)")
    p.set_defaults(func=run)


def run(args) -> int:
    from orbit_dataset.render.panorama_view import render_view_file

    result = render_view_file(
        args.pano,
        args.output,
        yaw=args.yaw,
        pitch=args.pitch,
        roll=args.roll,
        hfov_deg=args.hfov,
        size=args.size,
        time=args.time,
        antialias=not args.no_antialias,
        projection=args.projection,
    )
    with np.printoptions(precision=6, suppress=True):
        print(f"source: {args.pano} ({result.source_width}x{result.source_height}"
              + (f", frame at t={result.time:.6f} s" if result.time is not None else "") + ")")
        print(f"view:   yaw={args.yaw:g} pitch={args.pitch:g} roll={args.roll:g} deg, "
              f"HFOV={args.hfov:g} deg, {args.size[0]}x{args.size[1]}")
        print("K (pixel centres at integer coordinates; COLMAP adds 0.5 to cx, cy):")
        print(result.K)
        print("rig_from_view:")
        print(result.rig_from_view)
        print(f"wrote {args.output}")
    return 0
