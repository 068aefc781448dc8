"""``orbit show``: a 3D view (a rerun recording) of a clip with its ground truth and predictions, or of
an ``orbit annotate`` folder for review."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

HELP = "3D view of a clip (ground truth, frames, aligned predictions) or of an annotation, as a rerun file"

DESCRIPTION = """\
Write a rerun recording (.rrd) to open with `rerun FILE.rrd` (the viewer that comes with the
[viewer] extra; it works offline) or share.

orbit show DIR CLIP [--pred RUN ...]: clip CLIP of the dataset folder DIR (written by
`orbit build`): its ground-truth camera path (world_from_camera) with a camera frustum every
k frames textured with the clip's own frames (at most --max-frustums; every pose is kept), a
timeline (frame, time) that moves the camera through the clip, and each prediction folder RUN
(NAME=FOLDER as for `orbit eval`) Sim(3)-aligned exactly as `orbit eval` aligns it, its camera
centres coloured by their per-frame error (green 0, red from the ATE failure threshold), the
frames it gave no pose for in grey, and its verdict, ATE and RPE in the summary.

orbit show ANNOTATION_DIR: the review view of an `orbit annotate` folder: the rig trajectory of
each segment with its tracked, SIFT-registered and interpolated frames, the sparse points, the
ground plane and the up axis, and each cross-validation crop's trajectory aligned to the rig with
its verdict.

Unlike `orbit view` (one perspective image rendered from a panorama), `orbit show` draws
trajectories in 3D.
"""

EXAMPLES = """\
examples:
  orbit show ./orbit street-0001 --pred preds/colmap --pred mine=runs/june -o street.rrd && rerun street.rrd
  orbit show ./orbit street-0001 --every 5
  orbit show gt/walk -o walk-review.rrd
  orbit show ./orbit street-0001 --serve            # then open http://127.0.0.1:9090/?url=... in a browser
"""


def register(subparsers) -> None:
    p = subparsers.add_parser("show", help=HELP, description=DESCRIPTION, epilog=EXAMPLES,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("folder", metavar="DIR", help="a dataset folder written by `orbit build`, or an `orbit annotate` "
                                                 "output folder (then give no CLIP)")
    p.add_argument("clip", metavar="CLIP", nargs="?", default=None, help="the clip id to show (dataset folders)")
    p.add_argument("--pred", metavar="RUN", action="append", default=[],
                   help="a predictions folder, or NAME=FOLDER (repeatable), aligned as `orbit eval` aligns it")
    p.add_argument("-o", "--out", metavar="FILE", default=None,
                   help="the .rrd file to write (default CLIP.rrd, or ANNOTATION_DIR-review.rrd, here)")
    p.add_argument("--release", default=None, help="the release built in DIR to take CLIP from (default: the only one)")
    p.add_argument("--every", type=int, default=None, metavar="K",
                   help="a frustum every K frames (default 1; raised so at most --max-frustums are drawn)")
    p.add_argument("--max-frustums", type=int, default=500, metavar="N", help="frustums drawn at most (default 500)")
    p.add_argument("--max-diff", type=float, default=None, metavar="SECONDS",
                   help="time tolerance between a prediction and a frame, as for `orbit eval`")
    p.add_argument("--serve", action="store_true",
                   help="then serve it in rerun's web viewer on this machine only (127.0.0.1) until Ctrl-C")
    p.add_argument("--port", type=int, default=9090, help="the web viewer's HTTP port with --serve (default 9090; "
                                                          "the recording is served on PORT+1)")
    p.set_defaults(func=run)


def _serve(path, port: int) -> None:
    import os
    import signal
    import subprocess

    from orbit_dataset.viewer.recording import web_viewer_command, web_viewer_url

    # its own process group: `python -m rerun` runs the viewer binary as a child, stopped with it
    proc = subprocess.Popen(web_viewer_command(path, port, port + 1), stdout=subprocess.DEVNULL,
                            start_new_session=True)
    print(f"serving {path} on loopback: open {web_viewer_url(port, port + 1)} (Ctrl-C stops)", flush=True)
    try:
        proc.wait()
    except KeyboardInterrupt:
        pass
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait()


def run(args) -> int:
    from orbit_dataset.errors import InvalidInputError
    from orbit_dataset.viewer.recording import require_rerun

    require_rerun()  # before any work
    folder = Path(args.folder)
    if args.clip is None:
        from orbit_dataset.viewer.annotation import annotation_scene, is_annotation
        from orbit_dataset.viewer.recording import write_annotation_recording

        if not is_annotation(folder):
            raise InvalidInputError(f"{folder} is not an `orbit annotate` folder (no report.json and trajectory.tum); "
                                    "for a dataset folder give the clip too: orbit show DIR CLIP")
        if args.pred:
            raise InvalidInputError("--pred needs a clip: orbit show DIR CLIP --pred RUN")
        scene = annotation_scene(folder)
        out = Path(args.out or f"{folder.resolve().name}-review.rrd")
        path = write_annotation_recording(scene, out)
        print(f"wrote {path}: {len(scene.segments)} segment(s), {len(scene.points)} points, "
              f"{len(scene.crops)} cross-validation crop(s)")
    else:
        from orbit_dataset.viewer.recording import write_clip_recording
        from orbit_dataset.viewer.scene import clip_scene

        scene = clip_scene(folder, args.clip, args.pred, config=args.release, every=args.every,
                           max_frustums=args.max_frustums, max_diff=args.max_diff)
        out = Path(args.out or f"{args.clip}.rrd")
        path = write_clip_recording(scene, out)
        print(f"wrote {path}: {len(scene.timestamps)} frames, {len(scene.frustums)} frustums"
              + ("" if scene.frames is not None else f" (no frames: {scene.frames_missing})"))
        for t in scene.predictions:
            ate = "-" if t.metrics.ate is None else f"{t.metrics.ate:.4f} m"
            print(f"  {t.name}: {t.verdict()}, ATE {ate}, {t.metrics.n_estimated} of {t.metrics.n_frames} frames "
                  "estimated" + (f" [{t.status}: {t.cause}]" if t.cause else ""))
    if args.serve:
        _serve(path, args.port)
    else:
        print(f"open it with: rerun {os.fspath(path)}   (or: orbit show ... --serve, for a browser)")
    return 0
