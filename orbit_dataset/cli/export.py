"""``orbit export``: write the ground truth of built clips as COLMAP, TUM or nerfstudio files."""

from __future__ import annotations

import argparse

HELP = "write built clips' ground truth as COLMAP, TUM or nerfstudio files"

DESCRIPTION = """\
Convert the ground truth of clips built in DIR (poses world_from_camera, K with pixel
centres at integer coordinates) to:
  colmap      OUT/<clip>/cameras.txt, images.txt, points3D.txt (PINHOLE; cam_from_world,
              w-first quaternions, principal point + 0.5; image names 000000.png ...)
  tum         OUT/<clip>.txt: timestamp tx ty tz qx qy qz qw (world_from_camera, clip time)
  nerfstudio  OUT/<clip>/transforms.json (OpenGL camera axes; file_path points into the
              clip's image folder, so the clips must be built with --format frames)
"""


def register(subparsers) -> None:
    p = subparsers.add_parser("export", help=HELP, description=DESCRIPTION,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("dir", metavar="DIR", help="dataset folder written by `orbit build`")
    p.add_argument("--to", required=True, choices=("colmap", "tum", "nerfstudio"), help="output format")
    p.add_argument("--clips", nargs="+", default=None, metavar="ID", help="only these clips (default all)")
    p.add_argument("--config", default=None, metavar="RELEASE", help="release in DIR (default: the only one)")
    p.add_argument("--out", default=None, metavar="OUT", help="output folder (default DIR/exports/<format>)")
    p.set_defaults(func=run)


def run(args) -> int:
    from orbit_dataset.dataset.export import export

    written = export(args.dir, args.to, args.out, config=args.config, clip_ids=args.clips)
    for path in written:
        print(path)
    print(f"{len(written)} clip(s) exported as {args.to}")
    return 0
