"""``orbit rotations``: synthesize a clip's seeded view trajectory, print its spec, plot it."""

from __future__ import annotations

import argparse
import json

import numpy as np

from orbit_dataset.cli import options
from orbit_dataset.errors import MissingDependencyError

HELP = "synthesize the seeded view trajectory of a clip (spec, hash, plot)"

DESCRIPTION = """\
Sample the clip spec of a rotation seed (base orientation, mode and its
parameters, handheld noise, HFOV, frame format), synthesize its per-frame
rig_from_view rotations, and print the spec as JSON with the trajectory hash.
--plot draws yaw/pitch/roll over time; --all-modes draws one panel per mode for
the same seed (the mode is forced, everything else is kept).

Angles are degrees: yaw > 0 turns right, pitch > 0 looks up, roll > 0 turns the
camera clockwise (rig_from_view = Ry(yaw) Rx(pitch) Rz(roll)). Plotted yaw and
roll are unwrapped (continuous).
"""

EXAMPLES = """\
examples:
  orbit rotations --mode scan --seed 7 --frames 300 --fps 30 --plot out.png
  orbit rotations --seed 7 --all-modes --noise medium --plot modes.png
  orbit rotations --seed 12 --face back --csv angles.csv --json spec.json
"""

MODE_CHOICES = ("original", "cinematic", "scan", "waypoints", "roll", "orbit")  # = synthesis.MODES (lazy import)
NOISE_CHOICES = ("none", "medium", "large")
FACE_CHOICES = ("front", "right", "back", "left")
FORMAT_CHOICES = ("16:9-landscape", "16:9-portrait", "4:3-landscape", "4:3-portrait")


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "rotations",
        help=HELP,
        description=DESCRIPTION,
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--seed", type=options.seed, required=True, help="rotation seed (non-negative integer)")
    p.add_argument("--frames", type=options.frame_count, default=300, help="number of frames (default 300)")
    p.add_argument("--fps", type=float, default=30.0, help="frames per second (default 30)")
    modes = p.add_mutually_exclusive_group()
    modes.add_argument("--mode", choices=MODE_CHOICES, default=None, help="force the mode (default: sampled)")
    modes.add_argument("--all-modes", action="store_true", help="one trajectory (and plot panel) per mode")
    p.add_argument("--noise", choices=NOISE_CHOICES, default=None, help="force the noise level (default: sampled)")
    p.add_argument("--face", choices=FACE_CHOICES, default="front", help="base cube face (default front)")
    p.add_argument("--format", dest="frame_format", choices=FORMAT_CHOICES, default=None,
                   help="force the frame format (default: sampled)")
    p.add_argument("--hfov", type=float, default=None, help="force the HFOV in degrees (default: sampled)")
    p.add_argument("--plot", metavar="PNG", default=None, help="draw yaw/pitch/roll over time (needs matplotlib)")
    p.add_argument("--json", metavar="PATH", default=None, help="write the spec(s) and hash(es) as JSON")
    p.add_argument("--csv", metavar="PATH", default=None,
                   help="write frame, time, yaw, pitch, roll and the 9 rig_from_view entries (first mode only)")
    p.set_defaults(func=run)


def _figure(trajectories, path: str) -> None:
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg  # lazy: heavy optional dependency
        from matplotlib.figure import Figure  # lazy: heavy optional dependency
    except ImportError:
        raise MissingDependencyError(
            "--plot needs matplotlib, which is not installed; install it with "
            "pip install 'orbit-dataset[plot]' (or drop --plot)") from None
    n = len(trajectories)
    cols = 1 if n == 1 else 2
    rows = (n + cols - 1) // cols
    fig = Figure(figsize=(7.0 * cols, 2.6 * rows + 0.4), constrained_layout=True)
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, cols, squeeze=False, sharex=True)
    for ax, traj in zip(axes.ravel(), trajectories):
        spec = traj.spec
        for values, label in ((traj.yaw_deg, "yaw"), (traj.pitch_deg, "pitch"), (traj.roll_deg, "roll")):
            ax.plot(traj.times_s, values, label=label, linewidth=1.2)
        ax.set_title(f"{spec.mode}: seed {spec.seed}, noise {spec.noise_level}, face {spec.base_face}, "
                     f"HFOV {spec.hfov_deg:.0f}°, {spec.width}x{spec.height}", fontsize=9)
        ax.set_ylabel("degrees")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    fig.savefig(path, dpi=100)


def _write_csv(traj, path: str) -> None:
    r = traj.rig_from_view.reshape(-1, 9)
    table = np.column_stack([np.arange(len(traj.times_s)), traj.times_s, traj.yaw_deg, traj.pitch_deg,
                             traj.roll_deg, r])
    header = "frame,time_s,yaw_deg,pitch_deg,roll_deg," + ",".join(f"r{i}{j}" for i in range(3) for j in range(3))
    np.savetxt(path, table, delimiter=",", header=header, comments="", fmt=["%d"] + ["%.12g"] * 13)


def run(args) -> int:
    from orbit_dataset.views.motion import MODES
    from orbit_dataset.views.sampler import sample_clip_spec, synthesize

    modes = list(MODES) if args.all_modes else [args.mode]
    trajectories = []
    for mode in modes:
        spec = sample_clip_spec(args.seed, args.frames, args.fps, base_face=args.face, mode=mode,
                                noise=args.noise, frame_format=args.frame_format, hfov_deg=args.hfov)
        trajectories.append(synthesize(spec))
    records = [{"spec": t.spec.to_dict(), "trajectory_hash": t.hash} for t in trajectories]
    if args.all_modes:
        for t in trajectories:
            print(f"{t.spec.mode:10s} trajectory_hash {t.hash}")
    else:
        print(json.dumps(records[0], indent=2))
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(records if args.all_modes else records[0], fh, indent=2)
        print(f"wrote {args.json}")
    if args.csv:
        _write_csv(trajectories[0], args.csv)
        print(f"wrote {args.csv}")
    if args.plot:
        _figure(trajectories, args.plot)
        print(f"wrote {args.plot}")
    return 0
